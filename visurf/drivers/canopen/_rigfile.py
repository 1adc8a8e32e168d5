"""Reading the rig file: buses, nodes, PDO mapping, scaling and limits of the haptic rig.

The layout is modelled on ros2_canopen's ``bus.yml``: a ``rig`` section with the
master's settings, ``buses`` by name, ``defaults`` per node role merged into every
node of that role, and ``nodes`` by name. See ``configs/rig.yaml`` for a fully
commented example.

The schema is msgspec Structs: the tables kept as they are
(:class:`~visurf.drivers.canopen.RigSettings`, a node's
:class:`~visurf.drivers.canopen.JointConfig`, :class:`~visurf.drivers.canopen.SimConfig`)
and the file's own below (a bus, a node by role, a PDO). Buses and nodes are
converted one by one, so a mistake is named by the node's name: every
problem is one :class:`~visurf.errors.ConfigError` line naming the file, the
key's JSON path and what to write instead::

    rig.yaml: $.nodes.axis_x.node_id: expected an integer in [1, 127], got 0
"""

from __future__ import annotations

import logging
import os
from collections.abc import Mapping
from typing import Annotated, Any, Literal, NoReturn

import msgspec
from msgspec import Meta

from visurf import _schema
from visurf._load import RIG, load_data
from visurf.errors import ConfigError

from . import _od
from ._rigmodel import (
    BusConfig,
    JointConfig,
    NodeConfig,
    PdoConfig,
    RigConfig,
    RigSettings,
    SimConfig,
)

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
#: The most PDOs of one direction a node takes (CiA 301 predefined: 4).
MAX_PDOS = 4


class _Table(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """A table of the rig file: unknown keys are refused."""


class _BusFile(_Table, frozen=True, kw_only=True):
    """A bus: its python-can interface and channel, and its bit rate."""

    channel: str | int
    interface: str = "virtual"
    bitrate: Annotated[int, Meta(ge=10_000, le=1_000_000)] = 1_000_000


class _PdoTable(_Table, frozen=True, kw_only=True):
    """A PDO given with its COB-ID: ``{objects: [...], cob_id: 0x...}``."""

    objects: tuple[str, ...]
    cob_id: int | None = None


#: A PDO: the list of mapped object names, or a table with its COB-ID.
_Pdo = tuple[str, ...] | _PdoTable


class _NodeFile(_Table, frozen=True, kw_only=True, tag_field="role"):
    """What every node has: its bus, id, EDS file and PDOs."""

    bus: str
    node_id: Annotated[int, Meta(ge=1, le=127)]
    eds: str
    rpdo: tuple[_Pdo, ...] = ()
    tpdo: tuple[_Pdo, ...] = ()


class _DriveFile(_NodeFile, frozen=True, kw_only=True, tag="drive"):
    """``role: drive``: a CiA 402 drive moving one joint."""

    joint: JointConfig


class _SensorFile(_NodeFile, frozen=True, kw_only=True, tag="ft_sensor"):
    """``role: ft_sensor``: the force/torque sensor, with its scaling and frame."""

    force_n_per_count: Annotated[float, Meta(ge=1e-9, le=1e3)]
    torque_nm_per_count: Annotated[float, Meta(ge=1e-9, le=1e3)]
    frame: Literal["tool", "world"] = "tool"


_NodeSpec = _DriveFile | _SensorFile


class _Defaults(_Table, frozen=True, kw_only=True):
    """``defaults``: keys merged into every node of a role (the node's own win)."""

    drive: dict[str, Any] = msgspec.field(default_factory=dict)
    ft_sensor: dict[str, Any] = msgspec.field(default_factory=dict)


class _RigFile(_Table, frozen=True, kw_only=True):
    """The whole file. ``buses`` and ``nodes`` are converted entry by entry."""

    rig: RigSettings
    buses: dict[str, Any]
    nodes: dict[str, Any]
    defaults: _Defaults = _Defaults()
    sim: SimConfig = SimConfig()
    haptics: Any = None  # the haptic loop's section, read by visurf.drivers.haptics


def _fail(source: str, path: str, reason: str) -> NoReturn:
    _schema.fail(ConfigError, source, path, reason)


def load_rig(path: str | os.PathLike[str]) -> RigConfig:
    """Read and validate a rig file.

    Args:
        path: the YAML rig file; EDS paths in it are relative to its folder.

    Raises:
        ConfigError: the file is missing, is not YAML, or breaks a rule.
    """
    path = os.fspath(path)
    data = load_data(path, RIG, ConfigError, syntax="yaml")
    return parse_rig(data, source=path, base_dir=os.path.dirname(os.path.abspath(path)))


def parse_rig(data: Any, *, source: str = "<rig>", base_dir: str = ".") -> RigConfig:
    """Validate a rig already parsed from YAML (see :func:`load_rig`).

    Raises:
        ConfigError: a rule is broken; one line names the key's path and the fix.
    """
    top: _RigFile = _schema.convert(data, _RigFile, source=source, error=ConfigError)
    settings = top.rig
    if settings.heartbeat_consumer_ms <= settings.heartbeat_producer_ms:
        _fail(
            source,
            "$.rig.heartbeat_consumer_ms",
            f"must exceed rig.heartbeat_producer_ms ({settings.heartbeat_producer_ms}), got "
            f"{settings.heartbeat_consumer_ms}; use about 3x the producer",
        )
    buses = tuple(_bus(source, str(name), raw) for name, raw in top.buses.items())
    if not buses:
        _fail(source, "$.buses", "declare at least one bus")
    role_defaults = {"drive": top.defaults.drive, "ft_sensor": top.defaults.ft_sensor}
    nodes = []
    for name, raw in top.nodes.items():
        where = f"$.nodes.{name}"
        if isinstance(raw, Mapping) and isinstance(raw.get("role"), str):
            raw = {**role_defaults.get(raw["role"], {}), **raw}
        node: _NodeSpec = _schema.convert(
            raw, _NodeSpec, source=source, path=where, error=ConfigError
        )
        nodes.append(_node(source, where, str(name), node, base_dir))
    ordered = _check_nodes(source, nodes, buses, settings.mode)
    return RigConfig(
        **msgspec.structs.asdict(settings),
        source=source,
        buses=buses,
        nodes=ordered,
        sim=top.sim,
    )


def _bus(source: str, name: str, raw: Any) -> BusConfig:
    bus: _BusFile = _schema.convert(
        raw, _BusFile, source=source, path=f"$.buses.{name}", error=ConfigError
    )
    return BusConfig(
        name=name, interface=bus.interface, channel=str(bus.channel), bitrate=bus.bitrate
    )


def _pdos(
    source: str, where: str, entries: tuple[_Pdo, ...], node_id: int, base_cob: int
) -> tuple[PdoConfig, ...]:
    if len(entries) > MAX_PDOS:
        _fail(source, where, f"at most {MAX_PDOS} PDOs are supported (got {len(entries)})")
    pdos = []
    for i, entry in enumerate(entries):
        at = f"{where}[{i}]"
        names, cob_id = (
            (entry.objects, entry.cob_id) if isinstance(entry, _PdoTable) else (entry, None)
        )
        if cob_id is None:
            cob_id = base_cob + 0x100 * i + node_id
        if not names:
            _fail(source, at, "must be a non-empty list of object names")
        objects = tuple(_object(source, at, obj) for obj in names)
        if not 0x181 <= cob_id <= 0x57F:
            _fail(source, at, f"cob_id 0x{cob_id:X} is outside the PDO range 0x181..0x57F")
        pdos.append(PdoConfig(number=i + 1, cob_id=cob_id, objects=objects))
    return tuple(pdos)


def _object(source: str, where: str, obj: str) -> tuple[int, int]:
    if obj in _od.OBJECT_NAMES:
        return _od.OBJECT_NAMES[obj]
    if obj.lower().startswith("0x"):
        index_text, _, sub_text = obj.partition(":")
        try:
            return int(index_text, 16), int(sub_text or "0", 16)
        except ValueError:
            pass
    _fail(
        source,
        where,
        f"unknown object {obj!r}; use one of {', '.join(_od.OBJECT_NAMES)} or '0xIIII:SS'",
    )


def _node(source: str, where: str, name: str, node: _NodeSpec, base_dir: str) -> NodeConfig:
    eds = node.eds
    eds_path = eds if os.path.isabs(eds) else os.path.normpath(os.path.join(base_dir, eds))
    sensor = node if isinstance(node, _SensorFile) else None
    return NodeConfig(
        name=name,
        role="drive" if isinstance(node, _DriveFile) else "ft_sensor",
        bus=node.bus,
        node_id=node.node_id,
        eds_path=eds_path,
        rpdos=_pdos(source, f"{where}.rpdo", node.rpdo, node.node_id, 0x200),
        tpdos=_pdos(source, f"{where}.tpdo", node.tpdo, node.node_id, 0x180),
        joint=node.joint if isinstance(node, _DriveFile) else None,
        force_n_per_count=sensor.force_n_per_count if sensor else 0.0,
        torque_nm_per_count=sensor.torque_nm_per_count if sensor else 0.0,
        sensor_frame=sensor.frame if sensor else "tool",
    )


def _check_nodes(
    source: str, nodes: list[NodeConfig], buses: tuple[BusConfig, ...], mode: str
) -> tuple[NodeConfig, ...]:
    bus_names = {b.name for b in buses}
    seen: dict[tuple[str, int], str] = {}
    for node in nodes:
        if node.bus not in bus_names:
            raise ConfigError(
                f"{source}: $.nodes.{node.name}.bus: no bus named {node.bus!r} "
                f"(buses: {', '.join(sorted(bus_names))})"
            )
        key = (node.bus, node.node_id)
        if key in seen:
            raise ConfigError(
                f"{source}: $.nodes.{node.name}.node_id: {node.node_id} is already used by "
                f"{seen[key]} on bus {node.bus}; give every node on a bus its own id"
            )
        seen[key] = node.name
        _check_pdo_contents(source, node, mode)
    drives: dict[tuple[str, str], NodeConfig] = {}
    for node in nodes:
        if node.joint is not None:
            key2 = (node.joint.kind, node.joint.axis)
            if key2 in drives:
                raise ConfigError(
                    f"{source}: $.nodes.{node.name}.joint: {key2[0]} {key2[1]} is already "
                    f"driven by {drives[key2].name}"
                )
            drives[key2] = node
    missing = [f"{k} {a}" for k, a in JOINT_ORDER if (k, a) not in drives]
    if missing:
        raise ConfigError(
            f"{source}: $.nodes: the rig needs six drives (linear x, y, z and rotary x, y, z); "
            f"missing: {', '.join(missing)}"
        )
    sensors = [n for n in nodes if n.role == "ft_sensor"]
    if len(sensors) != 1:
        raise ConfigError(
            f"{source}: $.nodes: the rig needs exactly one ft_sensor node (got {len(sensors)})"
        )
    return (*(drives[k] for k in JOINT_ORDER), sensors[0])


def _check_pdo_contents(source: str, node: NodeConfig, mode: str) -> None:
    mapped_rx = {obj for pdo in node.rpdos for obj in pdo.objects}
    mapped_tx = {obj for pdo in node.tpdos for obj in pdo.objects}
    if node.role == "drive":
        target = _od.OBJECT_NAMES["target_velocity" if mode == "csv" else "target_position"]
        needed_rx = {_od.OBJECT_NAMES["controlword"], target}
        needed_tx = {_od.OBJECT_NAMES["statusword"], _od.OBJECT_NAMES["position_actual_value"]}
    else:
        if node.rpdos:
            raise ConfigError(
                f"{source}: $.nodes.{node.name}.rpdo: a sensor has no write path; remove its RPDOs"
            )
        needed_rx = set()
        needed_tx = set(_od.WRENCH_OBJECTS)
    for needed, mapped, key in ((needed_rx, mapped_rx, "rpdo"), (needed_tx, mapped_tx, "tpdo")):
        missing = sorted(needed - mapped)
        if missing:
            labels = ", ".join(_od.object_label(*obj) for obj in missing)
            raise ConfigError(
                f"{source}: $.nodes.{node.name}.{key}: mode {mode} needs {labels} mapped; "
                f"add {'them' if len(missing) > 1 else 'it'} to a {key.upper()}"
            )
