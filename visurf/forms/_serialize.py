"""Lossless serialization of forms: ``to_dict`` / ``form_from_dict`` and JSON files.

File format ``visurf.form`` version 1 (JSON, UTF-8)::

    {
      "format": "visurf.form",
      "version": 1,
      "type": "curve" | "surface",
      "degree": p            | [p, q],
      "knots": [k0, k1, ...] | [[ku...], [kv...]],
      "control_points": [[x, y(, z)], ...] | [[[x, y, z], ...], ...],   # (n, dim) | (n_u, n_v, 3)
      "weights": null | [w...] | [[w...], ...]
    }

Numbers are written with Python's shortest round-trip ``repr``, so reading a
file back gives bit-identical floats. NaN and infinity are rejected on both
ends. Readers reject unknown ``format``, a ``version`` newer than they know,
missing or extra fields, naming the field.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

from visurf._atomic import write_json_atomically
from visurf._load import FORM, load_data
from visurf.errors import FormatError, InvalidFormError
from visurf.typing import FormLike

if TYPE_CHECKING:
    from visurf.forms._curve import BSplineCurve
    from visurf.forms._surface import BSplineSurface

FORM_FORMAT = "visurf.form"
FORM_VERSION = 1
_FIELDS = {"format", "version", "type", "degree", "knots", "control_points", "weights"}


def _header(kind: str) -> dict[str, Any]:
    return {"format": FORM_FORMAT, "version": FORM_VERSION, "type": kind}


def curve_to_dict(curve: BSplineCurve) -> dict[str, Any]:
    """The mapping of a curve (see the module docstring for the layout)."""
    return {
        **_header("curve"),
        "degree": curve.degree,
        "knots": curve.knots.tolist(),
        "control_points": curve.control_points.tolist(),
        "weights": None if curve.weights is None else curve.weights.tolist(),
    }


def surface_to_dict(surface: BSplineSurface) -> dict[str, Any]:
    """The mapping of a surface (see the module docstring for the layout)."""
    return {
        **_header("surface"),
        "degree": list(surface.degree),
        "knots": [surface.knots[0].tolist(), surface.knots[1].tolist()],
        "control_points": surface.control_points.tolist(),
        "weights": None if surface.weights is None else surface.weights.tolist(),
    }


def form_from_dict(data: Any) -> BSplineCurve | BSplineSurface:
    """Rebuild a form from :meth:`to_dict` output, validating everything.

    Raises:
        FormatError: for a wrong format name, a future version, or a missing,
            extra or ill-typed field (the message names it).
        InvalidFormError: if the form itself breaks a rule.
    """
    from visurf.forms._curve import BSplineCurve
    from visurf.forms._surface import BSplineSurface

    if not isinstance(data, dict):
        raise FormatError(f"a form must be a JSON object, got {type(data).__name__}")
    if data.get("format") != FORM_FORMAT:
        raise FormatError(f"field 'format' must be {FORM_FORMAT!r}, got {data.get('format')!r}")
    version = data.get("version")
    if not isinstance(version, int) or isinstance(version, bool) or version < 1:
        raise FormatError(f"field 'version' must be a positive integer, got {version!r}")
    if version > FORM_VERSION:
        raise FormatError(
            f"field 'version' is {version}, newer than this ViSurf reads ({FORM_VERSION}); upgrade ViSurf"
        )
    missing = _FIELDS - data.keys()
    if missing:
        raise FormatError(f"form is missing field(s) {sorted(missing)}")
    extra = data.keys() - _FIELDS
    if extra:
        raise FormatError(f"form has unknown field(s) {sorted(extra)}")
    kind = data["type"]
    try:
        if kind == "curve":
            if not isinstance(data["degree"], int):
                raise FormatError(
                    f"field 'degree' of a curve must be an integer, got {data['degree']!r}"
                )
            return BSplineCurve(
                data["degree"], data["knots"], data["control_points"], data["weights"]
            )
        if kind == "surface":
            deg, knots = data["degree"], data["knots"]
            if not (
                isinstance(deg, list) and len(deg) == 2 and all(isinstance(d, int) for d in deg)
            ):
                raise FormatError(f"field 'degree' of a surface must be [p, q], got {deg!r}")
            if not (isinstance(knots, list) and len(knots) == 2):
                raise FormatError("field 'knots' of a surface must be [knots_u, knots_v]")
            return BSplineSurface(
                (deg[0], deg[1]), (knots[0], knots[1]), data["control_points"], data["weights"]
            )
    except (TypeError, ValueError) as err:
        if isinstance(err, FormatError | InvalidFormError):
            raise
        raise FormatError(f"form fields have the wrong shape or type: {err}") from err
    raise FormatError(f"field 'type' must be 'curve' or 'surface', got {kind!r}")


def as_form(value: object) -> BSplineCurve | BSplineSurface:
    """``value``, typed as a form, if it is a curve or a surface (a message's form).

    Raises:
        TypeError: for anything else.
    """
    from visurf.forms._curve import BSplineCurve
    from visurf.forms._surface import BSplineSurface

    if not isinstance(value, BSplineCurve | BSplineSurface):
        raise TypeError(f"expected a BSplineCurve or BSplineSurface, got {type(value).__name__}")
    return value


def form_json(form: BSplineCurve | BSplineSurface, text: str | None = None) -> str:
    """The form's mapping as compact JSON text (``separators=(",", ":")``), kept with the value.

    A recording writes every form state it sees; encoding a large net costs
    about a microsecond per number with the interpreter lock held, so the text
    is made once per value, and may be made elsewhere (a worker process that
    computed the form) and handed in as ``text``: it must then be exactly
    this function's output for ``form``.
    """
    if text is not None:
        form._memo["json"] = text
        return text
    found = form._memo.get("json")
    if found is None:
        found = json.dumps(form.to_dict(), separators=(",", ":"), allow_nan=False)
        form._memo["json"] = found
    return found  # type: ignore[no-any-return]


def save_form(path: str | os.PathLike[str], form: FormLike) -> Path:
    """Save a form as a ``visurf.form`` JSON file, atomically."""
    return write_json_atomically(path, form.to_dict())


def load_form(path: str | os.PathLike[str]) -> BSplineCurve | BSplineSurface:
    """Load a ``visurf.form`` JSON file.

    Raises:
        FormatError: if the file is not a regular, UTF-8, size-capped JSON file
            (see :mod:`visurf._load`) or not a valid form file.
    """
    data = load_data(path, FORM, FormatError, syntax="json")
    try:
        return form_from_dict(data)
    except FormatError as err:
        raise FormatError(f"{path}: {err}") from err
