"""Typed, frozen messages that flow between actors, drivers and viz.

Data flows one way: device -> tool -> form -> viz / force. Every message is a
frozen ``msgspec.Struct`` (slotted, hashable, and not tracked by the garbage
collector: a message holds values, never a cycle); vectors are tuples of
floats and every field name carries its unit (``_m``, ``_s``, ``_n``, ``_nm``,
``_rad``, ...). Time stamps (``stamp_s``) are seconds on the runtime's clock
(wall or simulated).

Orientation is a unit quaternion ``(x, y, z, w)`` (scipy's scalar-last order).

The same classes are the schema of every encoding: JSON with a JSON schema per
type in recordings, MessagePack with the type's name and
:attr:`Message.schema_version` between processes (see
:class:`visurf.recording.MessageCodec`). A field that holds a form or a tool
spec is typed by the protocols of :mod:`visurf.typing`, which the codec turns
into ``visurf.form`` mappings and tagged tool specs.
"""

from __future__ import annotations

from typing import ClassVar

import msgspec

from visurf.typing import FormLike, ToolSpecLike

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]

IDENTITY_QUAT: Quat = (0.0, 0.0, 0.0, 1.0)
ZERO3: Vec3 = (0.0, 0.0, 0.0)


class Message(msgspec.Struct, frozen=True, gc=False, forbid_unknown_fields=True):
    """Base of every message: frozen, slotted, its fields its schema.

    Attributes:
        schema_version: the version of this type's layout; a subclass raises it
            whenever it changes a field, so a peer on another version is
            refused rather than misread.
    """

    schema_version: ClassVar[int] = 1


class Pose(Message, frozen=True):
    """The device (tool) pose: 6 DOF.

    Attributes:
        stamp_s: time of the measurement, seconds.
        position_m: tool reference point in the world frame, metres.
        orientation_xyzw: unit quaternion (x, y, z, w), world from tool.
    """

    stamp_s: float
    position_m: Vec3
    orientation_xyzw: Quat = IDENTITY_QUAT


class Twist(Message, frozen=True):
    """Device velocity in the world frame.

    Attributes:
        stamp_s: time, seconds.
        linear_m_per_s: linear velocity, m/s.
        angular_rad_per_s: angular velocity, rad/s.
    """

    stamp_s: float
    linear_m_per_s: Vec3 = ZERO3
    angular_rad_per_s: Vec3 = ZERO3


class Wrench(Message, frozen=True):
    """A force and torque at the end effector in the world frame.

    Attributes:
        stamp_s: time, seconds.
        force_n: force, newtons.
        torque_nm: torque, newton-metres.
    """

    stamp_s: float
    force_n: Vec3 = ZERO3
    torque_nm: Vec3 = ZERO3


class VelocityCommand(Message, frozen=True):
    """A commanded Cartesian velocity for the device (CSV mode).

    Attributes:
        stamp_s: time, seconds.
        linear_m_per_s: commanded linear velocity, m/s.
        angular_rad_per_s: commanded angular velocity, rad/s.
    """

    stamp_s: float
    linear_m_per_s: Vec3 = ZERO3
    angular_rad_per_s: Vec3 = ZERO3


class PositionCommand(Message, frozen=True):
    """A commanded Cartesian pose for the device (CSP mode).

    Attributes:
        stamp_s: time, seconds.
        position_m: target position, metres.
        orientation_xyzw: target orientation quaternion (x, y, z, w).
    """

    stamp_s: float
    position_m: Vec3
    orientation_xyzw: Quat = IDENTITY_QUAT


class ForceCommand(Message, frozen=True):
    """A force to render on the user's hand (the haptic output).

    Attributes:
        stamp_s: time, seconds.
        force_n: force, newtons.
        torque_nm: torque, newton-metres.
    """

    stamp_s: float
    force_n: Vec3 = ZERO3
    torque_nm: Vec3 = ZERO3


class Contact(Message, frozen=True):
    """A tool's contact with a form, for force feedback.

    Attributes:
        stamp_s: time of the pose that produced this contact, seconds.
        tool: name of the tool instance.
        form_id: the form touched ("" when ``in_contact`` is False).
        in_contact: whether the tool penetrates the form.
        penetration_m: depth of penetration along ``normal``, metres (>= 0).
        normal: unit contact normal pointing out of the form toward the tool.
        point_m: contact point on the form, metres.
        resisting_force_n: the force the form pushes back with, newtons.
        deformed: whether this contact made the form deform.
    """

    stamp_s: float
    tool: str
    form_id: str = ""
    in_contact: bool = False
    penetration_m: float = 0.0
    normal: Vec3 = (0.0, 0.0, 1.0)
    point_m: Vec3 = ZERO3
    resisting_force_n: Vec3 = ZERO3
    deformed: bool = False


class ContactProxy(Message, frozen=True):
    """A tool's contact as a local plane the device renders against every cycle.

    The intermediate representation of Mark et al. 1996 ("Adding force
    feedback to graphics systems"): the tool node sends it at the modeller's
    rate; the device computes penetration and force every cycle from its
    current pose, ``depth = (point_m - x) . normal``, while the pose stays
    within ``radius_m`` of ``anchor_m``. A proxy older than the haptics'
    ``contact.max_age_s`` (or one whose tool node is gone) fades out over
    ``contact.fade_s``.

    Attributes:
        stamp_s: stamp of the device pose it was computed from, seconds (the
            device's clock: the device measures its age).
        tool: the tool node that sent it.
        form_id: the form touched ("" when ``valid`` is False).
        valid: whether there is a plane to render (False: the tool is free).
        point_m: a point of the plane, metres: where the tool's reference
            point would just touch the form.
        normal: unit normal of the plane, out of the form toward the tool.
        anchor_m: the tool position the plane was computed at, metres.
        radius_m: the plane holds within this distance of ``anchor_m``, metres.
        stiffness_n_per_m: the tool's contact stiffness, N/m (0: the rig file's).
        hardness_n: the form's hardness, N (0: the rig file's).
    """

    stamp_s: float
    tool: str
    form_id: str = ""
    valid: bool = False
    point_m: Vec3 = ZERO3
    normal: Vec3 = (0.0, 0.0, 1.0)
    anchor_m: Vec3 = ZERO3
    radius_m: float = 0.0
    stiffness_n_per_m: float = 0.0
    hardness_n: float = 0.0


class DeformRequest(Message, frozen=True):
    """A tool tells a form how to deform (paper section 3, merit 3).

    Attributes:
        stamp_s: time, seconds.
        form_id: the form to deform.
        tool: the tool's spec, a frozen typed value (one class per tool kind,
            see :class:`visurf.tools.ToolSpec`); the form actor gets the tool
            built from it by the shared registry, so the request is data and
            replays exactly.
        position_m: locus position, metres.
        orientation_xyzw: locus orientation quaternion (x, y, z, w).
        seq: sender's sequence number, for ordering and diagnostics.
    """

    stamp_s: float
    form_id: str
    tool: ToolSpecLike
    position_m: Vec3
    orientation_xyzw: Quat = IDENTITY_QUAT
    seq: int = 0


class FormState(Message, frozen=True):
    """A form's state after a change.

    Attributes:
        stamp_s: time, seconds.
        form_id: the form's name.
        version: increases by one with every applied change (undo/redo too).
        form: the immutable form snapshot (``BSplineCurve`` or ``BSplineSurface``).
        region: the parameter region last deformed, ``((u0, u1), (v0, v1))`` for a
            surface or ``((t0, t1),)`` for a curve; empty when unknown.
        compaction_tol_m: the form node's knot-removal tolerance after each
            deformation, metres (0: no compaction); a replay uses it to
            reproduce the form bit for bit.
    """

    stamp_s: float
    form_id: str
    version: int
    form: FormLike
    region: tuple[tuple[float, float], ...] = ()
    compaction_tol_m: float = 0.0


class SelectTool(Message, frozen=True):
    """Switch the active tool of a tool actor.

    Attributes:
        stamp_s: time, seconds.
        tool: the new tool's spec (see :class:`visurf.tools.ToolSpec`).
    """

    stamp_s: float
    tool: ToolSpecLike


class DeviceStatus(Message, frozen=True):
    """The device's state, published by the driver.

    Attributes:
        stamp_s: time, seconds.
        state: a short state name (``"operational"``, ``"quick_stop"``, ...).
        reason: why the device is in this state (empty when nominal).
        cycle_hz: measured cycle rate, hertz.
        skipped_cycles: cycles skipped after stalls since start.
        malformed_frames: received frames that broke their protocol's rules
            (wrong length for their COB-ID) and were ignored, since start.
        warnings: what the driver saw on the bus that did not stop the device
            but an operator should know (another SYNC producer, malformed
            frames by service), one line each.
    """

    stamp_s: float
    state: str
    reason: str = ""
    cycle_hz: float = 0.0
    skipped_cycles: int = 0
    malformed_frames: int = 0
    warnings: tuple[str, ...] = ()


class UndoRequest(Message, frozen=True):
    """Ask a form actor to step back one change in its history.

    Attributes:
        stamp_s: time, seconds.
        form_id: the form.
    """

    stamp_s: float
    form_id: str


class RedoRequest(Message, frozen=True):
    """Ask a form actor to re-apply the change it last undid.

    Attributes:
        stamp_s: time, seconds.
        form_id: the form.
    """

    stamp_s: float
    form_id: str


class DeformRejected(Message, frozen=True):
    """A form actor refused a deform request; the form is unchanged.

    Attributes:
        stamp_s: time of the request, seconds.
        form_id: the form.
        seq: the request's sequence number.
        reason: why (the :class:`visurf.errors.DeformationError` message).
    """

    stamp_s: float
    form_id: str
    seq: int
    reason: str


class SaveFormRequest(Message, frozen=True):
    """Ask a form actor to save its state to a file (atomic write).

    Attributes:
        stamp_s: time, seconds.
        form_id: the form.
        path: the file to write.
    """

    stamp_s: float
    form_id: str
    path: str


class RestoreFormRequest(Message, frozen=True):
    """Ask a form actor to restore its state from a file saved by :class:`SaveFormRequest`.

    Attributes:
        stamp_s: time, seconds.
        form_id: the form.
        path: the file to read.
    """

    stamp_s: float
    form_id: str
    path: str


class DeformUnchanged(Message, frozen=True):
    """A form actor applied a deform request that did not change the form.

    The answer to a request that neither changed the form (no new
    :class:`FormState`) nor was refused (no :class:`DeformRejected`), so the
    sender knows the request is settled.

    Attributes:
        stamp_s: time of the request, seconds.
        form_id: the form.
        seq: the request's sequence number.
        version: the form's (unchanged) version.
    """

    stamp_s: float
    form_id: str
    seq: int
    version: int


class NodeStatus(Message, frozen=True):
    """A node of another process appeared or went away (its liveliness token).

    Published on the local bus by the transport bridge, so nodes learn that a
    peer is gone (the device fades a gone tool's proxy; a modeller says that
    the device is gone and keeps its forms).

    Attributes:
        stamp_s: when the bridge saw it, seconds (this process's clock).
        process: the process the node runs in.
        node: the node's name.
        alive: True when it appeared, False when it went away.
    """

    stamp_s: float
    process: str
    node: str
    alive: bool


class ProcessState(Message, frozen=True):
    """A process of a launch says how far it is.

    Attributes:
        stamp_s: time, seconds (the sender's clock).
        process: the process's name in the launch file.
        state: ``"ready"`` (warm: every kernel compiled, waiting for the
            others), ``"running"``, ``"done"`` (its sources played to the
            end) or ``"stopping"``.
        reason: why, when it is stopping on a problem ("" otherwise).
        pid: the process's id on its machine.
    """

    stamp_s: float
    process: str
    state: str
    reason: str = ""
    pid: int = 0
