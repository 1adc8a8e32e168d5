"""Offscreen renders, asserted on the image (one shared headless canvas)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from viz_helpers import HEIGHT, WIDTH, background_mask, bbox, bumped, changed, patch

from visurf.drawing import ViewModel
from visurf.forms import curve_through_points
from visurf.messages import Contact, ForceCommand, FormState, Pose, SelectTool
from visurf.tools import PushSpec, TrowelSpec
from visurf.viz import render_png, save_gif

TOP = (90.0, 0.0)  # camera (elevation, azimuth): looking straight down


def inside_convex(poly: np.ndarray, margin_px: float) -> np.ndarray:
    """(H, W) mask of pixels at least ``margin_px`` inside a convex polygon (negative: outside)."""
    ys, xs = np.mgrid[0:HEIGHT, 0:WIDTH]
    pts = np.stack((xs + 0.5, ys + 0.5), axis=-1)
    centre = poly.mean(axis=0)
    ok = np.ones((HEIGHT, WIDTH), bool)
    for a, b in zip(poly, np.roll(poly, -1, axis=0), strict=True):
        edge = b - a
        normal = np.array([-edge[1], edge[0]]) / np.linalg.norm(edge)
        if np.dot(centre - a, normal) < 0:
            normal = -normal
        ok &= (pts - a) @ normal >= margin_px
    return ok


def surface_model(form, region=()) -> ViewModel:
    m = ViewModel()
    m.consume(FormState(0.0, "s", 1, form, region))
    return m


def test_surface_covers_exactly_its_projected_outline(renderer, view) -> None:
    img = renderer.render(surface_model(patch()), angles_deg=TOP)
    drawn = ~background_mask(img)
    corners = view.world_to_canvas(
        np.array([[-0.1, -0.1, 0], [0.1, -0.1, 0], [0.1, 0.1, 0], [-0.1, 0.1, 0]])
    )
    inner, outer = inside_convex(corners, 2.0), inside_convex(corners, -2.0)
    assert inner.sum() > 0.3 * WIDTH * HEIGHT  # the camera framed the patch
    assert drawn[inner].mean() > 0.99
    assert drawn[~outer].mean() < 0.002


def test_shading_uses_the_bspline_normals_so_a_bump_shades_only_its_support(renderer, view) -> None:
    flat = renderer.render(surface_model(patch()), angles_deg=TOP)
    bump = renderer.render(surface_model(bumped()), fresh=False, angles_deg=TOP)
    diff = changed(flat, bump)
    # Control points 7 and 8 of a clamped bicubic with 16 points move the
    # surface only for u, v in [t_7, t_11] = [4/13, 9/13], i.e. x, y in
    # 0.2 * ([4/13, 9/13] - 0.5). Seen from above, only the shading changes.
    lo, hi = 0.2 * (4 / 13 - 0.5), 0.2 * (9 / 13 - 0.5)
    support = view.world_to_canvas(np.array([[lo, lo, 0], [hi, lo, 0], [hi, hi, 0], [lo, hi, 0]]))
    inside = inside_convex(support, -2.0)
    assert diff.sum() > 0.3 * inside_convex(support, 0.0).sum()
    assert diff[~inside].sum() == 0


def test_a_deformation_changes_the_image_only_over_the_deformed_region(renderer, view) -> None:
    flat = renderer.render(surface_model(patch()))
    bump = renderer.render(surface_model(bumped()), fresh=False)
    diff = changed(flat, bump)
    # The changed pixels lie within the projection of the box that holds the
    # deformed part: x, y over the support, z from 0 to the bump's top.
    lo, hi = 0.2 * (4 / 13 - 0.5), 0.2 * (9 / 13 - 0.5)
    top = float(bumped().control_points[..., 2].max())
    box = np.array([[x, y, z] for x in (lo, hi) for y in (lo, hi) for z in (0.0, top)])
    px = view.world_to_canvas(box)
    x0, y0, x1, y1 = bbox(diff)
    assert x0 >= px[:, 0].min() - 2 and x1 <= px[:, 0].max() + 2
    assert y0 >= px[:, 1].min() - 2 and y1 <= px[:, 1].max() + 2
    assert diff.sum() > 200


def test_region_is_highlighted_over_its_parameter_rectangle(renderer, view) -> None:
    plain = renderer.render(surface_model(patch()), angles_deg=TOP)
    marked = renderer.render(
        surface_model(patch(), ((0.25, 0.5), (0.5, 0.75))), fresh=False, angles_deg=TOP
    )
    diff = changed(plain, marked)
    # flat_patch maps (u, v) linearly onto x, y in [-0.1, 0.1].
    x0, x1, y0, y1 = -0.05, 0.0, 0.0, 0.05
    rect = view.world_to_canvas(np.array([[x0, y0, 0], [x1, y0, 0], [x1, y1, 0], [x0, y1, 0]]))
    assert diff[inside_convex(rect, 2.0)].mean() > 0.98
    assert diff[~inside_convex(rect, -3.0)].sum() == 0


def test_a_region_reaching_outside_the_domain_is_clipped_to_it(renderer, view) -> None:
    clipped = renderer.render(surface_model(patch(), ((0.0, 0.5), (0.5, 1.0))))
    wide = renderer.render(surface_model(patch(), ((-0.5, 0.5), (0.5, 1.5))), fresh=False)
    assert changed(clipped, wide, tol=2).sum() == 0
    plain = renderer.render(surface_model(patch()), fresh=False)
    outside = renderer.render(surface_model(patch(), ((1.5, 2.0), (0.0, 1.0))), fresh=False)
    assert changed(plain, outside, tol=2).sum() == 0


def test_tool_glyph_is_drawn_at_the_pose_with_its_size(renderer, view) -> None:
    m = surface_model(patch())
    without = renderer.render(m, angles_deg=TOP)
    radius, where = 0.015, (0.04, -0.03, 0.02)
    spec = {"kind": "curving", "radius_m": radius, "face": "sphere", "length_m": 0.06}
    m.consume(SelectTool(0.0, spec))
    m.consume(Pose(0.0, where))
    with_tool = renderer.render(m, angles_deg=TOP)
    diff = changed(without, with_tool)
    ys, xs = np.nonzero(diff)
    # The curving sphere's lowest point is the locus: its centre is r above it.
    centre_m = np.add(where, (0.0, 0.0, radius))
    centre = view.world_to_canvas(centre_m)
    assert np.hypot(xs.mean() - centre[0], ys.mean() - centre[1]) < 1.5
    rim = view.world_to_canvas(np.add(centre_m, (radius, 0.0, 0.0)))
    r_px = float(np.hypot(*(rim - centre)))
    assert np.sqrt(diff.sum() / np.pi) == pytest.approx(r_px, rel=0.12)


def test_trowel_glyph_shows_the_blade_proportions(renderer, view) -> None:
    m = surface_model(patch())
    without = renderer.render(m, angles_deg=TOP)
    m.consume(SelectTool(0.0, TrowelSpec(length_m=0.08, width_m=0.02)))
    m.consume(Pose(0.0, (0.0, 0.0, 0.01)))
    x0, y0, x1, y1 = bbox(changed(without, renderer.render(m, angles_deg=TOP)))
    blade = view.world_to_canvas(np.array([[-0.04, -0.01, 0.01], [0.04, 0.01, 0.01]]))
    w_px, h_px = np.abs(blade[1] - blade[0])
    assert x1 - x0 + 1 == pytest.approx(w_px, rel=0.1)
    assert y1 - y0 + 1 == pytest.approx(h_px, rel=0.2)


def test_force_arrow_points_from_the_contact_along_the_force(renderer, view) -> None:
    m = surface_model(patch())
    contact = (0.03, 0.03, 0.0)
    m.consume(Contact(0.0, "t", "s", True, 0.002, point_m=contact))
    without = renderer.render(m)
    m.consume(ForceCommand(0.0, force_n=(0.0, 0.0, 8.0)))
    diff = changed(without, renderer.render(m))
    base = view.world_to_canvas(np.array(contact))
    tip = view.world_to_canvas(np.add(contact, (0.0, 0.0, 0.03)))
    ys, xs = np.nonzero(diff)
    assert diff.sum() > 20
    # Up in the world is up on the screen here: the arrow rises from the contact.
    assert ys.max() <= base[1] + 3 and ys.min() < base[1] - 0.5 * (base[1] - tip[1])
    assert abs(xs.mean() - base[0]) < 4


def test_hud_text_changes_when_the_force_does(renderer, view) -> None:
    view.hud.visible = True
    m = surface_model(patch())
    m.hardness_n = 3.0
    a = renderer.render(m)
    m.consume(ForceCommand(0.0, force_n=(0.0, 0.0, 2.5)))
    b = renderer.render(m)
    _, _, x1, y1 = bbox(changed(a, b))
    assert x1 < WIDTH // 2 and y1 < HEIGHT // 3  # only the HUD corner changed


def test_control_net_toggles(renderer, view) -> None:
    m = surface_model(bumped(8, 3, 5, 0.05))
    off = renderer.render(m)
    view.control_net = True
    on = view.render()
    assert changed(off, on).sum() > 50
    view.control_net = False
    assert changed(off, view.render()).sum() == 0


def test_planar_curve_is_drawn_from_above_along_its_points(renderer, view) -> None:
    pts = np.array([[0.0, 0.0], [0.05, 0.04], [0.1, -0.02], [0.15, 0.03], [0.2, 0.0]])
    curve = curve_through_points(pts, degree=3)
    m = ViewModel()
    m.consume(FormState(0.0, "c", 1, curve, ((0.3, 0.6),)))
    img = renderer.render(m)
    drawn = ~background_mask(img)
    samples = view.world_to_canvas(
        np.column_stack((curve.evaluate_many(np.linspace(0, 1, 60)), np.zeros(60)))
    )
    hits = [drawn[int(y) - 1 : int(y) + 2, int(x) - 1 : int(x) + 2].any() for x, y in samples]
    assert np.mean(hits) > 0.95
    assert drawn.mean() < 0.1  # a line, not a filled shape


def test_png_and_gif_files_hold_the_frames(renderer, view, tmp_path: Path) -> None:
    out = render_png([FormState(0.0, "s", 1, bumped())], tmp_path / "snap.png", renderer=renderer)
    with Image.open(out) as im:
        assert im.format == "PNG" and im.size == (WIDTH, HEIGHT)
    # A stroke as recorded: the tool moves between the form's versions.
    stroke: list[object] = [SelectTool(0.0, PushSpec(tip_radius_m=0.01))]
    for k in range(4):
        stroke.append(Pose(0.1 * k, (0.0, 0.0, 0.04 - 0.005 * k)))
        stroke.append(FormState(0.1 * k, "s", k + 1, bumped(height_m=0.01 * k)))
    gif = renderer.render_gif(stroke, tmp_path / "push.gif", fps=8)
    with Image.open(gif) as im:
        assert im.format == "GIF" and im.n_frames == 4
        frames = []
        for k in range(4):
            im.seek(k)
            frames.append(np.asarray(im.convert("RGB")))
    assert changed(frames[0], frames[3]).sum() > 100
    assert sorted(p.name for p in tmp_path.iterdir()) == ["push.gif", "snap.png"]


def test_bad_outputs_are_refused_before_anything_is_written(renderer, tmp_path: Path) -> None:
    state = FormState(0.0, "s", 1, patch())
    with pytest.raises(ValueError, match="does not exist"):
        render_png([state], tmp_path / "missing" / "a.png", renderer=renderer)
    with pytest.raises(ValueError, match=r"must end in \.png"):
        render_png([state], tmp_path / "a.jpg", renderer=renderer)
    with pytest.raises(ValueError, match="no FormState"):
        render_png([Pose(0.0, (0, 0, 0))], tmp_path / "a.png", renderer=renderer)
    with pytest.raises(ValueError, match="no form states"):
        renderer.render_gif([], tmp_path / "a.gif")
    with pytest.raises(ValueError, match="one size"):
        save_gif([np.zeros((4, 4, 3), np.uint8), np.zeros((5, 4, 3), np.uint8)], tmp_path / "b.gif")
    assert list(tmp_path.iterdir()) == []
