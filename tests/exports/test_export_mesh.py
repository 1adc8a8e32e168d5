"""Triangle-mesh exports (OBJ, STL, PLY), read back with trimesh."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh
from export_cases import SURFACES, TOL

from visurf.errors import ExportError
from visurf.exports import export_form, tessellation
from visurf.forms import BSplineSurface


def _grid(surface: BSplineSurface, n_u: int, n_v: int) -> tuple[np.ndarray, np.ndarray]:
    (u0, u1), (v0, v1) = surface.domain
    u, v = np.meshgrid(np.linspace(u0, u1, n_u), np.linspace(v0, v1, n_v), indexing="ij")
    return u.reshape(-1), v.reshape(-1)


@pytest.mark.parametrize("fmt", ["obj", "ply"])
def test_vertices_lie_on_the_surface_with_bspline_normals(
    tmp_path: Path, surface: BSplineSurface, fmt: str
):
    n_u, n_v = 9, 7
    path = export_form(surface, tmp_path / f"mesh.{fmt}", resolution=(n_u, n_v))
    mesh = trimesh.load(path, process=False)
    assert len(mesh.vertices) == n_u * n_v
    assert len(mesh.faces) == 2 * (n_u - 1) * (n_v - 1)
    u, v = _grid(surface, n_u, n_v)
    # Vertex i*n_v + j is S(u_i, v_j), evaluated here point by point.
    np.testing.assert_allclose(mesh.vertices, surface.evaluate(u, v), rtol=0, atol=TOL)
    np.testing.assert_allclose(mesh.vertex_normals, surface.normal(u, v), rtol=0, atol=TOL)


def test_stl_triangles_lie_on_the_surface(tmp_path: Path, surface: BSplineSurface):
    n_u, n_v = 6, 8
    path = export_form(surface, tmp_path / "mesh.stl", resolution=(n_u, n_v))
    mesh = trimesh.load(path, process=False)
    _, _, faces = tessellation(surface, (n_u, n_v))
    assert len(mesh.faces) == len(faces) == 2 * (n_u - 1) * (n_v - 1)
    u, v = _grid(surface, n_u, n_v)
    want = surface.evaluate(u, v)[faces]  # (F, 3 corners, 3)
    np.testing.assert_allclose(mesh.triangles, want, rtol=0, atol=TOL)


def test_triangles_face_the_normal_side():
    # A smooth, non-degenerate surface: every triangle's winding agrees with S_u x S_v.
    surface = SURFACES["wavy-clamped-rational"]
    vertices, normals, faces = tessellation(surface, 20)
    tri = vertices[faces]
    face_normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    assert np.all(np.einsum("fd,fd->f", face_normals, normals[faces].mean(axis=1)) > 0)


def test_resolution_sets_the_vertex_count(tmp_path: Path):
    surface = SURFACES["flat-clamped"]
    mesh = trimesh.load(export_form(surface, tmp_path / "a.ply", resolution=3), process=False)
    assert len(mesh.vertices) == 9
    mesh = trimesh.load(export_form(surface, tmp_path / "b.obj"), process=False)
    assert len(mesh.vertices) == 65 * 65


@pytest.mark.parametrize("resolution", [1, (2, 1), (2,), "12", 2.5, True])
def test_bad_resolution_is_refused(tmp_path: Path, resolution: object):
    with pytest.raises(ExportError, match="resolution"):
        export_form(SURFACES["flat-clamped"], tmp_path / "m.obj", resolution=resolution)  # type: ignore[arg-type]
    assert list(tmp_path.iterdir()) == []


def test_a_curve_is_not_a_mesh(tmp_path: Path, curve):  # type: ignore[no-untyped-def]
    with pytest.raises(ExportError, match="curve"):
        export_form(curve, tmp_path / "c.stl")
    assert list(tmp_path.iterdir()) == []
