"""Lossless serialization: to_dict / form_from_dict and visurf.form JSON files."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from forms_helpers import random_curve, random_surface
from hypothesis import given, settings
from hypothesis import strategies as st

from visurf.errors import FormatError, InvalidFormError
from visurf.forms import (
    FORM_VERSION,
    BSplineCurve,
    BSplineSurface,
    form_from_dict,
    load_form,
    save_form,
)


def same_bits(a: BSplineCurve | BSplineSurface, b: BSplineCurve | BSplineSurface) -> bool:
    knots_a = (
        a.knots if isinstance(a, BSplineCurve) else a.knots[0].tobytes() + a.knots[1].tobytes()
    )
    knots_b = (
        b.knots if isinstance(b, BSplineCurve) else b.knots[0].tobytes() + b.knots[1].tobytes()
    )
    if isinstance(a, BSplineCurve):
        knots_a, knots_b = a.knots.tobytes(), b.knots.tobytes()  # type: ignore[union-attr]
    wa = None if a.weights is None else a.weights.tobytes()
    wb = None if b.weights is None else b.weights.tobytes()
    return (
        type(a) is type(b)
        and a.degree == b.degree
        and knots_a == knots_b
        and a.control_points.tobytes() == b.control_points.tobytes()
        and wa == wb
    )


@settings(max_examples=20, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    surface=st.booleans(),
    rational=st.booleans(),
    clamped=st.booleans(),
)
def test_round_trip_is_bit_identical(
    tmp_path_factory: pytest.TempPathFactory,
    seed: int,
    surface: bool,
    rational: bool,
    clamped: bool,
) -> None:
    form = (
        random_surface(seed, (3, 2), (5, 4), clamped, rational)
        if surface
        else random_curve(seed, 3, 6, 3, clamped, rational)
    )
    back = form_from_dict(json.loads(json.dumps(form.to_dict())))
    assert same_bits(form, back) and back == form
    path = tmp_path_factory.mktemp("forms") / "form.json"
    save_form(path, form)
    loaded = load_form(path)
    assert same_bits(form, loaded)
    np.testing.assert_array_equal(loaded.control_points, form.control_points)
    # no temporary file is left behind
    assert sorted(p.name for p in path.parent.iterdir()) == ["form.json"]


def good_dict() -> dict:
    return random_curve(1, 2, 4, 2, rational=True).to_dict()


@pytest.mark.parametrize(
    ("change", "pattern"),
    [
        ({"format": "other.form"}, "'format'.*'other.form'"),
        ({"version": FORM_VERSION + 1}, rf"'version' is {FORM_VERSION + 1}, newer"),
        ({"version": "1"}, "'version'.*'1'"),
        ({"type": "volume"}, "'type'.*'volume'"),
        ({"degree": 2.5}, "'degree'.*2.5"),
        ({"extra_field": 1}, "unknown field.*extra_field"),
    ],
)
def test_malformed_dicts_are_rejected_naming_the_field(change: dict, pattern: str) -> None:
    data = good_dict()
    data.update(change)
    with pytest.raises(FormatError, match=pattern):
        form_from_dict(data)


def test_missing_field_is_named() -> None:
    data = good_dict()
    del data["weights"]
    with pytest.raises(FormatError, match=r"missing.*weights"):
        form_from_dict(data)


def test_invalid_form_in_a_valid_file_is_an_invalid_form_error() -> None:
    data = good_dict()
    data["weights"] = [1.0, -2.0, 1.0, 1.0]
    with pytest.raises(InvalidFormError, match=r"-2\.0"):
        form_from_dict(data)


def test_knots_of_the_wrong_shape_are_an_invalid_form() -> None:
    data = good_dict()
    data["knots"] = [[0, 1]]
    with pytest.raises(InvalidFormError, match=r"knots must be a 1-D sequence.*\(1, 2\)"):
        form_from_dict(data)


def test_bad_files_are_rejected(tmp_path: Path) -> None:
    broken = tmp_path / "broken.json"
    broken.write_text("{not json", encoding="utf-8")
    with pytest.raises(FormatError, match="not valid JSON"):
        load_form(broken)
    nan = tmp_path / "nan.json"
    text = json.dumps(good_dict()).replace("1.0", "NaN", 1)
    nan.write_text(text, encoding="utf-8")
    with pytest.raises(FormatError, match="NaN"):
        load_form(nan)
    future = tmp_path / "future.json"
    data = good_dict()
    data["version"] = 99
    future.write_text(json.dumps(data), encoding="utf-8")
    with pytest.raises(FormatError, match=r"future.json.*99"):
        load_form(future)


def test_saved_files_are_readable_by_others_not_private(tmp_path):
    import stat

    from visurf.forms import flat_patch, save_form

    path = save_form(tmp_path / "plate.json", flat_patch(4, 4))
    assert stat.S_IMODE(path.stat().st_mode) == 0o644  # mkstemp alone would give 0600
    assert [p.name for p in tmp_path.iterdir()] == ["plate.json"]  # no temporary left
