"""Tool glyphs have the tool's real shape and size at its pose, in the tools' frame (pure numpy)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from visurf.drawing import arrow_glyph, rotation_matrix, tool_glyph

TROWEL = {"kind": "trowel", "length_m": 0.08, "width_m": 0.02, "confine": "paper", "margin": 0.1}


def quat(axis: str, angle_rad: float) -> tuple[float, float, float, float]:
    """Rotation about a coordinate axis: q = (sin(a/2) e, cos(a/2))."""
    e = {"x": (1, 0, 0), "y": (0, 1, 0), "z": (0, 0, 1)}[axis]
    s = math.sin(angle_rad / 2)
    return (s * e[0], s * e[1], s * e[2], math.cos(angle_rad / 2))


def extent(v: np.ndarray) -> np.ndarray:
    return v.max(axis=0) - v.min(axis=0)


def test_trowel_blade_has_the_spec_length_and_width_and_turns_with_the_pose() -> None:
    g = tool_glyph(TROWEL, (0.1, 0.2, 0.3))
    blade = g.vertices_m[:8]  # the blade box comes first
    assert extent(blade)[:2] == pytest.approx([0.08, 0.02])  # length along x, width along y
    # The locus is the centre of the blade's working face, which faces -z.
    assert blade[:, 2].min() == pytest.approx(0.3)
    assert g.vertices_m[:, 2].min() == pytest.approx(0.3)
    assert blade[:, :2].mean(axis=0) == pytest.approx([0.1, 0.2])
    turned = tool_glyph(TROWEL, (0.1, 0.2, 0.3), quat("z", math.pi / 2)).vertices_m[:8]
    assert extent(turned)[:2] == pytest.approx([0.02, 0.08])


def test_curving_sphere_touches_with_its_lowest_point_at_the_locus() -> None:
    spec = {"kind": "curving", "radius_m": 0.025, "face": "sphere", "length_m": 0.1}
    g = tool_glyph(spec, (0.0, 0.1, 0.05))
    dist = np.linalg.norm(g.vertices_m - [0.0, 0.1, 0.075], axis=1)
    assert dist == pytest.approx(np.full(dist.shape, 0.025))
    assert g.vertices_m[:, 2].min() == pytest.approx(0.05)


def test_curving_cylinder_lies_along_local_x_above_the_locus() -> None:
    spec = {"kind": "curving", "radius_m": 0.01, "face": "cylinder", "length_m": 0.06}
    v = tool_glyph(spec, (0, 0, 0)).vertices_m
    assert extent(v) == pytest.approx([0.06, 0.02, 0.02], abs=1e-4)  # 24-gon rim
    assert v[:, 2].min() == pytest.approx(0.0, abs=1e-4)
    turned = tool_glyph(spec, (0, 0, 0), quat("z", math.pi / 2)).vertices_m
    assert extent(turned) == pytest.approx([0.02, 0.06, 0.02], abs=1e-4)


def test_twisting_grip_rolls_about_its_axis() -> None:
    spec = {"kind": "twist", "length_m": 0.2, "width_m": 0.1, "reach_m": 0.05}
    grip = tool_glyph(spec, (0, 0, 0)).vertices_m[:8]
    assert extent(grip)[:2] == pytest.approx([0.2, 0.1])
    rolled = tool_glyph(spec, (0, 0, 0), quat("x", math.pi / 2)).vertices_m[:8]
    # A quarter roll about the twist axis (x) stands the grip's width up along z.
    assert extent(rolled)[0] == pytest.approx(0.2)
    assert extent(rolled)[2] == pytest.approx(0.1)


def test_push_tip_is_a_sphere_centred_on_the_locus() -> None:
    spec = {"kind": "push", "size_m": 0.05, "tip_radius_m": 0.004, "continuity": None}
    v = tool_glyph(spec, (0.01, 0.02, 0.03)).vertices_m
    assert np.linalg.norm(v - [0.01, 0.02, 0.03], axis=1) == pytest.approx(np.full(len(v), 0.004))


def test_unknown_kinds_get_a_marker_of_their_size() -> None:
    g = tool_glyph({"kind": "my_tool", "size_m": 0.03}, (0, 0, 0))
    assert np.linalg.norm(g.vertices_m, axis=1).max() == pytest.approx(0.03)


@pytest.mark.parametrize(
    ("spec", "needle"),
    [
        ({"kind": "trowel", "width_m": 0.02}, "'length_m'"),
        ({"kind": "curving", "radius_m": -0.01}, "'radius_m' must be finite and > 0"),
        ({"kind": "curving", "radius_m": 0.01, "face": "cone"}, "face must be"),
        ({"kind": "push", "tip_radius_m": "big"}, "'tip_radius_m' must be a number"),
        ({"radius_m": 0.01}, "'kind'"),
    ],
)
def test_bad_specs_are_rejected_with_the_parameter_named(spec: dict, needle: str) -> None:
    with pytest.raises(ValueError, match=needle):
        tool_glyph(spec, (0, 0, 0))


@pytest.mark.parametrize("vec", [(0, 0, 0.1), (0, 0, -0.1), (0.03, -0.04, 0.0)])
def test_arrow_runs_from_origin_to_origin_plus_vector(vec: tuple[float, float, float]) -> None:
    origin = np.array([0.1, 0.0, 0.2])
    g = arrow_glyph(origin, vec, radius_m=0.002)
    v = np.asarray(vec)
    along = (g.vertices_m - origin) @ (v / np.linalg.norm(v))
    assert along.min() == pytest.approx(0.0, abs=1e-12)
    assert along.max() == pytest.approx(np.linalg.norm(v))
    tip = g.vertices_m[np.argmax(along)]
    assert tip == pytest.approx(origin + v)


def test_rotation_matrix_is_proper_and_rejects_a_zero_quaternion() -> None:
    r = rotation_matrix((0.1, -0.3, 0.2, 0.9))
    assert r @ r.T == pytest.approx(np.eye(3))
    assert np.linalg.det(r) == pytest.approx(1.0)
    # scalar-last order: a quarter turn about z maps x onto y.
    assert rotation_matrix(quat("z", math.pi / 2)) @ [1, 0, 0] == pytest.approx([0, 1, 0])
    with pytest.raises(ValueError, match="quaternion"):
        rotation_matrix((0, 0, 0, 0))
    with pytest.raises(ValueError, match="arrow vector"):
        arrow_glyph((0, 0, 0), (0, 0, 0), 0.001)
