"""Triangle-mesh export of a surface: OBJ, STL and PLY.

The surface is sampled on a regular grid of its parameter domain with
:meth:`BSplineSurface.tessellate`, which gives the exact points and the
B-spline normals ``S_u x S_v`` (not normals re-derived from the triangles).
Each grid cell becomes two triangles wound counter-clockwise seen from the
normal side.

Precision: vertices must read back to 1e-9, so every format is written with
doubles or with enough decimals: OBJ through trimesh with 17 decimals, STL as
ASCII through trimesh (binary STL is float32 by definition), PLY by hand as
binary little-endian with ``double`` properties (trimesh's PLY writer is
float32 only). trimesh reads all three back.
"""

from __future__ import annotations

import logging
import os
from pathlib import Path

import numpy as np

from visurf._atomic import write_atomically
from visurf._plugins import interrupts_held
from visurf.errors import ExportError
from visurf.exports._common import check_form
from visurf.forms import BSplineSurface
from visurf.typing import FloatArray, IntArray

logger = logging.getLogger(__name__)

#: Default samples per parameter direction.
DEFAULT_RESOLUTION = 65
#: Decimals for OBJ coordinates: well below 1e-9 for any coordinate a model uses.
OBJ_DECIMALS = 17
MESH_FORMATS = ("obj", "stl", "ply")


def _resolution(resolution: int | tuple[int, int]) -> tuple[int, int]:
    pair = (resolution, resolution) if isinstance(resolution, int | np.integer) else resolution
    try:
        n_u, n_v = pair
    except (TypeError, ValueError):
        raise ExportError(
            f"mesh resolution must be an int or a pair (n_u, n_v), got {resolution!r}"
        ) from None
    for n in (n_u, n_v):
        if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 2:
            raise ExportError(
                f"mesh resolution needs at least 2 samples per direction, got {resolution!r}"
            )
    return int(n_u), int(n_v)


def tessellation(
    surface: BSplineSurface, resolution: int | tuple[int, int] = DEFAULT_RESOLUTION
) -> tuple[FloatArray, FloatArray, IntArray]:
    """Sample ``surface`` on a regular grid and triangulate it.

    Args:
        surface: the surface.
        resolution: samples per direction, an int or ``(n_u, n_v)``, each >= 2.

    Returns:
        ``(vertices, normals, faces)`` of shapes (n_u*n_v, 3), (n_u*n_v, 3) and
        (2*(n_u-1)*(n_v-1), 3); vertex ``i*n_v + j`` is S(us[i], vs[j]).

    Raises:
        ExportError: for a bad resolution or a surface not in 3D.
    """
    if surface.dim != 3:
        raise ExportError(f"a mesh needs a surface in 3D, got control points of dim {surface.dim}")
    n_u, n_v = _resolution(resolution)
    (u0, u1), (v0, v1) = surface.domain
    us, vs = np.linspace(u0, u1, n_u), np.linspace(v0, v1, n_v)
    points, normals = surface.tessellate(us, vs)
    idx = np.arange(n_u * n_v).reshape(n_u, n_v)
    a, b = idx[:-1, :-1].reshape(-1), idx[1:, :-1].reshape(-1)
    c, d = idx[1:, 1:].reshape(-1), idx[:-1, 1:].reshape(-1)
    faces = np.concatenate((np.stack((a, b, c), axis=1), np.stack((a, c, d), axis=1)))
    return points.reshape(-1, 3), normals.reshape(-1, 3), faces.astype(np.intp)


def _trimesh_bytes(vertices: FloatArray, normals: FloatArray, faces: IntArray, fmt: str) -> bytes:
    with interrupts_held():  # trimesh keeps a Ctrl-C during its imports as a module
        import trimesh
        from trimesh.exchange.obj import export_obj
        from trimesh.exchange.stl import export_stl_ascii

    mesh = trimesh.Trimesh(
        vertices=vertices, faces=faces, vertex_normals=normals, process=False, validate=False
    )
    if fmt == "obj":
        text = export_obj(mesh, include_normals=True, include_color=False, digits=OBJ_DECIMALS)
        return str(text).encode("ascii")
    return export_stl_ascii(mesh).encode("ascii")


def ply_bytes(vertices: FloatArray, normals: FloatArray, faces: IntArray) -> bytes:
    """A binary little-endian PLY with double vertices and normals, int faces."""
    header = (
        "ply\n"
        "format binary_little_endian 1.0\n"
        "comment ViSurf B-spline surface tessellation; normals are the B-spline normals\n"
        f"element vertex {len(vertices)}\n"
        "property double x\nproperty double y\nproperty double z\n"
        "property double nx\nproperty double ny\nproperty double nz\n"
        f"element face {len(faces)}\n"
        "property list uchar int vertex_indices\n"
        "end_header\n"
    ).encode("ascii")
    vert = np.empty(len(vertices), dtype=[("p", "<f8", 3), ("n", "<f8", 3)])
    vert["p"], vert["n"] = vertices, normals
    face = np.empty(len(faces), dtype=[("count", "u1"), ("index", "<i4", 3)])
    face["count"], face["index"] = 3, faces
    return header + vert.tobytes() + face.tobytes()


def write_mesh(
    form: object,
    path: str | os.PathLike[str],
    fmt: str,
    *,
    resolution: int | tuple[int, int] = DEFAULT_RESOLUTION,
) -> Path:
    """Write a surface as a triangle mesh in ``fmt`` (``"obj"``, ``"stl"`` or ``"ply"``).

    OBJ and PLY carry the B-spline normals as vertex normals; STL holds only
    facet normals (trimesh computes them from the triangles).

    Raises:
        ExportError: for a curve (it has no triangles), a bad resolution, an
            unknown mesh format or an unwritable path.
    """
    what = fmt.upper()
    if fmt not in MESH_FORMATS:
        raise ExportError(f"unknown mesh format {fmt!r}; choose one of {', '.join(MESH_FORMATS)}")
    surface = check_form(form, what=what)
    if not isinstance(surface, BSplineSurface):
        raise ExportError(
            f"{what} holds triangle meshes, and a curve has none; export a curve as 3dm or iges"
        )
    vertices, normals, faces = tessellation(surface, resolution)
    for name, values in (("points", vertices), ("normals", normals)):
        bad = ~np.isfinite(values).all(axis=1)
        if bad.any():
            raise ExportError(
                f"{what}: the surface's {name} are not finite at {int(bad.sum())} of "
                f"{len(values)} samples (control points or weights too large to evaluate, "
                "e.g. weights near 1e308); nothing was written"
            )
    if fmt == "ply":
        data = ply_bytes(vertices, normals, faces)
    else:
        data = _trimesh_bytes(vertices, normals, faces, fmt)

    def write(tmp: Path) -> None:
        tmp.write_bytes(data)

    return write_atomically(path, write, what=what, error=ExportError)
