"""IGES 5.3 export, written by hand: exact NURBS as entities 128 and 126.

An IGES file is a sequence of 80-column ASCII records, each tagged in column
73 with its section letter and numbered in columns 74-80:

- ``S`` start: free text for humans;
- ``G`` global: delimiters, sender, units, precision, dates (free format);
- ``D`` directory: two records per entity, nine 8-column fields each;
- ``P`` parameter data: the entity's values in columns 1-64, free format,
  ending with the record delimiter; columns 66-72 point back to the entity's
  first ``D`` record;
- ``T`` terminate: the record count of each section.

Entity 128 (rational B-spline surface) and 126 (rational B-spline curve) hold
the full textbook knot vectors, weights and control points, with the first
index running fastest, and the parameter range explicitly, so clamped and
unclamped knots alike go across unchanged. Reals are written with Python's
``repr`` (the shortest decimal that reads back to the same double) so nothing
is lost; IGES wants a decimal point in a real, so ``1e-05`` becomes
``1.0E-05``.
"""

from __future__ import annotations

import datetime as dt
import logging
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from visurf import __version__
from visurf._atomic import write_atomically
from visurf.errors import ExportError
from visurf.exports._common import check_form, points_3d
from visurf.forms import BSplineCurve, BSplineSurface
from visurf.typing import FloatArray

logger = logging.getLogger(__name__)

PARAMETER_DELIMITER = ","
RECORD_DELIMITER = ";"
#: Record width and the data columns of the G / S and P sections.
RECORD_COLUMNS = 80
GLOBAL_COLUMNS = 72
PARAMETER_COLUMNS = 64
#: Global-section version flag for IGES 5.3.
IGES_VERSION_FLAG = 11
#: Global-section units flag and name: metres.
UNITS_FLAG_METRES = 6
UNITS_NAME_METRES = "M"
ENTITY_CURVE = 126
ENTITY_SURFACE = 128
#: Characters of the file name kept in the global section (a value never spans records).
FILE_NAME_CHARS = 60
#: Relative tolerance for the closed / planar property flags (informative only).
PROPERTY_TOL_REL = 1e-12


def real(x: float) -> str:
    """An IGES real that reads back to exactly ``x`` (``repr`` with a decimal point).

    Raises:
        ExportError: for NaN or infinity, which IGES cannot hold.
    """
    value = float(x)
    if not np.isfinite(value):
        raise ExportError(f"IGES cannot hold the non-finite number {value!r}")
    mantissa, e, exponent = repr(value).partition("e")
    if "." not in mantissa:
        mantissa += ".0"
    return mantissa + ("E" + exponent if e else "")


def hollerith(text: str) -> str:
    """``text`` as an IGES Hollerith string ``nHtext`` (non-ASCII replaced by ``?``)."""
    ascii_text = text.encode("ascii", "replace").decode("ascii")
    return f"{len(ascii_text)}H{ascii_text}"


def pack(values: Sequence[str], width: int) -> list[str]:
    """Free-format values, delimited, packed into lines of at most ``width`` columns.

    Each value is followed by the parameter delimiter, the last by the record
    delimiter. A value is never split across lines, so any reader that joins
    the lines finds every value whole.

    Raises:
        ExportError: if one value is wider than a line.
    """
    lines: list[str] = []
    current = ""
    for i, value in enumerate(values):
        token = value + (RECORD_DELIMITER if i == len(values) - 1 else PARAMETER_DELIMITER)
        if len(token) > width:
            raise ExportError(f"IGES value {value!r} is wider than {width} columns")
        if len(current) + len(token) > width:
            lines.append(current)
            current = token
        else:
            current += token
    lines.append(current)
    return lines


def _record(data: str, section: str, seq: int) -> str:
    return f"{data:<{GLOBAL_COLUMNS}}{section}{seq:>7}"


def _fields(values: Sequence[object]) -> str:
    return "".join(f"{v!s:>8}" for v in values)


def _flag(condition: bool) -> str:
    return "1" if condition else "0"


def _close(a: FloatArray, b: FloatArray, scale: float) -> bool:
    return bool(np.all(np.abs(a - b) <= PROPERTY_TOL_REL * max(scale, 1.0)))


def _surface_parameters(surface: BSplineSurface) -> list[str]:
    (p, q), (n_u, n_v) = surface.degree, surface.shape
    ku, kv = surface.knots
    (u0, u1), (v0, v1) = surface.domain
    pts = points_3d(surface.control_points, what="IGES")
    w = np.ones((n_u, n_v)) if surface.weights is None else surface.weights
    scale = float(np.max(np.abs(pts)))
    samples_u, samples_v = np.linspace(u0, u1, 17), np.linspace(v0, v1, 17)
    closed_u = _close(surface.evaluate(u0, samples_v), surface.evaluate(u1, samples_v), scale)
    closed_v = _close(surface.evaluate(samples_u, v0), surface.evaluate(samples_u, v1), scale)
    values = [str(ENTITY_SURFACE), str(n_u - 1), str(n_v - 1), str(p), str(q)]
    values += [_flag(closed_u), _flag(closed_v), _flag(not surface.is_rational), "0", "0"]
    values += [real(k) for k in ku]
    values += [real(k) for k in kv]
    # The first index (u) runs fastest: W(0,0), W(1,0), ..., W(K1,K2).
    values += [real(x) for x in w.T.reshape(-1)]
    values += [real(x) for x in pts.transpose(1, 0, 2).reshape(-1)]
    values += [real(u0), real(u1), real(v0), real(v1)]
    return values


def _curve_parameters(curve: BSplineCurve) -> list[str]:
    p, n = curve.degree, curve.n_control
    t0, t1 = curve.domain
    pts = points_3d(curve.control_points, what="IGES")
    w = np.ones(n) if curve.weights is None else curve.weights
    scale = float(np.max(np.abs(pts)))
    closed = _close(curve.evaluate(t0), curve.evaluate(t1), scale)
    normal = _plane_normal(pts, scale)
    values = [str(ENTITY_CURVE), str(n - 1), str(p)]
    values += [_flag(normal is not None), _flag(closed), _flag(not curve.is_rational), "0"]
    values += [real(k) for k in curve.knots]
    values += [real(x) for x in w]
    values += [real(x) for x in pts.reshape(-1)]
    values += [real(t0), real(t1)]
    values += [real(c) for c in (normal if normal is not None else np.zeros(3))]
    return values


def _plane_normal(pts: FloatArray, scale: float) -> FloatArray | None:
    """Unit normal of a plane holding every control point, or None if none does.

    The smallest right singular vector of the centred points is normal to the
    best plane; the points lie in it when the smallest singular value vanishes
    (collinear points lie in many planes, and this picks one).
    """
    _, sing, vt = np.linalg.svd(pts - pts.mean(axis=0), full_matrices=True)
    smallest = sing[2] if sing.size == 3 else 0.0
    if smallest > PROPERTY_TOL_REL * max(scale, 1.0):
        return None
    normal = vt[2]
    return -normal if normal[2] < 0 else normal


def _global_section(file_name: str, max_coord: float, stamp: str) -> list[str]:
    values = [
        hollerith(PARAMETER_DELIMITER),
        hollerith(RECORD_DELIMITER),
        hollerith("visurf-form"),  # product id (sender)
        hollerith(file_name[-FILE_NAME_CHARS:]),
        hollerith(f"ViSurf {__version__}"),  # native system
        hollerith("visurf.exports IGES 5.3"),  # preprocessor
        "32",  # bits in an integer
        "38",  # single precision: max power of ten
        "6",  # single precision: significant digits
        "308",  # double precision: max power of ten
        "15",  # double precision: significant digits
        hollerith("visurf-form"),  # product id (receiver)
        real(1.0),  # model space scale
        str(UNITS_FLAG_METRES),
        hollerith(UNITS_NAME_METRES),
        "1",  # line weight gradations
        real(0.001),  # width of the widest line (model units)
        hollerith(stamp),  # file generated
        real(1e-9),  # minimum intended resolution (model units)
        real(max(max_coord, 1e-9)),  # approximate maximum coordinate
        hollerith("ViSurf"),  # author
        hollerith("ViSurf"),  # organization
        str(IGES_VERSION_FLAG),
        "0",  # drafting standard: none
        hollerith(stamp),  # model created / modified
    ]
    return pack(values, GLOBAL_COLUMNS)


def iges_text(
    form: BSplineCurve | BSplineSurface,
    file_name: str = "visurf.igs",
    *,
    timestamp: dt.datetime | None = None,
) -> str:
    """The whole IGES file for one form, as text of 80-column records.

    Args:
        form: the curve or surface.
        file_name: name recorded in the global section.
        timestamp: generation time recorded in the global section (default: now, UTC).

    Raises:
        ExportError: for control points with more than 3 coordinates.
    """
    form = check_form(form, what="IGES")
    if isinstance(form, BSplineSurface):
        entity, label, params = ENTITY_SURFACE, "SURFACE", _surface_parameters(form)
    else:
        entity, label, params = ENTITY_CURVE, "CURVE", _curve_parameters(form)
    stamp = (timestamp or dt.datetime.now(dt.UTC)).strftime("%Y%m%d.%H%M%S")
    max_coord = float(np.max(np.abs(points_3d(form.control_points, what="IGES"))))

    start = [_record("ViSurf B-spline form, exact NURBS (IGES 5.3).", "S", 1)]
    glob = [
        _record(line, "G", i + 1)
        for i, line in enumerate(_global_section(file_name, max_coord, stamp))
    ]
    p_lines = pack(params, PARAMETER_COLUMNS)
    de_seq, p_start = 1, 1
    directory = [
        _record(_fields([entity, p_start, 0, 0, 0, 0, 0, 0, "00000000"]), "D", de_seq),
        _record(_fields([entity, 0, 0, len(p_lines), 0, "", "", label, 0]), "D", de_seq + 1),
    ]
    parameters = [
        _record(f"{line:<{PARAMETER_COLUMNS}} {de_seq:>7}", "P", p_start + i)
        for i, line in enumerate(p_lines)
    ]
    counts = f"S{len(start):>7}G{len(glob):>7}D{len(directory):>7}P{len(parameters):>7}"
    terminate = [_record(counts, "T", 1)]
    records = start + glob + directory + parameters + terminate
    for rec in records:
        if len(rec) != RECORD_COLUMNS:  # pragma: no cover - guarded by construction
            raise ExportError(f"IGES record is {len(rec)} columns, not {RECORD_COLUMNS}: {rec!r}")
    return "\n".join(records) + "\n"


def write_iges(form: BSplineCurve | BSplineSurface, path: str | os.PathLike[str]) -> Path:
    """Write ``form`` as an IGES 5.3 file (entity 128 or 126, units: metres).

    Raises:
        ExportError: for an unwritable path or a form IGES cannot hold.
    """
    text = iges_text(form, Path(path).name)

    def write(tmp: Path) -> None:
        tmp.write_text(text, encoding="ascii", newline="\n")

    return write_atomically(path, write, what="IGES", error=ExportError)
