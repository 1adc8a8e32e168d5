"""FormView: a vispy SceneCanvas that draws a :class:`ViewModel`.

Each surface is shaded with the normals of its B-spline (from
``surface.tessellate``), never re-derived from the triangle mesh, so shading
shows the true surface and not its tessellation. The deformation region is
tinted and outlined; the control net can be toggled; curves are drawn as lines
with their region in the highlight colour; the tool is drawn at its pose with
its real shape and size; the force is an arrow; a HUD shows loop rate, force,
tool and hardness.

The backend must be chosen (:func:`visurf.viz.use_backend`) before a FormView
makes its canvas.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from vispy import scene
from vispy.geometry import MeshData

from visurf.drawing import (
    ARROW_RADIUS_REL,
    BACKGROUND,
    CURVE_COLOR,
    DEFAULT_MAX_SAMPLES,
    DEFAULT_PER_SPAN,
    NET_COLOR,
    OUTLINE_LIFT_REL,
    REGION_COLOR,
    SURFACE_COLOR,
    TOOL_COLOR,
    Changes,
    ViewModel,
    arrow_glyph,
    arrow_length_m,
    as_3d,
    axis_samples,
    clip_interval,
    curve_points,
    net_segments,
    place,
    surface_mesh,
    tool_mesh,
)
from visurf.messages import FormState

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int32]

logger = logging.getLogger(__name__)

#: Specular exponent of the surface shading (vispy's default 100 is glossier).
SHININESS = 40.0
#: HUD line spacing, pixels.
HUD_LINE_PX = 16.0


class _SplineMeshData(MeshData):  # type: ignore[misc]
    """MeshData whose vertex normals are given (the B-spline's), not computed from faces."""

    def __init__(
        self,
        vertices: np.ndarray[Any, Any],
        faces: IntArray,
        normals: np.ndarray[Any, Any],
        colors: np.ndarray[Any, Any],
    ) -> None:
        super().__init__(vertices=vertices, faces=faces, vertex_colors=colors)
        self._spline_normals = np.ascontiguousarray(normals, dtype=np.float32)
        self._spline_normals_by_face: np.ndarray[Any, Any] | None = None

    def get_vertex_normals(self, indexed: str | None = None) -> np.ndarray[Any, Any]:
        if indexed is None:
            return self._spline_normals
        if indexed == "faces":
            # vispy's shading filter re-uploads when the array object changes: cache it.
            if self._spline_normals_by_face is None:
                self._spline_normals_by_face = self._spline_normals[self.get_faces()]
            return self._spline_normals_by_face
        raise ValueError(f"indexed must be None or 'faces', got {indexed!r}")


@dataclass(slots=True)
class _FormVisuals:
    """The visuals of one form and the points it spans (for framing)."""

    body: Any
    net: Any
    region: Any
    bounds: tuple[FloatArray, FloatArray]
    is_curve: bool

    def remove(self) -> None:
        for vis in (self.body, self.net, self.region):
            vis.parent = None


class FormView:
    """A SceneCanvas showing forms, the tool, the force and a HUD from a ViewModel.

    Args:
        size: canvas size in pixels (width, height).
        show: whether to show a window (False for offscreen rendering).
        samples: exactly this many samples per parametric direction (every
            knot among them while there are enough); None samples each knot
            span with ``per_span`` sub-intervals, at most ``max_samples`` per
            direction (curves: four times as many of each).
        per_span: sub-intervals per knot span when ``samples`` is None.
        max_samples: the bound on samples per direction.
        control_net: whether the control net starts visible.
        auto_frame: fit the camera to the forms when the first form arrives.

    Raises:
        ValueError: for a size or sample count that is not a positive int.
    """

    def __init__(
        self,
        size: tuple[int, int] = (800, 600),
        *,
        show: bool = False,
        samples: int | None = None,
        per_span: int = DEFAULT_PER_SPAN,
        max_samples: int = DEFAULT_MAX_SAMPLES,
        control_net: bool = False,
        auto_frame: bool = True,
    ) -> None:
        if len(size) != 2 or any(
            isinstance(s, bool) or not isinstance(s, int) or s < 16 for s in size
        ):
            raise ValueError(
                f"size must be (width, height) in pixels, each an int >= 16, got {size!r}"
            )
        for value, what, least in ((samples, "samples", 2), (per_span, "per_span", 1)):
            if value is not None and (
                isinstance(value, bool) or not isinstance(value, int) or value < least
            ):
                raise ValueError(f"{what} must be an int >= {least}, got {value!r}")
        if isinstance(max_samples, bool) or not isinstance(max_samples, int) or max_samples < 2:
            raise ValueError(f"max_samples must be an int >= 2, got {max_samples!r}")
        self.samples = samples
        self.per_span = per_span
        self.max_samples = max_samples
        self.auto_frame = auto_frame
        self._show_net = control_net
        # A window gets vispy's "interactive" keys (Escape closes, F11 fullscreen).
        self.canvas = scene.SceneCanvas(
            size=size,
            show=show,
            bgcolor=BACKGROUND,
            keys="interactive" if show else None,
            title="ViSurf",
        )
        self.view = self.canvas.central_widget.add_view()
        self.view.camera = scene.TurntableCamera(fov=30.0, elevation=35.0, azimuth=-50.0)
        self._forms: dict[str, _FormVisuals] = {}
        self._framed = False
        self._extent_m = 0.1
        self._hardness_n: float | None = None
        self._tool_mesh: tuple[dict[str, Any], FloatArray, IntArray] | None = None
        self.tool = scene.visuals.Mesh(shading="smooth", parent=self.view.scene)
        self.tool.visible = False
        self.arrow = scene.visuals.Mesh(shading="smooth", parent=self.view.scene)
        self.arrow.visible = False
        self.hud = scene.visuals.Text(
            "",
            color="white",
            font_size=9.0,
            anchor_x="left",
            anchor_y="center",
            pos=(8, 12),
            parent=self.canvas.scene,
        )

    # --- control net ------------------------------------------------------------------
    @property
    def control_net(self) -> bool:
        """Whether the control nets (control polygons for curves) are shown."""
        return self._show_net

    @control_net.setter
    def control_net(self, visible: bool) -> None:
        self._show_net = bool(visible)
        for fv in self._forms.values():
            fv.net.visible = self._show_net
        self.canvas.update()

    # --- syncing from the model ---------------------------------------------------------
    def update(self, model: ViewModel, *, full: bool = False) -> bool:
        """Bring the visuals up to date with ``model``; returns whether anything changed.

        Args:
            model: the view model.
            full: rebuild everything; otherwise only what changed since the
                previous call (see :meth:`ViewModel.take_changes`).

        Raises:
            ValueError: for a surface whose control points are not 3-D.
        """
        changes = model.take_changes()
        current = model.forms
        if full:
            changes = Changes(changes.forms | frozenset(current), True, True, True)
        for form_id in sorted(changes.forms):
            if form_id in current:
                self._sync_form(current[form_id])
            elif form_id in self._forms:
                self._forms.pop(form_id).remove()
        if changes.forms and self.auto_frame and not self._framed and self._forms:
            self.frame()
        self._hardness_n = model.hardness_n
        if changes.tool:
            self._update_tool(model)
        if changes.force or changes.forms:
            self._update_arrow(model)
        if changes.hud:
            self._set_hud(model.hud().text())
        if changes.any:
            self.canvas.update()
        return changes.any

    def _set_hud(self, text: str) -> None:
        # One string per line: vispy's Text anchors a multi-line string by its last line.
        lines = text.split("\n") if text else [""]
        self.hud.text = lines
        self.hud.pos = np.array([[8.0, 12.0 + HUD_LINE_PX * k] for k in range(len(lines))])

    def _sync_form(self, state: FormState) -> None:
        """Show ``state``, re-using the form's visuals (making visuals compiles shaders)."""
        is_curve = not hasattr(state.form, "tessellate")
        if not is_curve and state.form.dim != 3:
            raise ValueError(
                f"form {state.form_id!r}: a surface needs 3-D control points to be drawn, "
                f"got dim {state.form.dim}"
            )
        fv = self._forms.get(state.form_id)
        if fv is not None and fv.is_curve != is_curve:
            fv.remove()
            fv = None
        if fv is None:
            fv = self._new_visuals(is_curve)
            self._forms[state.form_id] = fv
        if is_curve:
            self._fill_curve(fv, state)
        else:
            self._fill_surface(fv, state)
        fv.net.visible = self._show_net

    def _new_visuals(self, is_curve: bool) -> _FormVisuals:
        parent = self.view.scene
        empty = np.zeros((2, 3))
        net = scene.visuals.Line(
            pos=empty, connect="strip" if is_curve else "segments", color=NET_COLOR, width=1.0,
            parent=parent,
        )  # fmt: skip
        region = scene.visuals.Line(
            pos=empty, connect="strip", color=REGION_COLOR, width=5.0 if is_curve else 2.0,
            parent=parent,
        )  # fmt: skip
        if is_curve:
            body = scene.visuals.Line(pos=empty, color=CURVE_COLOR, width=3.0, parent=parent)
        else:
            body = scene.visuals.Mesh(shading="smooth", parent=parent)
        return _FormVisuals(body, net, region, (empty[0], empty[1]), is_curve)

    def _fill_surface(self, fv: _FormVisuals, state: FormState) -> None:
        form: Any = state.form  # a BSplineSurface: the model checked it
        n = self.samples
        mesh = surface_mesh(
            form,
            state.region,
            per_span=self.per_span,
            max_samples=self.max_samples,
            samples=None if n is None else (n, n),
        )
        colors = np.empty((*mesh.in_region.shape, 4), dtype=np.float32)
        colors[:] = SURFACE_COLOR
        colors[mesh.in_region] = REGION_COLOR
        md = _SplineMeshData(
            mesh.points_m.reshape(-1, 3).astype(np.float32),
            mesh.faces,
            mesh.normals.reshape(-1, 3),
            colors.reshape(-1, 4),
        )
        fv.body.set_data(meshdata=md)
        if fv.body.shading_filter.shininess != SHININESS:
            fv.body.shading_filter.shininess = SHININESS  # needs mesh data to be set
        ctrl = np.asarray(form.control_points, dtype=np.float64)
        fv.net.set_data(pos=net_segments(ctrl))
        lo, hi = mesh.bounds()
        lo = np.minimum(lo, ctrl.reshape(-1, 3).min(0))
        hi = np.maximum(hi, ctrl.reshape(-1, 3).max(0))
        fv.bounds = (lo, hi)
        if mesh.region:
            lift = OUTLINE_LIFT_REL * float(np.linalg.norm(hi - lo))
            fv.region.set_data(pos=mesh.region_outline(lift))
        fv.region.visible = bool(mesh.region)

    def _fill_curve(self, fv: _FormVisuals, state: FormState) -> None:
        form: Any = state.form  # a BSplineCurve: the model checked it
        t0, t1 = form.domain
        if self.samples is None:
            pts = curve_points(form, per_span=4 * self.per_span, max_samples=4 * self.max_samples)
        else:
            ts = axis_samples(form.knots, t0, t1, samples=10 * self.samples)
            pts = as_3d(np.asarray(form.evaluate_many(ts), dtype=np.float64))
        fv.body.set_data(pos=pts)
        ctrl = as_3d(np.asarray(form.control_points, dtype=np.float64))
        fv.net.set_data(pos=ctrl)
        region = clip_interval(state.region[0], t0, t1) if len(state.region) == 1 else ()
        shown = bool(region)
        if shown:
            fv.region.set_data(pos=curve_points(form, (region[0], region[1])))
        fv.region.visible = shown
        fv.bounds = (np.minimum(pts.min(0), ctrl.min(0)), np.maximum(pts.max(0), ctrl.max(0)))

    def _update_tool(self, model: ViewModel) -> None:
        spec, pose = model.tool_spec, model.pose
        if spec is None or pose is None:
            self.tool.visible = False
            return
        if self._tool_mesh is None or self._tool_mesh[0] != spec:
            # The shape changes only with the tool; a new pose just moves it.
            self._tool_mesh = (spec, *tool_mesh(spec))
        _, verts, faces = self._tool_mesh
        world = place(verts, pose.position_m, pose.orientation_xyzw)
        self.tool.set_data(vertices=world.astype(np.float32), faces=faces, color=TOOL_COLOR)
        self.tool.visible = True

    def _update_arrow(self, model: ViewModel) -> None:
        force = model.force()
        if force is None:
            self.arrow.visible = False
            return
        origin, vec = force
        magnitude = math.sqrt(sum(c * c for c in vec))
        length = arrow_length_m(magnitude, self._extent_m, self._hardness_n)
        direction = np.asarray(vec, dtype=np.float64) / magnitude
        glyph = arrow_glyph(origin, direction * length, radius_m=ARROW_RADIUS_REL * self._extent_m)
        self.arrow.set_data(
            vertices=glyph.vertices_m.astype(np.float32), faces=glyph.faces, color=glyph.color
        )
        self.arrow.visible = True

    # --- camera and projection ----------------------------------------------------------
    def frame(self) -> None:
        """Fit the camera to all forms (a top view when every form is a planar curve)."""
        if not self._forms:
            return
        lo = np.min([fv.bounds[0] for fv in self._forms.values()], axis=0)
        hi = np.max([fv.bounds[1] for fv in self._forms.values()], axis=0)
        self._extent_m = max(float(np.linalg.norm(hi - lo)), 1e-6)
        cam = self.view.camera
        flat_curves = all(fv.is_curve for fv in self._forms.values()) and hi[2] - lo[2] < 1e-9
        if flat_curves:
            cam.elevation, cam.azimuth = 90.0, 0.0
        pad = 1e-3 * self._extent_m
        cam.set_range(
            x=(lo[0] - pad, hi[0] + pad), y=(lo[1] - pad, hi[1] + pad),
            z=(lo[2] - pad, hi[2] + pad), margin=0.08,
        )  # fmt: skip
        self._framed = True
        self.canvas.update()

    @property
    def scene_size_m(self) -> float:
        """Diagonal of the framed forms' bounding box, metres (0.1 before any framing)."""
        return self._extent_m

    def set_view(self, *, elevation: float, azimuth: float) -> None:
        """Turn the camera to the given angles, degrees (keeps centre and zoom)."""
        self.view.camera.elevation, self.view.camera.azimuth = float(elevation), float(azimuth)
        self.canvas.update()

    def world_to_canvas(self, points_m: Any) -> FloatArray:
        """Canvas pixel coordinates (x right, y down) of world points.

        Args:
            points_m: shape (3,) or (N, 3), metres.

        Returns:
            Shape (2,) or (N, 2), pixels; row ``y``, column ``x`` of a render.
        """
        pts = np.atleast_2d(np.asarray(points_m, dtype=np.float64))
        tr = self.view.scene.node_transform(self.canvas.scene)
        mapped = np.asarray(tr.map(pts))
        xy = mapped[:, :2] / mapped[:, 3:4]
        return xy[0] if np.ndim(points_m) == 1 else xy

    # --- rendering and lifetime -------------------------------------------------------------
    def render(self) -> np.ndarray[Any, np.dtype[np.uint8]]:
        """Draw offscreen and return the image, shape (height, width, 3) uint8 RGB."""
        return np.asarray(self.canvas.render(alpha=False))

    def clear(self) -> None:
        """Drop every form, hide tool and arrow, and re-arm auto framing (re-use a canvas)."""
        for fv in self._forms.values():
            fv.remove()
        self._forms.clear()
        self.tool.visible = self.arrow.visible = False
        self._set_hud("")
        self._framed = False
        self._extent_m = 0.1
        self.view.camera.elevation, self.view.camera.azimuth = 35.0, -50.0
        self.canvas.update()

    def close(self) -> None:
        """Close the canvas (its window, when shown)."""
        self.canvas.close()
