"""Twisting tool: cross-sections rotate about the tool axis, proportionally to the end angle."""

from __future__ import annotations

import math

import numpy as np
import pytest
from tools_helpers import assert_spec_round_trips, changed_outside

from visurf.forms import BSplineSurface
from visurf.tools._protocol import Locus
from visurf.tools._twist import TwistTool

#: Tolerance on a measured cross-section angle, radians.
ANGLE_TOL_RAD = 0.01
LENGTH, WIDTH = 0.3, 0.2


def rolled(angle: float, position: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> Locus:
    """Tool at ``position`` rolled by ``angle`` about its (and the world's) x axis."""
    return Locus(position, (math.sin(angle / 2), 0.0, 0.0, math.cos(angle / 2)))


def section_angle(form: BSplineSurface, x: float, centre_y: float = 0.0) -> float:
    """Angle of the section u = x + 0.5 in the (y, z) plane: direction of the best-fit line."""
    vs = 0.5 + centre_y + np.linspace(-WIDTH / 4, WIDTH / 4, 11)
    pts = form.evaluate(np.full(vs.size, 0.5 + x), vs)
    yz = pts[:, 1:] - pts[:, 1:].mean(axis=0)
    direction = np.linalg.svd(yz)[2][0]
    if direction[0] < 0:
        direction = -direction
    return math.atan2(direction[1], direction[0])


@pytest.mark.parametrize("angle", [0.3, -0.2])
def test_sections_rotate_proportionally(plate: BSplineSurface, angle: float) -> None:
    tool = TwistTool(length_m=LENGTH, width_m=WIDTH)
    assert tool.twist_angle(plate, rolled(angle)) == pytest.approx(angle, abs=1e-12)
    result = tool.deform(plate, rolled(angle))
    assert result.changed
    for x in np.linspace(-LENGTH / 2, LENGTH / 2, 7):
        want = angle * (x + LENGTH / 2) / LENGTH
        assert section_angle(result.form, float(x)) == pytest.approx(want, abs=ANGLE_TOL_RAD)
    # a rotation about the x axis keeps every point's x
    g = np.linspace(0.0, 1.0, 41)
    pts = result.form.evaluate_grid(g, g)
    assert np.abs(pts[..., 0] - (g[:, None] - 0.5)).max() <= 1e-9
    assert changed_outside(plate, result.form, result.region) <= 1e-12


def test_axis_through_the_grip_point(plate: BSplineSurface) -> None:
    # the tool held off-centre, 2 cm above the plate and rolled by a: the grip
    # point is where the tool's z axis (0, -sin a, cos a) meets z = 0, at
    # y = 0.1 + 0.02 tan a; sections rotate about the x-parallel line through it
    a = 0.25
    tool = TwistTool(length_m=LENGTH, width_m=WIDTH)
    result = tool.deform(plate, rolled(a, (0.05, 0.1, 0.02)))
    y_axis = 0.1 + 0.02 * math.tan(a)
    end = section_angle(result.form, 0.05 + LENGTH / 2, centre_y=y_axis)
    assert end == pytest.approx(a, abs=ANGLE_TOL_RAD)
    # points on the axis stay put (up to the fit)
    for x in (0.05 - LENGTH / 4, 0.05 + LENGTH / 4):
        assert result.form.evaluate(0.5 + x, 0.5 + y_axis) == pytest.approx(
            [x, y_axis, 0.0], abs=2e-4
        )


def test_same_locus_again_changes_nothing_more(plate: BSplineSurface) -> None:
    tool = TwistTool(length_m=LENGTH, width_m=WIDTH)
    once = tool.deform(plate, rolled(0.3)).form
    assert abs(tool.twist_angle(once, rolled(0.3)) or 0.0) < ANGLE_TOL_RAD
    twice = tool.deform(once, rolled(0.3)).form
    assert section_angle(twice, LENGTH / 2) == pytest.approx(0.3, abs=ANGLE_TOL_RAD)


def test_stroke_of_small_rolls_adds_up(plate: BSplineSurface) -> None:
    tool = TwistTool(length_m=LENGTH, width_m=WIDTH)
    form = plate
    for step in range(1, 5):
        form = tool.deform(form, rolled(0.1 * step)).form
    assert section_angle(form, LENGTH / 2) == pytest.approx(0.4, abs=ANGLE_TOL_RAD)
    assert section_angle(form, 0.0) == pytest.approx(0.2, abs=ANGLE_TOL_RAD)


def test_not_gripped_leaves_form(plate: BSplineSurface) -> None:
    tool = TwistTool(length_m=LENGTH, width_m=WIDTH, reach_m=0.01)
    for locus in (rolled(0.3, (0.0, 0.0, 0.05)), rolled(0.3, (3.0, 0.0, 0.0))):
        result = tool.deform(plate, locus)
        assert not result.changed and result.form is plate
    assert tool.twist_angle(plate, rolled(0.3, (0.0, 0.0, 0.05))) is None


def test_unrolled_tool_changes_nothing(plate: BSplineSurface) -> None:
    result = TwistTool().deform(plate, rolled(0.0))
    assert not result.changed and result.form is plate


def test_collide_reports_grip_penetration(plate: BSplineSurface) -> None:
    c = TwistTool(length_m=LENGTH, width_m=WIDTH).collide(plate, rolled(0.0, (0.0, 0.0, -0.002)))
    assert c.in_contact
    assert c.penetration_m == pytest.approx(0.002, abs=1e-12)
    assert c.normal == pytest.approx((0.0, 0.0, 1.0), abs=1e-12)


def test_spec_round_trips_through_json() -> None:
    tool = TwistTool(length_m=0.25, width_m=0.08, reach_m=0.02, blend=0.3, resolution=0.25)
    assert_spec_round_trips(tool, "twist")


@pytest.mark.parametrize(
    "kwargs",
    [{"length_m": 0.0}, {"width_m": -0.1}, {"reach_m": 0.0}, {"resolution": 0.0}, {"blend": 3.0}],
)
def test_bad_parameters_are_rejected(kwargs: dict[str, object]) -> None:
    with pytest.raises(ValueError):
        TwistTool(**kwargs)  # type: ignore[arg-type]
