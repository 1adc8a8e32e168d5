"""Triangle meshes for the tool glyphs and the force arrow (pure numpy, no vispy).

A tool is drawn with its real shape and size, read from its spec (the
JSON-safe mapping ``tool.spec()`` of :mod:`visurf.tools`, as carried by
:class:`visurf.messages.SelectTool`), and placed at the device pose in the
tool frame of the tools' collision tests: local ``-z`` is the direction the
tool pushes in, local ``+z`` points back toward the handle (with the identity
orientation the tool pushes straight down onto a patch in the plane z = 0).

========== ============================================ ======================================
kind       size parameters (metres)                     locus position (tool reference point)
========== ============================================ ======================================
trowel     ``length_m`` along x, ``width_m`` along y    centre of the blade's working face
curving    ``radius_m``; ``face`` ``"sphere"`` or       lowest point of the face; the centre
           ``"cylinder"`` (axis x, ``length_m`` long)   (or axis) is at ``(0, 0, radius_m)``
twist      ``length_m`` along the twist axis x,         centre of the flat grip face
           ``width_m`` along y
push       ``tip_radius_m``                             centre of the spherical tip
swell      ``tip_radius_m``                             centre of the spherical tip
other      ``radius_m`` or ``size_m`` (default 5 mm)    centre of a marker sphere
========== ============================================ ======================================

Blades and grips get a thickness of :data:`BLADE_THICKNESS_REL` of their
larger side (the tools themselves are infinitely thin) and a handle along +z.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.spatial.transform import Rotation

from visurf.drawing._palette import ARROW_COLOR, TOOL_COLOR, Rgba

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int32]

#: Radius used for kinds that have no size of their own, metres.
DEFAULT_MARKER_RADIUS_M = 0.005

#: Blade thickness relative to its larger side, when the spec gives none.
BLADE_THICKNESS_REL = 0.04


@dataclass(frozen=True, slots=True)
class Glyph:
    """A triangle mesh in world coordinates.

    Attributes:
        vertices_m: shape (N, 3), metres.
        faces: shape (M, 3) vertex indices (int32).
        color: RGBA in [0, 1].
    """

    vertices_m: FloatArray
    faces: IntArray
    color: Rgba

    def bounds(self) -> tuple[FloatArray, FloatArray]:
        """Axis-aligned ``(lower, upper)`` corners, each shape (3,)."""
        return self.vertices_m.min(axis=0), self.vertices_m.max(axis=0)


def rotation_matrix(orientation_xyzw: npt.ArrayLike) -> FloatArray:
    """Rotation matrix (3, 3) of a quaternion (x, y, z, w), world from tool.

    The quaternion is normalised first.

    Raises:
        ValueError: for a zero or non-finite quaternion.
    """
    q = np.asarray(orientation_xyzw, dtype=np.float64).reshape(-1)
    norm = float(np.linalg.norm(q)) if q.size == 4 else 0.0
    if q.size != 4 or not math.isfinite(norm) or norm == 0.0:
        raise ValueError(
            f"orientation_xyzw must be a non-zero finite quaternion (x, y, z, w), got {tuple(q)}"
        )
    return np.asarray(Rotation.from_quat(q / norm).as_matrix())


# --- primitives in a local frame ------------------------------------------------------
def _merge(parts: Sequence[tuple[FloatArray, IntArray]]) -> tuple[FloatArray, IntArray]:
    verts, faces, offset = [], [], 0
    for v, f in parts:
        verts.append(v)
        faces.append(f + offset)
        offset += len(v)
    return np.concatenate(verts), np.concatenate(faces).astype(np.int32)


def box(
    size: Sequence[float], center: Sequence[float] = (0.0, 0.0, 0.0)
) -> tuple[FloatArray, IntArray]:
    """An axis-aligned box of side lengths ``size`` (3,) around ``center``."""
    corners = np.array([[i, j, k] for i in (-0.5, 0.5) for j in (-0.5, 0.5) for k in (-0.5, 0.5)])
    verts = corners * np.asarray(size, float) + np.asarray(center, float)
    # Corner index = 4 i + 2 j + k; two triangles per side.
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    faces = np.array([t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))], dtype=np.int32)
    return verts, faces


def sphere(
    radius: float, center: Sequence[float] = (0.0, 0.0, 0.0), rings: int = 16, sectors: int = 24
) -> tuple[FloatArray, IntArray]:
    """A UV sphere."""
    theta = np.linspace(0.0, math.pi, rings + 1)
    phi = np.linspace(0.0, 2 * math.pi, sectors, endpoint=False)
    th, ph = np.meshgrid(theta, phi, indexing="ij")
    verts = np.stack(
        (np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.cos(th)), axis=-1
    ).reshape(-1, 3)
    verts = verts * radius + np.asarray(center, float)
    faces = []
    for i in range(rings):
        for j in range(sectors):
            a, b = i * sectors + j, i * sectors + (j + 1) % sectors
            c, d = a + sectors, b + sectors
            faces += [(a, c, b), (b, c, d)]
    return verts, np.array(faces, dtype=np.int32)


def cylinder(radius: float, z0: float, z1: float, sectors: int = 24) -> tuple[FloatArray, IntArray]:
    """A closed cylinder around local z from ``z0`` to ``z1``."""
    phi = np.linspace(0.0, 2 * math.pi, sectors, endpoint=False)
    ring = np.stack((radius * np.cos(phi), radius * np.sin(phi)), axis=-1)
    bottom = np.column_stack((ring, np.full(sectors, z0)))
    top = np.column_stack((ring, np.full(sectors, z1)))
    verts = np.concatenate((bottom, top, [[0.0, 0.0, z0], [0.0, 0.0, z1]]))
    cb, ct = 2 * sectors, 2 * sectors + 1
    faces = []
    for j in range(sectors):
        k = (j + 1) % sectors
        faces += [(j, k, sectors + k), (j, sectors + k, sectors + j)]
        faces += [(cb, k, j), (ct, sectors + j, sectors + k)]
    return verts, np.array(faces, dtype=np.int32)


def cone(radius: float, z0: float, z1: float, sectors: int = 24) -> tuple[FloatArray, IntArray]:
    """A closed cone around local z, base at ``z0``, apex at ``z1``."""
    phi = np.linspace(0.0, 2 * math.pi, sectors, endpoint=False)
    base = np.column_stack((radius * np.cos(phi), radius * np.sin(phi), np.full(sectors, z0)))
    verts = np.concatenate((base, [[0.0, 0.0, z0], [0.0, 0.0, z1]]))
    cb, apex = sectors, sectors + 1
    faces = []
    for j in range(sectors):
        k = (j + 1) % sectors
        faces += [(cb, k, j), (j, k, apex)]
    return verts, np.array(faces, dtype=np.int32)


# --- tool specs ------------------------------------------------------------------------
def _size(spec: Mapping[str, Any], key: str, default: float | None = None) -> float:
    kind = spec.get("kind")
    if key not in spec or spec[key] is None:
        if default is None:
            raise ValueError(f"tool spec of kind {kind!r} needs {key!r} (metres), got {dict(spec)}")
        return default
    value = spec[key]
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"tool spec {kind!r}: {key!r} must be a number of metres, got {value!r}")
    if not math.isfinite(value) or value <= 0.0:
        raise ValueError(f"tool spec {kind!r}: {key!r} must be finite and > 0, got {value!r}")
    return float(value)


def _plate(length: float, width: float) -> tuple[FloatArray, IntArray]:
    """A blade or grip: a thin plate whose lower face is the plane z = 0, and a handle."""
    thick = BLADE_THICKNESS_REL * max(length, width)
    handle_r = 0.1 * min(length, width)
    return _merge(
        (
            box((length, width, thick), (0.0, 0.0, 0.5 * thick)),
            cylinder(handle_r, thick, thick + 0.5 * max(length, width)),
        )
    )


def tool_mesh(spec: Mapping[str, Any]) -> tuple[FloatArray, IntArray]:
    """The tool's triangle mesh in its own frame: ``(vertices (N, 3), faces (M, 3))``.

    Raises:
        ValueError: for a spec without a kind, a missing size, or a size that
            is not a positive finite number (the message names it).
    """
    kind = spec.get("kind")
    if not isinstance(kind, str) or not kind:
        raise ValueError(f"tool spec needs a non-empty string 'kind', got {dict(spec)}")
    if kind in ("trowel", "twist"):
        return _plate(_size(spec, "length_m"), _size(spec, "width_m"))
    if kind == "curving":
        radius = _size(spec, "radius_m")
        face = spec.get("face", "sphere")
        if face == "sphere":
            return sphere(radius, (0.0, 0.0, radius))
        if face == "cylinder":
            length = _size(spec, "length_m")
            verts, faces = cylinder(radius, -0.5 * length, 0.5 * length)
            # Axis along local x through (0, 0, r): (x, y, z) <- (z, y, r - x).
            turned = np.column_stack((verts[:, 2], verts[:, 1], radius - verts[:, 0]))
            return turned, faces[:, ::-1].copy()
        raise ValueError(f"tool spec 'curving': face must be 'sphere' or 'cylinder', got {face!r}")
    if kind in ("push", "swell"):
        return sphere(_size(spec, "tip_radius_m"))
    size = spec.get("radius_m", spec.get("size_m"))
    radius = _size({"kind": kind, "radius_m": size}, "radius_m", DEFAULT_MARKER_RADIUS_M)
    return sphere(radius)


def place(
    vertices: FloatArray, position_m: npt.ArrayLike, orientation_xyzw: npt.ArrayLike
) -> FloatArray:
    """Tool-frame vertices (N, 3) moved to a pose, world frame."""
    pos = np.asarray(position_m, dtype=np.float64).reshape(3)
    return vertices @ rotation_matrix(orientation_xyzw).T + pos


def tool_glyph(
    spec: Mapping[str, Any],
    position_m: npt.ArrayLike,
    orientation_xyzw: npt.ArrayLike = (0.0, 0.0, 0.0, 1.0),
    color: Rgba = TOOL_COLOR,
) -> Glyph:
    """The tool's shape at its pose, in world coordinates.

    Args:
        spec: the tool spec (``kind`` plus size parameters, see the module doc).
        position_m: reference point, shape (3,), metres.
        orientation_xyzw: world-from-tool quaternion.
        color: RGBA.

    Raises:
        ValueError: for a spec without a kind, a missing required size, or a
            size that is not a positive finite number (the message names it).
    """
    verts, faces = tool_mesh(spec)
    return Glyph(place(verts, position_m, orientation_xyzw), faces, color)


def arrow_glyph(
    origin_m: npt.ArrayLike,
    vector_m: npt.ArrayLike,
    radius_m: float,
    color: Rgba = ARROW_COLOR,
) -> Glyph:
    """An arrow from ``origin_m`` to ``origin_m + vector_m`` (shaft and head).

    Args:
        origin_m: tail point, shape (3,).
        vector_m: arrow vector, shape (3,), non-zero.
        radius_m: shaft radius; the head is 2.5 times wider.

    Raises:
        ValueError: for a zero or non-finite vector.
    """
    vec = np.asarray(vector_m, dtype=np.float64).reshape(3)
    length = float(np.linalg.norm(vec))
    if not math.isfinite(length) or length == 0.0:
        raise ValueError(f"arrow vector must be finite and non-zero, got {tuple(vec)}")
    head = min(0.3 * length, 6.0 * radius_m)
    verts, faces = _merge(
        (cylinder(radius_m, 0.0, length - head), cone(2.5 * radius_m, length - head, length))
    )
    # Turn local z onto the arrow's direction (antiparallel is handled by scipy).
    rot = Rotation.align_vectors([vec / length], [[0.0, 0.0, 1.0]])[0]
    return Glyph(rot.apply(verts) + np.asarray(origin_m, float).reshape(3), faces, color)
