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

from . import _od, _rigcheck
from ._eds import Eds, EdsFiles
from ._mapping import comm_index, existing_objects
from ._network import check_interface
from ._rigmodel import (
    FORCE_UNITS,
    TORQUE_UNITS,
    BusConfig,
    DeadMaster,
    EmcyPolicy,
    EmcyRule,
    Identity,
    JointConfig,
    NodeConfig,
    PdoConfig,
    RigConfig,
    RigSettings,
    SdoWrite,
    SimConfig,
    WrenchAxis,
)

logger = logging.getLogger(__name__)

#: The most PDOs of one direction a node has (CiA 301: 0x1400..0x15FF, 0x1800..0x19FF).
MAX_PDO_NUMBER = 512
#: The wrench axes of the ``wrench`` table, in (Fx, Fy, Fz, Tx, Ty, Tz) order.
WRENCH_AXES = ("force_x", "force_y", "force_z", "torque_x", "torque_y", "torque_z")
#: EMCY reactions a rig file may give.
EMCY_REACTIONS = ("quick_stop", "warn")

_Index = Annotated[int, Meta(ge=0, le=0xFFFF)]
_Sub = Annotated[int, Meta(ge=0, le=0xFF)]
_Seconds = Annotated[float, Meta(ge=0.005, le=60.0)]


class _Table(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """A table of the rig file: unknown keys are refused."""


class _BusFile(_Table, frozen=True, kw_only=True):
    """A bus: its python-can interface and channel, and its bit rate."""

    channel: str | int
    interface: str = "virtual"
    bitrate: Annotated[int, Meta(ge=10_000, le=1_000_000)] = 1_000_000


class _PdoTable(_Table, frozen=True, kw_only=True):
    """A PDO given as a table: ``{objects: [...], cob_id: 0x..., number: 4}``.

    With ``use_existing_mapping`` the objects may be left out: the device's own are used.
    """

    objects: tuple[str, ...] | None = None
    cob_id: Annotated[int, Meta(ge=1, le=0x7FF)] | None = None
    number: Annotated[int, Meta(ge=1, le=MAX_PDO_NUMBER)] | None = None


#: A PDO: the list of mapped object names, a table, or (existing mapping) its number.
_Pdo = tuple[str, ...] | _PdoTable | Annotated[int, Meta(ge=1, le=MAX_PDO_NUMBER)]


class _SdoFile(_Table, frozen=True, kw_only=True):
    """An entry of a node's ``sdo`` list (ros2_canopen's bus.yml has the same)."""

    index: _Index
    subindex: _Sub = 0
    value: int | float | str


class _IdentityFile(_Table, frozen=True, kw_only=True):
    """``identity``: what 0x1018 must hold (a key left out is not checked, or is the EDS's)."""

    vendor_id: Annotated[int, Meta(ge=0, le=0xFFFF_FFFF)] | None = None
    product_code: Annotated[int, Meta(ge=0, le=0xFFFF_FFFF)] | None = None
    revision_number: Annotated[int, Meta(ge=0, le=0xFFFF_FFFF)] | None = None
    serial_number: Annotated[int, Meta(ge=0, le=0xFFFF_FFFF)] | None = None


class _DeadMasterFile(_Table, frozen=True, kw_only=True):
    """``dead_master``: the node's heartbeat consumer of the master (0x1016) and reactions."""

    consumer_ms: Annotated[int, Meta(ge=1, le=65535)]
    abort_connection: Literal["none", "fault", "disable_voltage", "quick_stop"] | None = None
    communication_error: Literal["pre_operational", "no_change", "stopped"] | None = (
        "pre_operational"
    )


class _AxisFile(_Table, frozen=True, kw_only=True):
    """One axis of ``wrench``: the object, and value x scale = unit."""

    object: str
    scale: Annotated[float, Meta(ge=-1e9, le=1e9)] = 1.0
    unit: str | None = None


class _WrenchFile(_Table, frozen=True, kw_only=True):
    """``wrench``: the six axes of the force/torque sensor."""

    force_x: _AxisFile
    force_y: _AxisFile
    force_z: _AxisFile
    torque_x: _AxisFile
    torque_y: _AxisFile
    torque_z: _AxisFile


class _NodeFile(_Table, frozen=True, kw_only=True, tag_field="role"):
    """What every node has: its bus, id, EDS file, PDOs and boot settings."""

    bus: str
    node_id: Annotated[int, Meta(ge=1, le=127)]
    eds: str
    rpdo: tuple[_Pdo, ...] = ()
    tpdo: tuple[_Pdo, ...] = ()
    use_existing_mapping: bool = False
    mandatory: bool = True
    boot_timeout_s: _Seconds | None = None
    sdo_timeout_s: _Seconds | None = None
    sdo_retries: Annotated[int, Meta(ge=0, le=10)] | None = None
    identity: _IdentityFile = _IdentityFile()
    dead_master: _DeadMasterFile | None = None
    sdo: tuple[_SdoFile, ...] = ()
    emcy_reaction: dict[str, str] = msgspec.field(default_factory=dict)


class _DriveFile(_NodeFile, frozen=True, kw_only=True, tag="drive"):
    """``role: drive``: a CiA 402 drive moving one joint."""

    joint: JointConfig
    quick_stop_option: Annotated[int, Meta(ge=-32768, le=8)] | None = None


class _SensorFile(_NodeFile, frozen=True, kw_only=True, tag="ft_sensor"):
    """``role: ft_sensor``: the force/torque sensor, with its wrench mapping and frame."""

    wrench: _WrenchFile
    frame: Literal["tool", "world"] = "tool"


class _AuxFile(_NodeFile, frozen=True, kw_only=True, tag="aux"):
    """``role: aux``: a node the master boots, configures and watches, without PDOs."""


_NodeSpec = _DriveFile | _SensorFile | _AuxFile


class _Defaults(_Table, frozen=True, kw_only=True):
    """``defaults``: keys merged into every node of a role (the node's own win)."""

    drive: dict[str, Any] = msgspec.field(default_factory=dict)
    ft_sensor: dict[str, Any] = msgspec.field(default_factory=dict)
    aux: dict[str, Any] = msgspec.field(default_factory=dict)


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
    """Read and validate a rig file, with every node's EDS.

    Everything that can be checked without the bus is checked here, before
    any node starts: the schema, the node layout, every EDS (it exists and
    is well formed, has what the node's role needs, supports the mode), the
    PDO mapping against it (objects, access, sizes, capacity), the COB-IDs
    (no collision, none predefined), the ``sdo`` lists (object, access, type,
    range) and the bus load.

    Args:
        path: the YAML rig file; EDS paths in it are relative to its folder.

    Raises:
        ConfigError: the file is missing, is not YAML, or breaks a rule (a
            :class:`~visurf.errors.BusLoadError` for a bus over its ceiling).
    """
    path = os.fspath(path)
    data = load_data(path, RIG, ConfigError, syntax="yaml")
    return parse_rig(data, source=path, base_dir=os.path.dirname(os.path.abspath(path)))


def parse_rig(data: Any, *, source: str = "<rig>", base_dir: str = ".") -> RigConfig:
    """Validate a rig already parsed from YAML (see :func:`load_rig`).

    Raises:
        ConfigError: a rule is broken; one line names the file, the key's path and the fix.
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
    role_defaults = {
        "drive": top.defaults.drive,
        "ft_sensor": top.defaults.ft_sensor,
        "aux": top.defaults.aux,
    }
    files = EdsFiles()
    nodes = []
    edses: dict[str, Eds] = {}
    for name, raw in top.nodes.items():
        where = f"$.nodes.{name}"
        if isinstance(raw, Mapping) and isinstance(raw.get("role"), str):
            raw = {**role_defaults.get(raw["role"], {}), **raw}
        if isinstance(raw, Mapping) and isinstance(raw.get("emcy_reaction"), Mapping):
            # YAML reads an unquoted 0x4210 key as the integer 16912
            raw = {**raw, "emcy_reaction": {str(k): v for k, v in raw["emcy_reaction"].items()}}
        node: _NodeSpec = _schema.convert(
            raw, _NodeSpec, source=source, path=where, error=ConfigError
        )
        eds_path = node.eds if os.path.isabs(node.eds) else os.path.join(base_dir, node.eds)
        eds_path = os.path.normpath(eds_path)
        try:
            eds = files.get(eds_path, node.node_id)
        except ConfigError as err:
            _fail(source, f"{where}.eds", str(err))
        edses[str(name)] = eds
        nodes.append(_node(source, where, str(name), node, eds, settings))
    ordered = _rigcheck.check_layout(source, nodes, buses, settings)
    rig = RigConfig(
        **msgspec.structs.asdict(settings),
        source=source,
        buses=buses,
        nodes=ordered,
        sim=top.sim,
    )
    _rigcheck.check_against_eds(rig, edses)
    return rig


def _bus(source: str, name: str, raw: Any) -> BusConfig:
    bus: _BusFile = _schema.convert(
        raw, _BusFile, source=source, path=f"$.buses.{name}", error=ConfigError
    )
    check_interface(bus.interface, f"{source}: $.buses.{name}.interface")
    return BusConfig(
        name=name, interface=bus.interface, channel=str(bus.channel), bitrate=bus.bitrate
    )


def _pdos(
    source: str,
    where: str,
    node: _NodeSpec,
    eds: Eds,
    receive: bool,
) -> tuple[PdoConfig, ...]:
    entries = node.rpdo if receive else node.tpdo
    kind = "rpdo" if receive else "tpdo"
    pdos: list[PdoConfig] = []
    used: dict[int, str] = {}
    for i, entry in enumerate(entries):
        at = f"{where}.{kind}[{i}]"
        names: tuple[str, ...] | None
        cob_id: int | None
        given: int | None
        if isinstance(entry, int):
            names, cob_id, given = None, None, entry
        elif isinstance(entry, _PdoTable):
            names, cob_id, given = entry.objects, entry.cob_id, entry.number
        else:
            names, cob_id, given = entry, None, None
        number = given or i + 1
        if number in used:
            _fail(source, at, f"{kind.upper()}{number} is already configured at {used[number]}")
        used[number] = at
        existing = names is None
        if existing and not node.use_existing_mapping:
            _fail(
                source,
                at,
                f"give the objects {kind.upper()}{number} maps, or set use_existing_mapping: "
                "true to use the device's own mapping",
            )
        if names is not None and not names:
            _fail(source, at, "must be a non-empty list of object names")
        if existing:
            objects = tuple(
                (index, sub) for index, sub, _bits in existing_objects(eds, receive, number)
            )
            if not objects:
                _fail(
                    source,
                    at,
                    f"{eds.name}: {kind.upper()}{number} has no mapping in the EDS to use as it "
                    "is; list its objects",
                )
        else:
            objects = tuple(_object(source, at, obj) for obj in names or ())
        pdos.append(
            PdoConfig(
                number=number,
                cob_id=cob_id
                if cob_id is not None
                else _default_cob(source, at, eds, receive, number, node.node_id),
                objects=objects,
                existing=existing,
                path=at,
            )
        )
    if node.use_existing_mapping and not entries:
        for number in range(1, MAX_PDO_NUMBER + 1):
            if comm_index(receive, number) not in eds.od:
                continue
            cob = eds.default(comm_index(receive, number), 1)
            found = existing_objects(eds, receive, number)
            if cob is None or cob & _od.COB_ID_INVALID or not found:
                continue
            pdos.append(
                PdoConfig(
                    number=number,
                    cob_id=cob & 0x7FF,
                    objects=tuple((index, sub) for index, sub, _bits in found),
                    existing=True,
                    path=f"{where}.use_existing_mapping",
                )
            )
    return tuple(pdos)


def _default_cob(source: str, at: str, eds: Eds, receive: bool, number: int, node_id: int) -> int:
    """CiA 301's predefined COB-ID for PDOs 1..4, else the EDS's default."""
    if number <= 4:
        return (0x200 if receive else 0x180) + 0x100 * (number - 1) + node_id
    cob = eds.default(comm_index(receive, number), 1)
    if cob is None:
        _fail(source, at, f"PDO number {number} has no predefined COB-ID; give its cob_id")
    return cob & 0x7FF


def _object(source: str, where: str, obj: str) -> tuple[int, int]:
    if obj in _od.OBJECT_NAMES:
        return _od.OBJECT_NAMES[obj]
    if obj.lower().startswith("0x"):
        index_text, _, sub_text = obj.partition(":")
        try:
            index, sub = int(index_text, 16), int(sub_text or "0", 16)
        except ValueError:
            pass
        else:
            if 0 <= index <= 0xFFFF and 0 <= sub <= 0xFF:
                return index, sub
    _fail(
        source,
        where,
        f"unknown object {obj!r}; use one of {', '.join(_od.OBJECT_NAMES)} or '0xIIII:SS'",
    )


def _emcy_policy(source: str, where: str, table: Mapping[str, str]) -> EmcyPolicy:
    default = "quick_stop"
    rules = []
    for key, reaction in table.items():
        if reaction not in EMCY_REACTIONS:
            _fail(
                source,
                f"{where}.emcy_reaction.{key}",
                f'expected "quick_stop" or "warn", got {_schema.show(reaction)}',
            )
        if key == "default":
            default = reaction
            continue
        low_text, _, high_text = key.partition("-")
        try:
            low = int(low_text.strip(), 0)
            high = int(high_text.strip(), 0) if high_text else low
        except ValueError:
            _fail(
                source,
                f"{where}.emcy_reaction",
                f"key {key!r} is not 'default', an EMCY code (0x4210) or a range (0x4000-0x4FFF)",
            )
        if not 0 <= low <= high <= 0xFFFF:
            _fail(
                source,
                f"{where}.emcy_reaction",
                f"range {key!r} must run upward within 0x0000-0xFFFF",
            )
        rules.append(EmcyRule(low, high, reaction))
    return EmcyPolicy(default, tuple(rules))


def _wrench(source: str, where: str, wrench: _WrenchFile) -> tuple[WrenchAxis, ...]:
    axes = []
    for name in WRENCH_AXES:
        axis: _AxisFile = getattr(wrench, name)
        at = f"{where}.wrench.{name}"
        units = FORCE_UNITS if name.startswith("force") else TORQUE_UNITS
        unit = axis.unit or next(iter(units))
        if unit not in units:
            _fail(
                source,
                f"{at}.unit",
                f"expected {' or '.join(repr(u) for u in units)}, got {unit!r}",
            )
        if abs(axis.scale) < 1e-15:
            _fail(source, f"{at}.scale", "must not be 0")
        axes.append(
            WrenchAxis(_object(source, f"{at}.object", axis.object), axis.scale * units[unit])
        )
    return tuple(axes)


def _node(
    source: str, where: str, name: str, node: _NodeSpec, eds: Eds, rig: RigSettings
) -> NodeConfig:
    drive = node if isinstance(node, _DriveFile) else None
    sensor = node if isinstance(node, _SensorFile) else None
    role = "drive" if drive else "ft_sensor" if sensor else "aux"
    dead = node.dead_master
    ident = node.identity
    return NodeConfig(
        name=name,
        role=role,
        bus=node.bus,
        node_id=node.node_id,
        eds_path=eds.path,
        rpdos=_pdos(source, where, node, eds, True),
        tpdos=_pdos(source, where, node, eds, False),
        joint=drive.joint if drive else None,
        wrench=_wrench(source, where, sensor.wrench) if sensor else (),
        sensor_frame=sensor.frame if sensor else "tool",
        mandatory=node.mandatory,
        boot_timeout_s=node.boot_timeout_s or rig.boot_timeout_s,
        sdo_timeout_s=node.sdo_timeout_s or rig.sdo_timeout_s,
        sdo_retries=rig.sdo_retries if node.sdo_retries is None else node.sdo_retries,
        identity=Identity(
            vendor_id=ident.vendor_id
            if ident.vendor_id is not None
            else eds.default(_od.IDENTITY, 1) or None,
            product_code=(
                ident.product_code
                if ident.product_code is not None
                else eds.default(_od.IDENTITY, 2) or None
            ),
            revision_number=ident.revision_number,
            serial_number=ident.serial_number,
        ),
        dead_master=(
            DeadMaster(dead.consumer_ms, dead.abort_connection, dead.communication_error)
            if dead
            else None
        ),
        quick_stop_option=drive.quick_stop_option if drive else None,
        sdo=tuple(
            SdoWrite(e.index, e.subindex, e.value, f"{where}.sdo[{i}]")
            for i, e in enumerate(node.sdo)
        ),
        emcy_reaction=_emcy_policy(source, where, node.emcy_reaction),
        use_existing_mapping=node.use_existing_mapping,
    )
