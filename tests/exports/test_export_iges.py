"""IGES export, read back by two readers that share no code with the writer.

- ``pyiges`` (an independent IGES reader) gives the knots, weights and
  control points of entities 128 and 126; they are evaluated with scipy's
  B-spline basis and compared with ``form.evaluate``.
- :func:`read_iges` below is a small reader written from the IGES 5.3 spec
  (fixed 80-column records, free-format parameters with Hollerith strings).
  It checks the file's structure and gives the parameter ranges, which
  pyiges 0.3 misreads for entity 128.
"""

from __future__ import annotations

import datetime as dt
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyiges
import pytest
from export_cases import (
    TOL,
    curve_params,
    empty_end_span_forms,
    in_3d,
    scipy_nurbs_curve,
    scipy_nurbs_surface,
    surface_params,
)
from occ_read import read_curve, read_surface, xyz

from visurf.errors import ExportError
from visurf.exports import export_form, iges_text
from visurf.exports._iges import real
from visurf.forms import BSplineCurve, BSplineSurface

# --- a reader from the spec ----------------------------------------------------------
_HOLLERITH = re.compile(r"(\d+)H")


def parse_free(text: str, pdelim: str = ",", rdelim: str = ";") -> list[str]:
    """Free-format values up to the record delimiter (IGES 5.3, section 2.2.3).

    A Hollerith string ``nH...`` holds exactly n characters, delimiters included.
    """
    values: list[str] = []
    i = 0
    while True:
        while text[i] == " ":
            i += 1
        m = _HOLLERITH.match(text, i)
        if m:
            n = int(m[1])
            values.append(text[m.end() : m.end() + n])
            i = m.end() + n
        else:
            j = i
            while text[j] not in (pdelim, rdelim):
                j += 1
            values.append(text[i:j].strip())
            i = j
        while text[i] == " ":
            i += 1
        delim = text[i]
        i += 1
        if delim == rdelim:
            return values
        assert delim == pdelim, f"expected a delimiter at {i}: {text[i - 10 : i + 10]!r}"


@dataclass
class IgesEntity:
    type: int
    form: int
    params: list[str]


@dataclass
class IgesFile:
    start: str
    glob: list[str]
    entities: list[IgesEntity]


def read_iges(path: Path) -> IgesFile:
    text = path.read_text(encoding="ascii")
    assert text.endswith("\n")
    records = text[:-1].split("\n")
    sections: dict[str, list[str]] = {s: [] for s in "SGDPT"}
    order = []
    for rec in records:
        assert len(rec) == 80, f"record is {len(rec)} columns: {rec!r}"
        letter, seq = rec[72], int(rec[73:80])
        assert letter in sections, rec
        if not order or order[-1] != letter:
            order.append(letter)
        sections[letter].append(rec)
        assert seq == len(sections[letter]), f"{letter} records out of sequence at {seq}"
    assert order == list("SGDPT"), f"sections in order {order}"
    term = sections["T"][0]
    counts = {term[8 * k]: int(term[8 * k + 1 : 8 * k + 8]) for k in range(4)}
    assert counts == {s: len(sections[s]) for s in "SGDP"}

    glob = parse_free("".join(r[:72] for r in sections["G"]))
    pdelim, rdelim = glob[0], glob[1]
    d = sections["D"]
    assert len(d) % 2 == 0
    entities = []
    for k in range(0, len(d), 2):
        f1 = [d[k][8 * c : 8 * c + 8] for c in range(9)]
        f2 = [d[k + 1][8 * c : 8 * c + 8] for c in range(9)]
        assert int(f1[0]) == int(f2[0]), "entity type differs between the two D records"
        first, count = int(f1[1]), int(f2[3])
        p_recs = sections["P"][first - 1 : first - 1 + count]
        assert len(p_recs) == count
        for rec in p_recs:  # columns 66-72 point back to the first D record
            assert rec[64] == " " and int(rec[65:72]) == k + 1
        params = parse_free("".join(r[:64] for r in p_recs), pdelim, rdelim)
        assert int(params[0]) == int(f1[0])
        entities.append(IgesEntity(int(f1[0]), int(f2[4]), params[1:]))
    return IgesFile(" ".join(r[:72].strip() for r in sections["S"]), glob, entities)


# --- tests ----------------------------------------------------------------------------
def _pyiges_net(entity, n_u: int, n_v: int) -> tuple[np.ndarray, np.ndarray]:  # type: ignore[no-untyped-def]
    # The first index (u) runs fastest in the file.
    pts = np.asarray(entity.control_points()).reshape(n_v, n_u, 3).transpose(1, 0, 2)
    w = np.asarray(entity.weights).reshape(n_v, n_u).T
    return pts, w


def test_surface_is_entity_128_read_back_exactly(tmp_path: Path, surface: BSplineSurface):
    path = export_form(surface, tmp_path / "form.igs")
    (srf,) = pyiges.read(str(path)).bspline_surfaces()
    n_u, n_v = surface.shape
    assert (srf.k1 + 1, srf.k2 + 1) == (n_u, n_v)
    assert (srf.m1, srf.m2) == surface.degree
    ku, kv = surface.knots
    # Written with repr: every number reads back to the same double.
    np.testing.assert_array_equal(srf.knot1, ku)
    np.testing.assert_array_equal(srf.knot2, kv)
    pts, w = _pyiges_net(srf, n_u, n_v)
    np.testing.assert_array_equal(pts, surface.control_points)
    np.testing.assert_array_equal(
        w, np.ones(surface.shape) if surface.weights is None else surface.weights
    )

    (entity,) = read_iges(path).entities
    assert entity.type == 128 and entity.form == 0
    flags = [int(x) for x in entity.params[4:9]]
    assert flags[2] == (0 if surface.is_rational else 1)  # PROP3: 1 = polynomial
    (u0, u1), (v0, v1) = surface.domain
    assert [float(x) for x in entity.params[-4:]] == [u0, u1, v0, v1]

    u, v = surface_params(surface)
    got = scipy_nurbs_surface((srf.m1, srf.m2), (srf.knot1, srf.knot2), pts, w, u, v)
    np.testing.assert_allclose(got, surface.evaluate(u, v), rtol=0, atol=TOL)


def test_curve_is_entity_126_read_back_exactly(tmp_path: Path, curve: BSplineCurve):
    path = export_form(curve, tmp_path / "curve.iges")
    (crv,) = pyiges.read(str(path)).bsplines()
    assert (curve.n_control, curve.degree) == (crv.K + 1, crv.M)
    np.testing.assert_array_equal(crv.T, curve.knots)
    w = np.ones(curve.n_control) if curve.weights is None else curve.weights
    np.testing.assert_array_equal(crv.W, w)
    pts = np.asarray(crv.control_points)
    np.testing.assert_array_equal(pts, in_3d(curve.control_points))
    assert curve.domain == (crv.V0, crv.V1)

    (entity,) = read_iges(path).entities
    assert entity.type == 126
    planar, _closed, polynomial, periodic = (int(x) for x in entity.params[2:6])
    assert polynomial == (0 if curve.is_rational else 1) and periodic == 0
    if curve.dim == 2:  # a plane curve is flagged planar with the z axis as normal
        assert planar == 1
        assert [float(x) for x in entity.params[-3:]] == [0.0, 0.0, 1.0]

    t = curve_params(curve)
    got = scipy_nurbs_curve(crv.M, np.asarray(crv.T), pts, np.asarray(crv.W), t)
    np.testing.assert_allclose(got, in_3d(curve.evaluate(t)), rtol=0, atol=TOL)


def test_empty_end_spans_are_written_as_they_are(tmp_path: Path):
    curve, surface = empty_end_span_forms()
    (srf,) = pyiges.read(str(export_form(surface, tmp_path / "s.igs"))).bspline_surfaces()
    pts, w = _pyiges_net(srf, *surface.shape)
    u, v = surface_params(surface)
    got = scipy_nurbs_surface(surface.degree, (srf.knot1, srf.knot2), pts, w, u, v)
    np.testing.assert_allclose(got, surface.evaluate(u, v), rtol=0, atol=TOL)
    (crv,) = pyiges.read(str(export_form(curve, tmp_path / "c.igs"))).bsplines()
    assert (crv.V0, crv.V1) == curve.domain == (0.3, 0.8)


def test_global_section_states_units_version_and_delimiters(tmp_path: Path):
    surface = next(iter(_surfaces_for_global()))
    path = export_form(surface, tmp_path / "units.igs")
    g = read_iges(path).glob
    assert g[0:2] == [",", ";"]
    assert g[3] == "units.igs"
    assert int(g[13]) == 6 and g[14] == "M"  # metres
    assert int(g[22]) == 11  # IGES 5.3
    assert float(g[19]) == float(np.max(np.abs(surface.control_points)))


def _surfaces_for_global():  # type: ignore[no-untyped-def]
    from export_cases import SURFACES

    yield SURFACES["wavy-clamped-rational"]


def test_output_is_deterministic_for_a_given_timestamp():
    from export_cases import SURFACES

    stamp = dt.datetime(2026, 1, 2, 3, 4, 5, tzinfo=dt.UTC)
    a = iges_text(SURFACES["unclamped"], "a.igs", timestamp=stamp)
    assert a == iges_text(SURFACES["unclamped"], "a.igs", timestamp=stamp)
    assert "15H20260102.030405" in a.replace("\n", "")


@pytest.mark.parametrize(
    "x", [0.0, -0.0, 1.0, 0.1 + 0.2, 1e-5, -2.5e-300, 5e-324, 1.7976931348623157e308, 123456789.0]
)
def test_reals_are_lossless_and_carry_a_decimal_point(x: float):
    text = real(x)
    assert "." in text and "e" not in text
    assert float(text) == x and np.signbit(float(text)) == np.signbit(x)


@pytest.mark.parametrize("x", [float("nan"), float("inf"), -float("inf")])
def test_non_finite_reals_are_refused(x: float):
    with pytest.raises(ExportError, match="non-finite"):
        real(x)


def test_long_parameter_records_never_split_a_number(tmp_path: Path):
    # Many control points: the parameter record spans hundreds of lines.
    rng = np.random.default_rng(1)
    n = 40
    knots = np.concatenate(([0.0] * 4, np.sort(rng.uniform(0, 1, n - 4)), [1.0] * 4))
    surface = BSplineSurface((3, 3), (knots, knots), rng.normal(size=(n, n, 3)) * 1e-7)
    path = export_form(surface, tmp_path / "big.igs")
    (entity,) = read_iges(path).entities
    body = [line[:64].rstrip() for line in path.read_text().splitlines() if line[72] == "P"]
    assert len(body) > 100
    assert all(line.endswith((",", ";")) for line in body)
    (srf,) = pyiges.read(str(path)).bspline_surfaces()
    pts, _ = _pyiges_net(srf, n, n)
    np.testing.assert_array_equal(pts, surface.control_points)
    assert len(entity.params) == 9 + 2 * (n + 4) + 4 * n * n + 4


def test_opencascade_reads_the_same_surface(tmp_path: Path, surface: BSplineSurface):
    # A third reader (OpenCASCADE's IGES translator), where the optional extra is installed.
    geom = read_surface(export_form(surface, tmp_path / "occ.igs"))
    assert (geom.UDegree(), geom.VDegree()) == surface.degree
    u, v = surface_params(surface)
    got = np.array([xyz(geom.Value(a, b)) for a, b in zip(u, v, strict=True)])
    np.testing.assert_allclose(got, surface.evaluate(u, v), rtol=0, atol=TOL)


def test_opencascade_reads_the_same_curve(tmp_path: Path, curve: BSplineCurve):
    geom = read_curve(export_form(curve, tmp_path / "occ.igs"))
    t = curve_params(curve)
    got = np.array([xyz(geom.Value(x)) for x in t])
    np.testing.assert_allclose(got, in_3d(curve.evaluate(t)), rtol=0, atol=TOL)


def test_a_long_file_name_is_shortened_in_the_global_section(tmp_path: Path):
    from export_cases import SURFACES

    name = "a-very-long-descriptive-name-" * 4 + ".igs"
    path = export_form(SURFACES["flat-clamped"], tmp_path / name)
    assert path.name == name
    assert read_iges(path).glob[3] == name[-60:]


def test_closed_and_planar_flags_follow_the_geometry(tmp_path: Path):
    # A closed planar loop: clamped, first control point == last.
    loop = BSplineCurve(
        2,
        [0, 0, 0, 0.25, 0.5, 0.75, 1, 1, 1],
        [[1, 0, 5], [1, 1, 5], [-1, 1, 5], [-1, -1, 5], [1, -1, 5], [1, 0, 5]],
    )
    (entity,) = read_iges(export_form(loop, tmp_path / "loop.igs")).entities
    planar, closed = int(entity.params[2]), int(entity.params[3])
    assert (planar, closed) == (1, 1)
    assert [float(x) for x in entity.params[-3:]] == [0.0, 0.0, 1.0]
    twisted = BSplineCurve(2, [0, 0, 0, 0.5, 1, 1, 1], [[0, 0, 0], [1, 0, 0], [1, 1, 0], [1, 1, 1]])
    (entity,) = read_iges(export_form(twisted, tmp_path / "twisted.igs")).entities
    assert (int(entity.params[2]), int(entity.params[3])) == (0, 0)

    # A tube closed in u: the first and last rows of the net coincide.
    angles = np.linspace(0, 2 * np.pi, 7)[:-1]
    ring = np.column_stack((np.cos(angles), np.sin(angles)))
    ring = np.vstack((ring, ring[:1]))  # 7 points, closed
    net = np.stack([np.column_stack((ring, np.full(7, z))) for z in (0.0, 0.5, 1.0)], axis=1)
    knots_u = np.concatenate(([0.0] * 3, np.linspace(0, 1, 6)[1:-1], [1.0] * 3))
    tube = BSplineSurface((2, 1), (knots_u, [0, 0, 0.5, 1, 1]), net)
    (entity,) = read_iges(export_form(tube, tmp_path / "tube.igs")).entities
    assert [int(x) for x in entity.params[4:6]] == [1, 0]  # PROP1 closed in u, PROP2 not in v
