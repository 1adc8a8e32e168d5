"""The built-in metrics against closed forms, and metrics by entry point."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from visurf.errors import ConfigError
from visurf.experiments import ContactTrace, Outcome, default_metrics
from visurf.forms import flat_patch

SIZE_M = 0.2


def _outcome(form, initial, base=None, contacts=None, applied=0, refused=0) -> Outcome:  # type: ignore[no-untyped-def]
    return Outcome(
        form,
        initial,
        base,
        params={},
        seed=0,
        contacts=contacts or ContactTrace.empty(),
        applied=applied,
        refused=refused,
    )


def _metric(name: str, outcome: Outcome) -> float:
    return float(default_metrics(entry_points=False).load(name)(outcome))


def test_a_plate_lowered_by_one_millimetre() -> None:
    # the whole plate pressed 1 mm along its normal (-z): groove 1 mm, floor = the
    # plate, flat; its area 0.2 x 0.2 m gives the radius sqrt(0.04 / pi)
    initial = flat_patch(6, 6, (3, 3), (SIZE_M, SIZE_M))
    net = np.array(initial.control_points)
    net[..., 2] -= 0.001
    lowered = initial.with_control_points(net)
    out = _outcome(lowered, initial, base=initial)
    assert _metric("groove_depth_m", out) == pytest.approx(0.001, rel=1e-9)
    assert _metric("flatness_m", out) == pytest.approx(0.0, abs=1e-12)
    assert _metric("dimple_radius_m", out) == pytest.approx(
        math.sqrt(SIZE_M**2 / math.pi), rel=1e-9
    )
    assert _metric("max_deviation_m", out) == pytest.approx(0.001, rel=1e-6)
    assert _metric("rms_deviation_m", out) == pytest.approx(0.001, rel=1e-6)
    assert _metric("control_points", out) == 36.0
    assert _metric("knots", out) == 20.0
    assert _metric("max_deviation_m", _outcome(lowered, initial)) == 0.0  # the base itself


def test_a_trough_is_straight_and_a_bent_one_is_not() -> None:
    # z = -d * (1 - ((y - c(x)) / w)^2) near the trough: with c = 0 its deepest line is
    # the x axis, straight; with c(x) = a x^2 the line is a parabola whose sagitta
    # over x in [-0.1, 0.1] is a * 0.1^2 (the line's farthest point from its chord)
    initial = flat_patch(24, 24, (3, 3), (SIZE_M, SIZE_M))

    def trough(bend: float) -> Outcome:
        net = np.array(initial.control_points)
        x, y = net[..., 0], net[..., 1]
        net[..., 2] = -0.002 * np.exp(-(((y - bend * x * x) / 0.02) ** 2))
        return _outcome(initial.with_control_points(net), initial)

    straight, bent = trough(0.0), trough(2.0)
    assert _metric("straightness_m", straight) < 1e-4
    assert _metric("straightness_m", bent) > 5 * _metric("straightness_m", straight)
    # the surface smooths its net: the trough is a little shallower than the net's 2 mm
    assert 0.0015 < _metric("groove_depth_m", straight) <= 0.002


def test_contact_metrics_read_the_trace() -> None:
    initial = flat_patch(4, 4)
    trace = ContactTrace.of(
        [(0.004, 0.0, 0.0, False), (0.004, 0.001, 1.0, True), (0.004, 0.003, 2.0, True)]
    )
    out = _outcome(initial, initial, contacts=trace, applied=3, refused=1)
    assert _metric("peak_contact_force_n", out) == 2.0
    assert _metric("mean_contact_force_n", out) == 1.5
    assert _metric("time_in_contact_s", out) == pytest.approx(0.008)
    assert _metric("penetration_p99_m", out) == pytest.approx(0.001 + 0.99 * 0.002)
    assert _metric("deformations_applied", out) == 3.0
    assert _metric("deformations_refused", out) == 1.0
    empty = _outcome(initial, initial)
    assert math.isnan(_metric("mean_contact_force_n", empty))
    assert math.isnan(_metric("dimple_radius_m", empty))


def test_user_metrics_come_from_entry_points(with_plugin: Path) -> None:
    metrics = default_metrics()
    assert "fragile" in metrics
    assert "fragile" not in default_metrics(entry_points=False)
    initial = flat_patch(4, 4)
    assert metrics.load("fragile")(_outcome(initial, initial, applied=2)) == 4.0
    with pytest.raises(ConfigError, match=r"unknown metric 'nope'; known: .*groove_depth_m"):
        metrics.load("nope")


def test_the_same_net_as_the_base_deviates_by_nothing() -> None:
    # a curved net: projecting its samples onto an equal copy rounds to ~1e-17, not 0
    initial = flat_patch(8, 8, (3, 3), (SIZE_M, SIZE_M))
    net = np.array(initial.control_points)
    net[..., 2] += 0.01 * np.sin(40.0 * net[..., 0]) * np.cos(30.0 * net[..., 1])
    curved = initial.with_control_points(net)
    copy = initial.with_control_points(net.copy())
    out = _outcome(curved, initial, base=copy)
    assert _metric("max_deviation_m", out) == 0.0
    assert _metric("rms_deviation_m", out) == 0.0
    nudged = net.copy()
    nudged[3, 3, 2] += 1e-6
    out = _outcome(initial.with_control_points(nudged), initial, base=copy)
    assert 0.0 < _metric("max_deviation_m", out) < 1e-6
