"""The rig file's rules that span nodes, and its checks against each node's EDS.

Run by :func:`~visurf.drivers.canopen.load_rig` before anything opens a bus,
so the master never starts a rig it would have to abandon half-configured.
Every refusal is one :class:`~visurf.errors.ConfigError` line naming the rig
file, the key's JSON path and the reason (the EDS file and the object, where
one is at fault)::

    rig.yaml: $.nodes.axis_x.sdo[2]: drive.eds: object 0x6041:00 (statusword) is read-only (ro); the sdo list writes objects
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping
from typing import NoReturn

from canopen.objectdictionary import datatypes as dt

from visurf import _schema
from visurf.errors import ConfigError

from . import _od
from ._busload import check_bus_load
from ._eds import Eds
from ._mapping import PdoLayout, pdo_layouts
from ._pdo import type_name, value_range
from ._rigmodel import BusConfig, NodeConfig, RigConfig, RigSettings

logger = logging.getLogger(__name__)

#: Kinematic order of the six joints: three linear then three rotary axes.
JOINT_ORDER: tuple[tuple[str, str], ...] = (
    ("linear", "x"),
    ("linear", "y"),
    ("linear", "z"),
    ("rotary", "x"),
    ("rotary", "y"),
    ("rotary", "z"),
)
#: Objects the master sets itself, from other keys of the rig file: an ``sdo``
#: list that wrote them would undo what those keys say.
_MASTER_OWNED = {
    _od.MODES_OF_OPERATION: "rig.mode",
    _od.PRODUCER_HEARTBEAT_TIME: "rig.heartbeat_producer_ms",
    _od.CONSUMER_HEARTBEAT_TIME: "the node's dead_master.consumer_ms",
    _od.ABORT_CONNECTION_OPTION_CODE: "the node's dead_master.abort_connection",
    _od.ERROR_BEHAVIOUR: "the node's dead_master.communication_error",
    _od.QUICK_STOP_OPTION_CODE: "the node's quick_stop_option",
}


def _fail(source: str, path: str, reason: str) -> NoReturn:
    _schema.fail(ConfigError, source, path, reason)


# -- rules between nodes (no EDS needed) ------------------------------------------------


def check_layout(
    source: str, nodes: list[NodeConfig], buses: tuple[BusConfig, ...], rig: RigSettings
) -> tuple[NodeConfig, ...]:
    """Buses, node ids, the six joints, one sensor, roles' PDOs; the nodes in rig order.

    Returns:
        The drives in kinematic order, then the sensor, then the aux nodes.

    Raises:
        ConfigError: a rule is broken.
    """
    bus_names = {b.name for b in buses}
    seen: dict[tuple[str, int], str] = {}
    for node in nodes:
        where = f"$.nodes.{node.name}"
        if node.bus not in bus_names:
            _fail(
                source,
                f"{where}.bus",
                f"no bus named {node.bus!r} (buses: {', '.join(sorted(bus_names))})",
            )
        key = (node.bus, node.node_id)
        if key in seen:
            _fail(
                source,
                f"{where}.node_id",
                f"{node.node_id} is already used by {seen[key]} on bus {node.bus}; give every "
                "node on a bus its own id",
            )
        seen[key] = node.name
        if node.node_id == rig.master_node_id:
            _fail(
                source,
                f"{where}.node_id",
                f"{node.node_id} is the master's own id (rig.master_node_id); give the node "
                "another id or move the master's",
            )
        if not node.mandatory and node.role != "aux":
            _fail(
                source,
                f"{where}.mandatory",
                f"a {node.role} cannot be optional: the haptic loop needs every drive and the "
                "sensor (only aux nodes may be absent)",
            )
        _check_role_pdos(source, node, rig.mode)
        _check_dead_master(source, node, rig)
    drives: dict[tuple[str, str], NodeConfig] = {}
    for node in nodes:
        if node.joint is not None:
            key2 = (node.joint.kind, node.joint.axis)
            if key2 in drives:
                _fail(
                    source,
                    f"$.nodes.{node.name}.joint",
                    f"{key2[0]} {key2[1]} is already driven by {drives[key2].name}",
                )
            drives[key2] = node
    missing = [f"{k} {a}" for k, a in JOINT_ORDER if (k, a) not in drives]
    if missing:
        _fail(
            source,
            "$.nodes",
            "the rig needs six drives (linear x, y, z and rotary x, y, z); "
            f"missing: {', '.join(missing)}",
        )
    sensors = [n for n in nodes if n.role == "ft_sensor"]
    if len(sensors) != 1:
        _fail(source, "$.nodes", f"the rig needs exactly one ft_sensor node (got {len(sensors)})")
    aux = [n for n in nodes if n.role == "aux"]
    return (*(drives[k] for k in JOINT_ORDER), sensors[0], *aux)


def _check_role_pdos(source: str, node: NodeConfig, mode: str) -> None:
    where = f"$.nodes.{node.name}"
    mapped_rx = {obj for pdo in node.rpdos for obj in pdo.objects}
    mapped_tx = {obj for pdo in node.tpdos for obj in pdo.objects}
    if node.role == "aux":
        if node.rpdos or node.tpdos:
            _fail(
                source,
                f"{where}.{'rpdo' if node.rpdos else 'tpdo'}",
                "an aux node exchanges no PDOs with the master; remove them (or make it a drive)",
            )
        return
    if node.role == "drive":
        target = _od.OBJECT_NAMES["target_velocity" if mode == "csv" else "target_position"]
        needed_rx = {_od.OBJECT_NAMES["controlword"], target}
        needed_tx = {_od.OBJECT_NAMES["statusword"], _od.OBJECT_NAMES["position_actual_value"]}
    else:
        if node.rpdos:
            _fail(source, f"{where}.rpdo", "a sensor has no write path; remove its RPDOs")
        needed_rx = set()
        needed_tx = {axis.object for axis in node.wrench}
    for needed, mapped, key in ((needed_rx, mapped_rx, "rpdo"), (needed_tx, mapped_tx, "tpdo")):
        missing = sorted(needed - mapped)
        if missing:
            labels = ", ".join(_od.describe_object(*obj) for obj in missing)
            what = f"mode {mode}" if node.role == "drive" else "its wrench"
            _fail(
                source,
                f"{where}.{key}",
                f"{what} needs {labels} mapped; add {'them' if len(missing) > 1 else 'it'} "
                f"to a {key.upper()}",
            )


def _check_dead_master(source: str, node: NodeConfig, rig: RigSettings) -> None:
    dead = node.dead_master
    if dead is None:
        return
    where = f"$.nodes.{node.name}.dead_master"
    if rig.master_heartbeat_ms == 0:
        _fail(
            source,
            where,
            "the master sends no heartbeat (rig.master_heartbeat_ms is 0), so the node would "
            "take it for dead at once; give the master a heartbeat period",
        )
    if dead.consumer_ms <= rig.master_heartbeat_ms:
        _fail(
            source,
            f"{where}.consumer_ms",
            f"must exceed rig.master_heartbeat_ms ({rig.master_heartbeat_ms}), got "
            f"{dead.consumer_ms}; use about 3x the master's period",
        )
    if dead.abort_connection is not None and node.role != "drive":
        _fail(
            source,
            f"{where}.abort_connection",
            "0x6007 (abort connection option code) is a CiA 402 drive object; remove the key",
        )


# -- checks against the EDS ---------------------------------------------------------------


Layouts = dict[str, tuple[tuple[PdoLayout, ...], tuple[PdoLayout, ...]]]


def check_against_eds(rig: RigConfig, edses: Mapping[str, Eds]) -> Layouts:
    """Every node's configuration against its EDS, the COB-IDs, and the bus load.

    Args:
        rig: the rig (built from the file, node layout already checked).
        edses: each node's EDS, by node name.

    Returns:
        Each node's ``(rpdo_layouts, tpdo_layouts)``, by node name.

    Raises:
        ConfigError: a node's EDS cannot carry its configuration, or a bus is
            over its ceiling (:class:`~visurf.errors.BusLoadError`).
    """
    source = rig.source
    layouts: Layouts = {}
    for node in rig.nodes:
        eds = edses[node.name]
        _check_objects(source, node, eds, rig.mode)
        if node.role == "drive":
            _check_mode(source, node, eds, rig)
        layouts[node.name] = (
            pdo_layouts(eds, node, True, source),
            pdo_layouts(eds, node, False, source),
        )
        _check_node_objects(source, node, eds)
        for entry in node.sdo:
            reason = sdo_problem(eds, entry.index, entry.subindex, entry.value)
            if reason:
                _fail(source, entry.path, f"{eds.name}: {reason}")
    _check_cob_ids(rig)
    check_bus_load(rig, layouts)
    return layouts


def required_objects(role: str, mode: str) -> tuple[tuple[int, int, str], ...]:
    """``(index, subindex, why)`` of every object the EDS of a node in ``role`` must
    define (also what ``visurf can eds check`` lists)."""
    common = (
        (_od.DEVICE_TYPE, 0, "every node reports its device type"),
        (_od.PRODUCER_HEARTBEAT_TIME, 0, "the master watches every node's heartbeat"),
    )
    if role != "drive":
        return common
    target = _od.TARGET_VELOCITY if mode == "csv" else _od.TARGET_POSITION
    return (
        *common,
        (_od.CONTROLWORD, 0, "a CiA 402 drive takes its controlword"),
        (_od.STATUSWORD, 0, "a CiA 402 drive reports its statusword"),
        (_od.MODES_OF_OPERATION, 0, "the master sets the mode of operation"),
        (_od.MODES_OF_OPERATION_DISPLAY, 0, "the master waits for the drive to show the mode"),
        (_od.POSITION_ACTUAL_VALUE, 0, "the haptic loop reads every joint's position"),
        (target, 0, f"mode {mode} commands it every cycle"),
    )


def missing_object(eds: Eds, node: NodeConfig, mode: str) -> str:
    """Why the EDS cannot serve ``node`` (its first missing object), or ""."""
    for index, sub, why in required_objects(node.role, mode):
        if eds.variable(index, sub) is None:
            label = _od.object_label(index, sub)
            device_type = eds.default(_od.DEVICE_TYPE, 0)
            profile = (
                f"; its device type 0x{device_type:08X} is profile {device_type & 0xFFFF}"
                if device_type is not None and node.role == "drive" and device_type & 0xFFFF != 402
                else ""
            )
            return (
                f"has no object 0x{index:04X}:{sub:02X} ({label}), but {why}{profile}; "
                f"use the EDS of a device that can be the rig's {node.role}"
            )
    return ""


def _check_objects(source: str, node: NodeConfig, eds: Eds, mode: str) -> None:
    reason = missing_object(eds, node, mode)
    if reason:
        _fail(source, f"$.nodes.{node.name}.eds", f"{eds.name} {reason}")


def mode_problem(eds: Eds, mode: str) -> str:
    """Why the EDS's supported modes (0x6502) exclude ``mode``, or "" (also when it has none)."""
    supported = eds.default(_od.SUPPORTED_DRIVE_MODES, 0)
    if supported is None:
        return ""
    number = _od.MODES[mode]
    if _od.supports_mode(supported, number):
        return ""
    return (
        f"0x6502 (supported drive modes) = 0x{supported:08X} lists "
        f"{_od.describe_modes(supported)}, not {_od.MODE_NAMES[number]}"
    )


def _check_mode(source: str, node: NodeConfig, eds: Eds, rig: RigConfig) -> None:
    reason = mode_problem(eds, rig.mode)
    if not reason:
        return
    if rig.force_mode:
        logger.warning(
            "%s: $.nodes.%s.eds: %s: %s; rig.force_mode is set, so the master will try it "
            "and the drive decides (0x6061)",
            source,
            node.name,
            eds.name,
            reason,
        )
        return
    _fail(
        source,
        f"$.nodes.{node.name}.eds",
        f"{eds.name}: {reason}; use a mode it lists (rig.mode), or set rig.force_mode: true "
        "when the device's firmware does more than its EDS says",
    )


def _check_node_objects(source: str, node: NodeConfig, eds: Eds) -> None:
    where = f"$.nodes.{node.name}"
    dead = node.dead_master
    if dead is not None:
        needs = [(_od.CONSUMER_HEARTBEAT_TIME, 1, "consumer heartbeat time", "")]
        if dead.abort_connection is not None:
            needs.append(
                (
                    _od.ABORT_CONNECTION_OPTION_CODE,
                    0,
                    "abort connection option code",
                    "abort_connection",
                )
            )
        if dead.communication_error is not None:
            needs.append((_od.ERROR_BEHAVIOUR, 1, "error behaviour", "communication_error"))
        for index, sub, what, key in needs:
            var = eds.variable(index, sub)
            if var is None or not var.writable:
                problem = "has no" if var is None else "cannot write (read-only)"
                _fail(
                    source,
                    f"{where}.dead_master{'.' + key if key else ''}",
                    f"{eds.name} {problem} object 0x{index:04X}:{sub:02X} ({what}): the device "
                    "cannot be told how to treat a dead master this way; remove "
                    f"{'the key' if key else 'dead_master (and know that a dead master leaves it running)'}",
                )
    if node.quick_stop_option is not None:
        reason = sdo_problem(eds, _od.QUICK_STOP_OPTION_CODE, 0, node.quick_stop_option)
        if reason:
            _fail(source, f"{where}.quick_stop_option", f"{eds.name}: {reason}")
    for entry in node.sdo:
        owner = _MASTER_OWNED.get(entry.index)
        pdo_object = 0x1400 <= entry.index <= 0x1BFF
        if owner is not None or pdo_object:
            what = owner or "the node's rpdo / tpdo lists"
            _fail(
                source,
                entry.path,
                f"0x{entry.index:04X} is set by the master from {what}; set it there",
            )


def sdo_problem(eds: Eds, index: int, subindex: int, value: object) -> str:
    """Why ``value`` cannot be written to ``index:subindex`` of the device, or ""."""
    label = f"object 0x{index:04X}:{subindex:02X}"
    var = eds.variable(index, subindex)
    if var is None:
        return f"{label} is not in the EDS"
    label = f"{label} ({var.name})"
    if not var.writable:
        return f"{label} is read-only ({var.access_type}); nothing can write it"
    kind = type_name(var.data_type)
    if var.data_type == dt.VISIBLE_STRING:
        return "" if isinstance(value, str) else f"{label} is a {kind}; give a string"
    bounds = value_range(var.data_type)
    if bounds is None:
        return f"{label} is a {kind}; the sdo list writes numbers and strings only"
    if isinstance(value, bool) or not isinstance(value, int | float):
        return f"{label} is a {kind}; got {_schema.show(value)}"
    if var.data_type not in (dt.REAL32, dt.REAL64) and not isinstance(value, int):
        return f"{label} is a {kind} (an integer); got {value!r}"
    if isinstance(value, float) and not math.isfinite(value):
        return f"{label}: {value!r} is not a finite number"
    low, high = bounds
    if var.min is not None:
        low = max(low, var.min)
    if var.max is not None:
        high = min(high, var.max)
    if not low <= value <= high:
        return f"{label} takes {kind} values in [{_num(low)}, {_num(high)}]; got {value!r}"
    return ""


def _num(value: float) -> str:
    return str(int(value)) if float(value).is_integer() else repr(value)


# -- COB-IDs ------------------------------------------------------------------------------


def cob_id_problem(cob_id: int) -> str:
    """Why ``cob_id`` cannot be a PDO's (CiA 301's restricted and predefined ids), or ""."""
    if cob_id == _od.SYNC_ID:
        return "is the SYNC COB-ID (0x080)"
    if 0x081 <= cob_id <= 0x0FF:
        return f"is node {cob_id - 0x080}'s EMCY COB-ID (0x080 + node id)"
    if cob_id == 0x100:
        return "is the TIME COB-ID (0x100)"
    if 0x581 <= cob_id <= 0x5FF:
        return f"is node {cob_id - 0x580}'s SDO response COB-ID (0x580 + node id)"
    if 0x601 <= cob_id <= 0x67F:
        return f"is node {cob_id - 0x600}'s SDO request COB-ID (0x600 + node id)"
    if 0x701 <= cob_id <= 0x77F:
        return f"is node {cob_id - 0x700}'s heartbeat COB-ID (0x700 + node id)"
    for low, high in ((0x000, 0x07F), (0x101, 0x180), (0x6E0, 0x6FF), (0x780, 0x7FF)):
        if low <= cob_id <= high:
            return f"is in 0x{low:03X}..0x{high:03X}, which CiA 301 reserves"
    return ""


def _check_cob_ids(rig: RigConfig) -> None:
    used: dict[tuple[str, int], str] = {}
    for node in rig.nodes:
        for kind, pdos in (("RPDO", node.rpdos), ("TPDO", node.tpdos)):
            for pdo in pdos:
                reason = cob_id_problem(pdo.cob_id)
                if reason:
                    _fail(
                        rig.source,
                        pdo.path,
                        f"cob_id 0x{pdo.cob_id:03X} {reason}; a PDO needs an id of its own "
                        "(0x181..0x580 or 0x680..0x6DF)",
                    )
                key = (node.bus, pdo.cob_id)
                if key in used:
                    _fail(
                        rig.source,
                        pdo.path,
                        f"cob_id 0x{pdo.cob_id:03X} is already used by {used[key]} on bus "
                        f"{node.bus}; every PDO on a bus needs its own COB-ID",
                    )
                used[key] = f"{node.name} {kind}{pdo.number}"


def wrench_types(node: NodeConfig, eds: Eds) -> tuple[str, ...]:
    """The data type names of the sensor's six wrench objects (for messages and tools)."""
    out = []
    for axis in node.wrench:
        var = eds.variable(*axis.object)
        out.append(type_name(var.data_type) if var is not None else "missing")
    return tuple(out)
