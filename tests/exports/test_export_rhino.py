"""Rhino .3dm export, read back with rhino3dm (openNURBS) and evaluated there."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import rhino3dm
from export_cases import TOL, curve_params, empty_end_span_forms, in_3d, surface_params

from visurf.exports import export_form
from visurf.forms import BSplineCurve, BSplineSurface


def _read_single(path: Path):  # type: ignore[no-untyped-def]
    model = rhino3dm.File3dm.Read(str(path))
    assert model is not None, f"rhino3dm could not read {path}"
    assert len(model.Objects) == 1
    assert model.Settings.ModelUnitSystem == rhino3dm.UnitSystem.Meters
    return model.Objects[0].Geometry


def test_surface_read_back_evaluates_like_the_form(tmp_path: Path, surface: BSplineSurface):
    path = export_form(surface, tmp_path / "form.3dm")
    srf = _read_single(path)
    assert isinstance(srf, rhino3dm.NurbsSurface)
    assert (srf.Degree(0), srf.Degree(1)) == surface.degree
    assert (srf.Points.CountU, srf.Points.CountV) == surface.shape
    assert srf.IsRational == surface.is_rational
    # openNURBS drops the superfluous first and last knot of each direction.
    ku, kv = surface.knots
    assert np.array_equal(list(srf.KnotsU), ku[1:-1])
    assert np.array_equal(list(srf.KnotsV), kv[1:-1])
    (u0, u1), (v0, v1) = surface.domain
    assert u0 == srf.Domain(0).T0 and u1 == srf.Domain(0).T1
    assert v0 == srf.Domain(1).T0 and v1 == srf.Domain(1).T1

    u, v = surface_params(surface)
    got = np.array(
        [[p.X, p.Y, p.Z] for p in (srf.PointAt(a, b) for a, b in zip(u, v, strict=True))]
    )
    np.testing.assert_allclose(got, surface.evaluate(u, v), rtol=0, atol=TOL)


def test_surface_weights_and_points_are_exact(tmp_path: Path, surface: BSplineSurface):
    srf = _read_single(export_form(surface, tmp_path / "form.3dm"))
    n_u, n_v = surface.shape
    w = np.ones(surface.shape) if surface.weights is None else surface.weights
    hom = np.array(
        [[[(q := srf.Points[i, j]).X, q.Y, q.Z, q.W] for j in range(n_v)] for i in range(n_u)]
    )
    # Stored homogeneous: (w x, w y, w z, w).
    np.testing.assert_array_equal(hom[..., 3], w)
    np.testing.assert_allclose(hom[..., :3] / hom[..., 3:], surface.control_points, rtol=1e-15)


def test_curve_read_back_evaluates_like_the_form(tmp_path: Path, curve: BSplineCurve):
    crv = _read_single(export_form(curve, tmp_path / "curve.3dm"))
    assert isinstance(crv, rhino3dm.NurbsCurve)
    assert crv.Degree == curve.degree
    assert len(crv.Points) == curve.n_control
    assert np.array_equal(list(crv.Knots), curve.knots[1:-1])
    t = curve_params(curve)
    got = np.array([[p.X, p.Y, p.Z] for p in (crv.PointAt(x) for x in t)])
    np.testing.assert_allclose(got, in_3d(curve.evaluate(t)), rtol=0, atol=TOL)


def test_rational_quarter_circle_stays_on_the_circle(tmp_path: Path):
    # Closed form: degree 2, weights (1, sqrt(1/2), 1) is exactly the unit quarter circle.
    w = np.sqrt(0.5)
    arc = BSplineCurve(2, [0, 0, 0, 1, 1, 1], [[1, 0, 0], [1, 1, 0], [0, 1, 0]], [1, w, 1])
    crv = _read_single(export_form(arc, tmp_path / "arc.3dm"))
    pts = np.array([[p.X, p.Y, p.Z] for p in (crv.PointAt(t) for t in np.linspace(0, 1, 101))])
    np.testing.assert_allclose(np.linalg.norm(pts, axis=1), 1.0, rtol=0, atol=1e-12)


def test_domain_on_empty_end_spans_keeps_the_shape(tmp_path: Path):
    curve, surface = empty_end_span_forms()
    crv = _read_single(export_form(curve, tmp_path / "c.3dm"))
    # The two control points that never shape the domain are left out.
    assert len(crv.Points) == curve.n_control - 2
    t = curve_params(curve)
    got = np.array([[p.X, p.Y, p.Z] for p in (crv.PointAt(x) for x in t)])
    np.testing.assert_allclose(got, curve.evaluate(t), rtol=0, atol=TOL)

    srf = _read_single(export_form(surface, tmp_path / "s.3dm"))
    assert (srf.Points.CountU, srf.Points.CountV) == (4, 4)
    u, v = surface_params(surface)
    got = np.array(
        [[p.X, p.Y, p.Z] for p in (srf.PointAt(a, b) for a, b in zip(u, v, strict=True))]
    )
    np.testing.assert_allclose(got, surface.evaluate(u, v), rtol=0, atol=TOL)
