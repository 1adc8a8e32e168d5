"""STEP export (optional extra ``step``), read back with OpenCASCADE's STEP reader.

OpenCASCADE writes 12 significant digits, so the comparison is to 1e-9 in
position, not bit-exact (the .3dm and IGES tests check that).
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest
from export_cases import SURFACES, TOL, curve_params, empty_end_span_forms, in_3d, surface_params
from occ_read import SKIP_REASON, read_curve, read_surface, xyz

from visurf.errors import ExportError
from visurf.exports import export_form
from visurf.forms import BSplineCurve, BSplineSurface

# make test installs the 'step' extra, so CI runs these; a user without it skips them.
needs_occ = pytest.mark.skipif(importlib.util.find_spec("OCP") is None, reason=SKIP_REASON)


@needs_occ
def test_surface_read_back_evaluates_like_the_form(tmp_path: Path, surface: BSplineSurface):
    geom = read_surface(export_form(surface, tmp_path / "form.step"))
    assert (geom.UDegree(), geom.VDegree()) == surface.degree
    assert (geom.NbUPoles(), geom.NbVPoles()) == surface.shape
    assert geom.IsURational() or geom.IsVRational() or not surface.is_rational
    (u0, u1), (v0, v1) = surface.domain
    np.testing.assert_allclose(geom.Bounds(), (u0, u1, v0, v1), rtol=1e-12, atol=0)
    u, v = surface_params(surface)
    got = np.array([xyz(geom.Value(a, b)) for a, b in zip(u, v, strict=True)])
    np.testing.assert_allclose(got, surface.evaluate(u, v), rtol=0, atol=TOL)
    if surface.weights is not None:
        n_u, n_v = surface.shape
        w = np.array([[geom.Weight(i + 1, j + 1) for j in range(n_v)] for i in range(n_u)])
        np.testing.assert_allclose(w, surface.weights, rtol=1e-11)


@needs_occ
def test_curve_read_back_evaluates_like_the_form(tmp_path: Path, curve: BSplineCurve):
    geom = read_curve(export_form(curve, tmp_path / "curve.stp"))
    assert geom.Degree() == curve.degree and geom.NbPoles() == curve.n_control
    t = curve_params(curve)
    got = np.array([xyz(geom.Value(x)) for x in t])
    np.testing.assert_allclose(got, in_3d(curve.evaluate(t)), rtol=0, atol=TOL)


@needs_occ
def test_empty_end_spans_keep_the_shape(tmp_path: Path):
    curve, surface = empty_end_span_forms()
    geom = read_surface(export_form(surface, tmp_path / "s.step"))
    assert (geom.NbUPoles(), geom.NbVPoles()) == (4, 4)
    u, v = surface_params(surface)
    got = np.array([xyz(geom.Value(a, b)) for a, b in zip(u, v, strict=True)])
    np.testing.assert_allclose(got, surface.evaluate(u, v), rtol=0, atol=TOL)
    crv = read_curve(export_form(curve, tmp_path / "c.step"))
    t = curve_params(curve)
    got = np.array([xyz(crv.Value(x)) for x in t])
    np.testing.assert_allclose(got, curve.evaluate(t), rtol=0, atol=TOL)


@needs_occ
def test_file_is_in_metres(tmp_path: Path):
    text = export_form(SURFACES["flat-clamped"], tmp_path / "m.step").read_text()
    assert "SI_UNIT($,.METRE.)" in text and "B_SPLINE_SURFACE_WITH_KNOTS" in text


def test_without_opencascade_the_error_says_how_to_install(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
):
    # Hide OCP (installed or not): every import of it now fails like a missing package.
    for name in {m for m in sys.modules if m.startswith("OCP.")} | {"OCP"}:
        monkeypatch.setitem(sys.modules, name, None)
    with pytest.raises(ExportError, match=r"pip install 'visurf\[step\]'"):
        export_form(SURFACES["flat-clamped"], tmp_path / "a.step")
    assert list(tmp_path.iterdir()) == []
