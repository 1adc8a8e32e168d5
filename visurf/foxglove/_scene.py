"""The scene in Foxglove's well-known schemas, from a :class:`~visurf.drawing.ViewModel`.

Foxglove's 3D panel draws only its own schemas, recognised by name; ViSurf's
JSON channels show in its Plot, Table and Raw panels but not in 3D. A
:class:`SceneEncoder` turns what changed in a view model into protobuf
messages on these topics (each the whole truth about its entities, so the
latest message of a topic is enough: a viewer that seeks in a recording, or
connects late, sees everything):

=============================  ======================  =========================================
topic                          schema                  what
=============================  ======================  =========================================
``/foxglove/forms/<id>``       ``foxglove.SceneUpdate`` the form: a surface as a GLB model (the
                                                       last region a second material) and the
                                                       region's outline; a curve as lines
``/foxglove/forms/<id>/net``   ``foxglove.SceneUpdate`` its control net as lines (a GLB model of
                                                       line segments; a curve's polygon as a line)
``/foxglove/tool``             ``foxglove.SceneUpdate`` the tool's shape, in frame ``tool``
``/foxglove/force``            ``foxglove.SceneUpdate`` the contact force as an arrow
``/foxglove/hud``              ``foxglove.SceneUpdate`` loop rate, force, tool, hardness as text
                                                       beside the device
``/foxglove/tf``               ``foxglove.FrameTransforms`` ``world`` -> ``device`` (the linear
                                                       axes' carriage) -> ``tool`` (the rotary
                                                       axes' orientation)
``/foxglove/device``           ``foxglove.Log``        the device's status when it changes
=============================  ======================  =========================================

Only what changed is encoded: a pose moves the ``device`` and ``tool`` frames
(a few hundred bytes), the surface is sent again only with a new form state.
The SDK (``foxglove-sdk``, the ``foxglove`` extra) builds and encodes the
messages; it is imported on first use.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Iterable
from dataclasses import dataclass
from types import ModuleType
from typing import Any

import numpy as np

from visurf.drawing import (
    ARROW_COLOR,
    ARROW_RADIUS_REL,
    CURVE_COLOR,
    NET_COLOR,
    OUTLINE_LIFT_REL,
    REGION_COLOR,
    SURFACE_COLOR,
    TOOL_COLOR,
    Rgba,
    ViewModel,
    arrow_length_m,
    as_3d,
    clip_interval,
    curve_points,
    surface_mesh,
    tool_mesh,
)
from visurf.errors import ConfigError
from visurf.foxglove._glb import MEDIA_TYPE, Part, glb_mesh
from visurf.messages import DeviceStatus, FormState

logger = logging.getLogger(__name__)

FRAME_WORLD = "world"
FRAME_DEVICE = "device"
FRAME_TOOL = "tool"

TOPIC_PREFIX = "/foxglove"
TOPIC_TOOL = "/foxglove/tool"
TOPIC_FORCE = "/foxglove/force"
TOPIC_HUD = "/foxglove/hud"
TOPIC_TF = "/foxglove/tf"
TOPIC_DEVICE = "/foxglove/device"

SCENE_UPDATE = "foxglove.SceneUpdate"
FRAME_TRANSFORMS = "foxglove.FrameTransforms"
LOG = "foxglove.Log"

#: Sub-intervals per knot span and most samples per direction of a surface
#: sent to Foxglove (a browser draws it; 128 x 128 vertices are ~400 kB).
FOXGLOVE_PER_SPAN = 2
FOXGLOVE_MAX_SAMPLES = 128
#: Size of the scene before any form arrived, metres (sizes the arrow and HUD).
DEFAULT_SCENE_M = 0.2

_NS = 1_000_000_000


def form_topic(form_id: str) -> str:
    """``/foxglove/forms/<id>``: the form's surface (or curve) and its region."""
    return f"{TOPIC_PREFIX}/forms/{form_id}"


def net_topic(form_id: str) -> str:
    """``/foxglove/forms/<id>/net``: the form's control net."""
    return f"{form_topic(form_id)}/net"


def sdk() -> tuple[ModuleType, ModuleType]:
    """The SDK's ``foxglove`` and ``foxglove.messages`` modules.

    Raises:
        ConfigError: when ``foxglove-sdk`` is not installed, saying how to install it.
    """
    try:
        import foxglove
        import foxglove.messages as fm
    except ImportError as err:
        raise ConfigError(
            "the Foxglove view needs the foxglove-sdk package: pip install 'visurf[foxglove]'"
        ) from err
    return foxglove, fm


def schema_of(name: str) -> Any:
    """The SDK's :class:`foxglove.Schema` (name, encoding ``protobuf``, data) of a schema name.

    Raises:
        ValueError: for a name this module does not write.
        ConfigError: without the SDK.
    """
    _, fm = sdk()
    classes = {SCENE_UPDATE: fm.SceneUpdate, FRAME_TRANSFORMS: fm.FrameTransforms, LOG: fm.Log}
    if name not in classes:
        raise ValueError(f"no Foxglove schema {name!r} here; known: {', '.join(sorted(classes))}")
    return classes[name].get_schema()


@dataclass(frozen=True, slots=True)
class FoxgloveMessage:
    """One encoded message of a Foxglove channel.

    Attributes:
        topic: the channel's topic.
        schema_name: ``foxglove.SceneUpdate``, ``foxglove.FrameTransforms`` or ``foxglove.Log``.
        payload: the protobuf bytes.
        log_time_ns: when, nanoseconds on the system's clock.
    """

    topic: str
    schema_name: str
    payload: bytes
    log_time_ns: int


def _time(fm: ModuleType, stamp_s: float) -> Any:
    ns = max(0, round(stamp_s * _NS))
    return fm.Timestamp(ns // _NS, ns % _NS)


def _color(fm: ModuleType, rgba: Rgba) -> Any:
    return fm.Color(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3])


def _pose(fm: ModuleType, position: Iterable[float] = (0.0, 0.0, 0.0), xyzw: Any = None) -> Any:
    x, y, z = (float(c) for c in position)
    qx, qy, qz, qw = (0.0, 0.0, 0.0, 1.0) if xyzw is None else (float(c) for c in xyzw)
    return fm.Pose(
        position=fm.Vector3(x=x, y=y, z=z), orientation=fm.Quaternion(x=qx, y=qy, z=qz, w=qw)
    )


def _points(fm: ModuleType, pts: np.ndarray[Any, Any]) -> list[Any]:
    return [fm.Point3(x=x, y=y, z=z) for x, y, z in pts.reshape(-1, 3).tolist()]


def _net_indices(n_u: int, n_v: int) -> np.ndarray[Any, Any]:
    """Line-list indices (pairs) of an (n_u, n_v) control net laid out row-major."""
    idx = np.arange(n_u * n_v).reshape(n_u, n_v)
    along_u = np.stack((idx[:-1, :], idx[1:, :]), axis=-1).reshape(-1)
    along_v = np.stack((idx[:, :-1], idx[:, 1:]), axis=-1).reshape(-1)
    return np.concatenate((along_u, along_v))


def _arrow_orientation(direction: np.ndarray[Any, Any]) -> tuple[float, float, float, float]:
    """The quaternion (x, y, z, w) turning +x onto the unit vector ``direction``."""
    x = np.array([1.0, 0.0, 0.0])
    c = float(np.dot(x, direction))
    if c < -1.0 + 1e-12:
        return (0.0, 0.0, 1.0, 0.0)  # half a turn about z
    axis = np.cross(x, direction)
    w = 1.0 + c
    n = math.sqrt(w * w + float(np.dot(axis, axis)))
    return (axis[0] / n, axis[1] / n, axis[2] / n, w / n)


class SceneEncoder:
    """Encodes the changes of a view model as Foxglove messages (see the module doc).

    Args:
        per_span: sub-intervals per knot span of a surface.
        max_samples: most samples per direction of a surface.
        samples: exactly ``(n_u, n_v)`` samples instead (benchmarks).

    Raises:
        ConfigError: without the SDK (``pip install 'visurf[foxglove]'``).
    """

    def __init__(
        self,
        *,
        per_span: int = FOXGLOVE_PER_SPAN,
        max_samples: int = FOXGLOVE_MAX_SAMPLES,
        samples: tuple[int, int] | None = None,
    ) -> None:
        self._fg, self._fm = sdk()
        self.per_span = per_span
        self.max_samples = max_samples
        self.samples = samples
        self._bounds: dict[str, tuple[np.ndarray[Any, Any], np.ndarray[Any, Any]]] = {}
        self._tool_spec: dict[str, Any] | None = None
        self._device: tuple[str, str, tuple[str, ...]] | None = None
        self.frames = 0

    @property
    def scene_size_m(self) -> float:
        """Diagonal of the forms' bounding box, metres (:data:`DEFAULT_SCENE_M` before any)."""
        if not self._bounds:
            return DEFAULT_SCENE_M
        lo = np.min([b[0] for b in self._bounds.values()], axis=0)
        hi = np.max([b[1] for b in self._bounds.values()], axis=0)
        return max(float(np.linalg.norm(hi - lo)), 1e-6)

    def frame(
        self, model: ViewModel, stamp_s: float, *, full: bool = False
    ) -> list[FoxgloveMessage]:
        """The messages for what changed in ``model`` since the last frame.

        Args:
            model: the view model (its changes are taken).
            stamp_s: the frame's time, seconds on the system's clock.
            full: encode everything, not only what changed (a new viewer).

        Raises:
            ValueError: for a surface whose control points are not 3-D.
        """
        changes = model.take_changes()
        forms = model.forms
        form_ids = set(changes.forms) | (set(forms) if full else set())
        t_ns = max(0, round(stamp_s * _NS))
        out: list[FoxgloveMessage] = []

        def add(topic: str, schema: str, message: Any) -> None:
            out.append(FoxgloveMessage(topic, schema, message.encode(), t_ns))

        for form_id in sorted(form_ids):
            state = forms.get(form_id)
            if state is None:
                self._bounds.pop(form_id, None)
                for topic, entity in ((form_topic(form_id), "form"), (net_topic(form_id), "net")):
                    add(topic, SCENE_UPDATE, self._deletion(f"{entity}/{form_id}", stamp_s))
                continue
            body, net = self._form(state, stamp_s)
            add(form_topic(form_id), SCENE_UPDATE, body)
            add(net_topic(form_id), SCENE_UPDATE, net)
        spec = model.tool_spec
        if changes.tool or full:
            pose = model.pose
            if pose is not None:
                add(TOPIC_TF, FRAME_TRANSFORMS, self._transforms(pose, stamp_s))
            if spec is not None and (full or spec != self._tool_spec):
                add(TOPIC_TOOL, SCENE_UPDATE, self._tool(spec, stamp_s))
            self._tool_spec = spec
        if changes.force or changes.forms or full:
            add(TOPIC_FORCE, SCENE_UPDATE, self._force(model, stamp_s))
        if changes.hud or full:
            add(TOPIC_HUD, SCENE_UPDATE, self._hud(model, stamp_s))
            device = model.device
            if device is not None and self._device_changed(device, full):
                add(TOPIC_DEVICE, LOG, self._log(device))
        self.frames += 1
        return out

    # --- entities ---------------------------------------------------------------------------
    def _entity(
        self, entity_id: str, stamp_s: float, frame_id: str = FRAME_WORLD, **kw: Any
    ) -> Any:
        fm = self._fm
        return fm.SceneEntity(timestamp=_time(fm, stamp_s), frame_id=frame_id, id=entity_id, **kw)

    def _update(self, entity: Any) -> Any:
        return self._fm.SceneUpdate(entities=[entity])

    def _deletion(self, entity_id: str, stamp_s: float) -> Any:
        fm = self._fm
        return fm.SceneUpdate(
            deletions=[
                fm.SceneEntityDeletion(
                    timestamp=_time(fm, stamp_s),
                    type=fm.SceneEntityDeletionType.MatchingId,
                    id=entity_id,
                )
            ]
        )

    def _lines(self, pts: np.ndarray[Any, Any], rgba: Rgba, *, width_px: float) -> Any:
        """A line strip through ``pts`` (N, 3), ``width_px`` wide on screen."""
        fm = self._fm
        return fm.LinePrimitive(
            type=fm.LinePrimitiveLineType.LineStrip,
            pose=_pose(fm),
            thickness=width_px,
            scale_invariant=True,
            points=_points(fm, pts),
            color=_color(fm, rgba),
        )

    def _form(self, state: FormState, stamp_s: float) -> tuple[Any, Any]:
        form: Any = state.form
        fid = state.form_id
        ctrl = np.asarray(form.control_points, dtype=np.float64)
        if not hasattr(form, "tessellate"):  # a curve
            t0, t1 = form.domain
            pts = curve_points(form)
            lines = [self._lines(pts, CURVE_COLOR, width_px=3.0)]
            region = clip_interval(state.region[0], t0, t1) if len(state.region) == 1 else ()
            if region:
                part = curve_points(form, (region[0], region[1]))
                lines.append(self._lines(part, REGION_COLOR, width_px=5.0))
            ctrl3 = as_3d(ctrl)
            self._bounds[fid] = (
                np.minimum(pts.min(0), ctrl3.min(0)),
                np.maximum(pts.max(0), ctrl3.max(0)),
            )
            body = self._entity(f"form/{fid}", stamp_s, lines=lines)
            net = self._entity(
                f"net/{fid}",
                stamp_s,
                lines=[self._lines(ctrl3, NET_COLOR, width_px=1.0)],
            )
            return self._update(body), self._update(net)
        mesh = surface_mesh(
            form,
            state.region,
            per_span=self.per_span,
            max_samples=self.max_samples,
            samples=self.samples,
        )
        lo, hi = mesh.bounds()
        self._bounds[fid] = (
            np.minimum(lo, ctrl.reshape(-1, 3).min(0)),
            np.maximum(hi, ctrl.reshape(-1, 3).max(0)),
        )
        inside = mesh.region_faces()
        glb = glb_mesh(
            mesh.points_m.reshape(-1, 3),
            (
                Part(mesh.faces[~inside], SURFACE_COLOR),
                Part(mesh.faces[inside], REGION_COLOR),
            ),
            normals=mesh.normals.reshape(-1, 3),
        )
        model = self._model(glb, SURFACE_COLOR)
        lines = []
        if mesh.region:
            lift = OUTLINE_LIFT_REL * float(np.linalg.norm(hi - lo))
            outline = mesh.region_outline(lift)
            lines.append(self._lines(outline, REGION_COLOR, width_px=2.0))
        body = self._entity(f"form/{fid}", stamp_s, models=[model], lines=lines)
        # the net as line segments in a GLB: numpy to bytes, no message per control point
        n_u, n_v = ctrl.shape[:2]
        net_glb = glb_mesh(ctrl.reshape(-1, 3), (Part(_net_indices(n_u, n_v), NET_COLOR, "lines"),))
        net_model = self._model(net_glb, NET_COLOR)
        net = self._entity(f"net/{fid}", stamp_s, models=[net_model])
        return self._update(body), self._update(net)

    def _model(self, glb: bytes, color: Rgba) -> Any:
        """A GLB model at the frame's origin, drawn in its own colours (``color`` as a fallback)."""
        fm = self._fm
        return fm.ModelPrimitive(
            pose=_pose(fm),
            scale=fm.Vector3(x=1.0, y=1.0, z=1.0),
            color=_color(fm, color),
            override_color=False,
            media_type=MEDIA_TYPE,
            data=glb,
        )

    def _tool(self, spec: dict[str, Any], stamp_s: float) -> Any:
        fm = self._fm
        verts, faces = tool_mesh(spec)
        glb = glb_mesh(verts, (Part(faces, TOOL_COLOR),))
        model = self._model(glb, TOOL_COLOR)
        metadata = [fm.KeyValuePair(key="kind", value=str(spec.get("kind", "")))]
        entity = self._entity(
            "tool",
            stamp_s,
            frame_id=FRAME_TOOL,
            frame_locked=True,
            models=[model],
            metadata=metadata,
        )
        return self._update(entity)

    def _transforms(self, pose: Any, stamp_s: float) -> Any:
        fm = self._fm
        x, y, z = pose.position_m
        qx, qy, qz, qw = pose.orientation_xyzw
        t = _time(fm, stamp_s)
        return fm.FrameTransforms(
            transforms=[
                fm.FrameTransform(
                    timestamp=t,
                    parent_frame_id=FRAME_WORLD,
                    child_frame_id=FRAME_DEVICE,
                    translation=fm.Vector3(x=x, y=y, z=z),
                    rotation=fm.Quaternion(x=0.0, y=0.0, z=0.0, w=1.0),
                ),
                fm.FrameTransform(
                    timestamp=t,
                    parent_frame_id=FRAME_DEVICE,
                    child_frame_id=FRAME_TOOL,
                    translation=fm.Vector3(x=0.0, y=0.0, z=0.0),
                    rotation=fm.Quaternion(x=qx, y=qy, z=qz, w=qw),
                ),
            ]
        )

    def _force(self, model: ViewModel, stamp_s: float) -> Any:
        force = model.force()
        if force is None:
            return self._deletion("force", stamp_s)
        fm = self._fm
        origin, vec = force
        v = np.asarray(vec, dtype=np.float64)
        magnitude = float(np.linalg.norm(v))
        size = self.scene_size_m
        length = arrow_length_m(magnitude, size, model.hardness_n)
        radius = ARROW_RADIUS_REL * size
        head = min(0.3 * length, 6.0 * radius)
        arrow = fm.ArrowPrimitive(
            pose=_pose(fm, origin, _arrow_orientation(v / magnitude)),
            shaft_length=length - head,
            shaft_diameter=2.0 * radius,
            head_length=head,
            head_diameter=5.0 * radius,
            color=_color(fm, ARROW_COLOR),
        )
        metadata = [fm.KeyValuePair(key="force_n", value=f"{magnitude:.4g}")]
        return self._update(self._entity("force", stamp_s, arrows=[arrow], metadata=metadata))

    def _hud(self, model: ViewModel, stamp_s: float) -> Any:
        fm = self._fm
        size = self.scene_size_m
        text = fm.TextPrimitive(
            pose=_pose(fm, (0.0, 0.0, 0.25 * size)),
            billboard=True,
            font_size=14.0,
            scale_invariant=True,
            color=_color(fm, (1.0, 1.0, 1.0, 1.0)),
            text=model.hud().text(),
        )
        return self._update(self._entity("hud", stamp_s, frame_id=FRAME_DEVICE, texts=[text]))

    def _device_changed(self, device: DeviceStatus, full: bool) -> bool:
        key = (device.state, device.reason, device.warnings)
        changed = full or key != self._device
        self._device = key
        return changed

    def _log(self, device: DeviceStatus) -> Any:
        fm = self._fm
        if device.state in ("fault", "quick_stop"):
            level = fm.LogLevel.Error
        elif device.warnings or device.reason:
            level = fm.LogLevel.Warning
        else:
            level = fm.LogLevel.Info
        parts = [f"device {device.state}"]
        if device.reason:
            parts.append(device.reason)
        parts.extend(device.warnings)
        parts.append(
            f"{device.cycle_hz:.0f} Hz, {device.skipped_cycles} cycles skipped, "
            f"{device.malformed_frames} malformed frames"
        )
        return fm.Log(
            timestamp=_time(fm, device.stamp_s),
            level=level,
            message="; ".join(parts),
            name="visurf.device",
        )
