r"""The validated rig: buses, nodes, PDOs, joints and simulator parameters.

Built by :func:`~visurf.drivers.canopen.load_rig`; every value here has passed
validation, so the driver and the simulator use it without re-checking. The
tables a rig file holds as they are (the ``rig`` settings, a node's ``joint``,
``sim``) are frozen ``msgspec.Struct``\ s: their types and bounds are the file's
schema (see :mod:`visurf.drivers.canopen._rigfile`); the rest (buses and nodes
by name, PDOs with their COB-IDs) is built from the file by the parser.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Annotated, Any, Literal

import msgspec
from msgspec import Meta

from visurf.errors import ConfigError


def _within(low: float, high: float) -> Any:
    return Meta(ge=low, le=high)


class _Table(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """A table of the rig file: unknown keys are refused."""


@dataclass(frozen=True, slots=True)
class BusConfig:
    """One CAN bus.

    Attributes:
        name: the bus's name in the rig file.
        interface: python-can interface name (``virtual``, ``socketcan``, ...).
        channel: python-can channel (``vcan0``, ``can0``, a virtual channel name).
        bitrate: nominal bit rate, bit/s.
    """

    name: str
    interface: str
    channel: str
    bitrate: int


@dataclass(frozen=True, slots=True)
class PdoConfig:
    """One PDO as the master configures it.

    Attributes:
        number: PDO number, 1..512 (RPDO n uses 0x1400+n-1 / 0x1600+n-1).
        cob_id: the CAN identifier of the PDO (11-bit).
        objects: mapped objects, ``(index, subindex)`` in frame order.
        existing: the device's own mapping (``use_existing_mapping``): the master
            reads it back and checks it instead of writing it.
        path: where the PDO is in the rig file (``$.nodes.axis_x.rpdo[0]``), for messages.
    """

    number: int
    cob_id: int
    objects: tuple[tuple[int, int], ...]
    existing: bool = False
    path: str = ""


@dataclass(frozen=True, slots=True)
class SdoWrite:
    """One entry of a node's ``sdo`` list: written at boot, after the PDO mapping.

    Attributes:
        index: object index.
        subindex: object subindex.
        value: the value (an integer, a float for REAL32/64, a string for VISIBLE_STRING).
        path: where it is in the rig file, for messages.
    """

    index: int
    subindex: int
    value: int | float | str
    path: str = ""


@dataclass(frozen=True, slots=True)
class Identity:
    """What the master checks in a node's identity object (0x1018) at boot.

    ``None`` is not checked. Vendor and product default to the EDS's values;
    revision and serial are checked only when the rig file gives them (an EDS
    describes a product, not one unit or one firmware).
    """

    vendor_id: int | None = None
    product_code: int | None = None
    revision_number: int | None = None
    serial_number: int | None = None


#: CiA 402 abort connection option codes (0x6007) by rig-file name.
ABORT_CONNECTION_CODES = {"none": 0, "fault": 1, "disable_voltage": 2, "quick_stop": 3}
#: CiA 301 error behaviour on a communication error (0x1029:01) by rig-file name.
COMMUNICATION_ERROR_CODES = {"pre_operational": 0, "no_change": 1, "stopped": 2}


@dataclass(frozen=True, slots=True)
class DeadMaster:
    """How a node notices that the master died, and what it does then.

    Attributes:
        consumer_ms: the node's heartbeat consumer time for the master (0x1016), ms.
        abort_connection: CiA 402 reaction (0x6007): ``none``, ``fault``,
            ``disable_voltage``, ``quick_stop``; None leaves the device's setting.
        communication_error: NMT reaction (0x1029:01): ``pre_operational``,
            ``no_change``, ``stopped``; None leaves the device's setting.
    """

    consumer_ms: int
    abort_connection: str | None = None
    communication_error: str | None = "pre_operational"


@dataclass(frozen=True, slots=True)
class EmcyRule:
    """One rule of a node's ``emcy_reaction``: EMCY codes ``low..high`` -> ``reaction``."""

    low: int
    high: int
    reaction: str


@dataclass(frozen=True, slots=True)
class EmcyPolicy:
    """What an EMCY of a node does, by error code.

    Attributes:
        default: the reaction to codes no rule covers (``quick_stop`` or ``warn``).
        rules: ranges of codes with their own reaction; the narrowest range wins.
    """

    default: str = "quick_stop"
    rules: tuple[EmcyRule, ...] = ()

    def reaction(self, code: int) -> str:
        """``quick_stop`` or ``warn`` for EMCY error ``code``."""
        chosen: EmcyRule | None = None
        for rule in self.rules:
            if rule.low <= code <= rule.high and (
                chosen is None or rule.high - rule.low < chosen.high - chosen.low
            ):
                chosen = rule
        return chosen.reaction if chosen is not None else self.default


#: SI factor of each unit a wrench axis may report in.
FORCE_UNITS = {"N": 1.0, "mN": 1e-3, "kN": 1e3}
TORQUE_UNITS = {"Nm": 1.0, "mNm": 1e-3, "Nmm": 1e-3}


@dataclass(frozen=True, slots=True)
class WrenchAxis:
    """Where one axis of the force/torque sensor's wrench is, and its scaling.

    Attributes:
        object: the mapped object ``(index, subindex)``; its data type is the EDS's.
        si_per_count: N (force) or N·m (torque) per unit of the object's value:
            the rig file's ``scale`` times its ``unit``'s SI factor.
    """

    object: tuple[int, int]
    si_per_count: float


class JointConfig(_Table, frozen=True, kw_only=True):
    """Scaling, direction and limits of one axis (a node's ``joint``). Units: m for linear, rad for rotary.

    Attributes:
        kind: ``"linear"`` or ``"rotary"``.
        axis: ``"x"``, ``"y"`` or ``"z"``: the world axis it moves along / about.
        direction: +1 or -1: sign from drive counts to the world axis.
        position_counts_per_unit: position counts per m (or rad).
        velocity_counts_per_unit_per_s: velocity counts per m/s (or rad/s).
        position_min: lower position limit, m (or rad).
        position_max: upper position limit, m (or rad).
        velocity_max: velocity limit, m/s (or rad/s).
        accel_max: acceleration limit, m/s² (or rad/s²).
    """

    kind: Literal["linear", "rotary"]
    axis: Literal["x", "y", "z"]
    direction: Literal[1, -1] = 1
    position_counts_per_unit: Annotated[float, _within(1e-6, 1e12)]
    velocity_counts_per_unit_per_s: Annotated[float, _within(1e-6, 1e12)]
    position_min: Annotated[float, _within(-1e6, 1e6)]
    position_max: Annotated[float, _within(-1e6, 1e6)]
    velocity_max: Annotated[float, _within(1e-9, 1e6)]
    accel_max: Annotated[float, _within(1e-9, 1e9)]

    def __post_init__(self) -> None:
        if self.position_min >= self.position_max:
            raise ValueError(
                f"position_min must be below position_max "
                f"({self.position_min} >= {self.position_max})"
            )
        if (
            self.kind == "rotary"
            and self.axis == "y"
            and max(abs(self.position_min), abs(self.position_max)) >= 1.5
        ):
            raise ValueError(
                "position_max: the rotary y axis must stay within ±1.5 rad "
                "(gimbal singularity at π/2)"
            )


@dataclass(frozen=True, slots=True)
class NodeConfig:
    """One CANopen node: a drive, the force/torque sensor, or an auxiliary node.

    Attributes:
        name: the node's name in the rig file.
        role: ``"drive"``, ``"ft_sensor"`` or ``"aux"`` (a node the master boots,
            configures and watches, without PDOs: an I/O module, a brake unit).
        bus: name of the bus it is on.
        node_id: CANopen node id, 1..127.
        eds_path: absolute path of its EDS file.
        rpdos: PDOs the node receives (master -> node).
        tpdos: PDOs the node sends on SYNC (node -> master).
        joint: axis configuration (drives only).
        wrench: the sensor's six axes (Fx, Fy, Fz, Tx, Ty, Tz; sensor only).
        sensor_frame: ``"tool"`` (rotates with the handle) or ``"world"``.
        mandatory: the rig cannot run without it; an optional node (aux only)
            may be absent at boot and may fall silent with a warning.
        boot_timeout_s: wait for its boot-up and NMT state changes, s.
        sdo_timeout_s: its SDO response timeout, s.
        sdo_retries: SDO retransmissions after a timeout.
        identity: what 0x1018 must hold.
        dead_master: its heartbeat consumer of the master and its reaction, or None.
        quick_stop_option: the quick stop option code written to 0x605A, or None.
        sdo: objects written at boot, in order, after the PDO mapping.
        emcy_reaction: what its EMCY frames do.
        use_existing_mapping: its PDOs are the device's own mappings, used as they are.
    """

    name: str
    role: str
    bus: str
    node_id: int
    eds_path: str
    rpdos: tuple[PdoConfig, ...]
    tpdos: tuple[PdoConfig, ...]
    joint: JointConfig | None = None
    wrench: tuple[WrenchAxis, ...] = ()
    sensor_frame: str = "tool"
    mandatory: bool = True
    boot_timeout_s: float = 2.0
    sdo_timeout_s: float = 0.3
    sdo_retries: int = 1
    identity: Identity = Identity()
    dead_master: DeadMaster | None = None
    quick_stop_option: int | None = None
    sdo: tuple[SdoWrite, ...] = ()
    emcy_reaction: EmcyPolicy = EmcyPolicy()
    use_existing_mapping: bool = False


class SimConfig(_Table, frozen=True, kw_only=True):
    """Parameters of the simulated rig (the ``sim`` table; ignored by the hardware backend).

    Attributes:
        seed: seed of the sensor-noise generator.
        objects: per node name, object values (``"0x6502": 0x3A5``, ``"0x1018:04": 17``)
            the simulated device holds instead of its EDS defaults: a device
            whose firmware does more (or other) than its EDS says.
        handle_mass_kg: moving mass of the handle on the linear axes, kg.
        handle_inertia_kg_m2: rotary inertia of the handle, kg·m².
        velocity_loop_gain_per_s: bandwidth of each drive's velocity loop, 1/s.
        force_noise_n: standard deviation of the force noise, N.
        torque_noise_nm: standard deviation of the torque noise, N·m.
    """

    seed: int = 1
    objects: dict[str, dict[str, int]] = msgspec.field(default_factory=dict)
    handle_mass_kg: Annotated[float, _within(1e-3, 1e3)] = 0.8
    handle_inertia_kg_m2: Annotated[float, _within(1e-7, 1e3)] = 0.002
    velocity_loop_gain_per_s: Annotated[float, _within(1.0, 1e5)] = 150.0
    force_noise_n: Annotated[float, _within(0.0, 1e3)] = 0.02
    torque_noise_nm: Annotated[float, _within(0.0, 1e3)] = 0.0005


class RigSettings(_Table, frozen=True, kw_only=True):
    """The master's settings: the ``rig`` table of a rig file (see :class:`RigConfig`)."""

    backend: str = "sim"
    cycle_hz: Annotated[float, _within(1.0, 10_000.0)] = 500.0
    mode: Literal["csv", "csp"] = "csv"
    force_mode: bool = False
    bus_load_ceiling: Annotated[float, _within(0.01, 1.0)] = 0.70
    bit_stuffing: Literal["none", "worst_case"] = "none"
    boot_timeout_s: Annotated[float, _within(0.01, 60.0)] = 2.0
    sdo_timeout_s: Annotated[float, _within(0.005, 10.0)] = 0.3
    sdo_retries: Annotated[int, _within(0, 10)] = 1
    state_timeout_s: Annotated[float, _within(0.01, 60.0)] = 0.5
    mode_timeout_s: Annotated[float, _within(0.01, 60.0)] = 0.5
    heartbeat_producer_ms: Annotated[int, _within(1, 65535)] = 100
    heartbeat_consumer_ms: Annotated[int, _within(1, 65535)] = 350
    master_node_id: Annotated[int, _within(1, 127)] = 127
    master_heartbeat_ms: Annotated[int, _within(0, 65535)] = 100
    pdo_miss_limit: Annotated[int, _within(1, 1_000_000)] = 50
    foreign_sync: Literal["warn", "quick_stop"] = "warn"
    realtime_priority: Literal["auto", "on", "off"] = "auto"


class RigConfig(RigSettings, frozen=True, kw_only=True):
    """A validated rig file. Build one with :func:`load_rig` or :func:`parse_rig`.

    Attributes:
        source: where it came from (file path), for messages.
        backend: device backend by name (``"sim"`` or ``"canopen"``).
        cycle_hz: SYNC / control cycle rate, Hz.
        mode: ``"csv"`` (cyclic synchronous velocity) or ``"csp"`` (position).
        force_mode: use ``mode`` on a drive whose supported modes (0x6502) do
            not list it, with a warning instead of a refusal (a firmware newer
            than its EDS); the drive still has the last word (0x6061).
        bus_load_ceiling: highest allowed bus load, fraction of the bit rate.
        bit_stuffing: ``"none"`` (nominal frame lengths) or ``"worst_case"``.
        boot_timeout_s: wait for a boot-up or NMT state change, s (a node's own
            ``boot_timeout_s`` overrides it).
        sdo_timeout_s: SDO response timeout, s (per node likewise).
        sdo_retries: SDO retransmissions after a timeout (per node likewise).
        state_timeout_s: CiA 402 transition timeout, s.
        mode_timeout_s: wait for 0x6061 to show the mode written to 0x6060, s.
        heartbeat_producer_ms: heartbeat period written to every node, ms.
        heartbeat_consumer_ms: a node silent this long is lost, ms.
        master_node_id: the master's own node id: its heartbeat is 0x700 + id.
        master_heartbeat_ms: the master's heartbeat period, ms (0: none); the
            drives' ``dead_master`` consumers watch it.
        pdo_miss_limit: consecutive cycles without a node's TPDO before it is a fault.
        foreign_sync: what SYNC frames this master did not send do: ``"warn"``
            (reported on the device status and logged) or ``"quick_stop"``.
        realtime_priority: SCHED_FIFO for the device's threads: ``"on"`` (refuse
            to run without it), ``"off"``, or ``"auto"`` (when the device runs in
            a process of its own, try it and say in one line when it is not
            permitted; beside form nodes, off: their CPU-bound work would run at
            real-time priority too).
        buses: the buses.
        nodes: every node; drives in kinematic order, then the sensor, then aux nodes.
        sim: simulated-rig parameters.
    """

    source: str = "<rig>"
    buses: tuple[BusConfig, ...] = ()
    nodes: tuple[NodeConfig, ...] = ()
    sim: SimConfig = SimConfig()

    @property
    def cycle_s(self) -> float:
        """The cycle period, seconds."""
        return 1.0 / self.cycle_hz

    @property
    def drives(self) -> tuple[NodeConfig, ...]:
        """The six drives in kinematic order (x, y, z, rx, ry, rz)."""
        return tuple(n for n in self.nodes if n.role == "drive")

    @property
    def sensor(self) -> NodeConfig:
        """The force/torque sensor node."""
        return next(n for n in self.nodes if n.role == "ft_sensor")

    @property
    def aux(self) -> tuple[NodeConfig, ...]:
        """The auxiliary nodes (booted and watched, no PDOs)."""
        return tuple(n for n in self.nodes if n.role == "aux")

    def node(self, name: str) -> NodeConfig:
        """The node called ``name``.

        Raises:
            KeyError: no such node; the message lists the names.
        """
        for node in self.nodes:
            if node.name == name:
                return node
        raise KeyError(f"no node {name!r} (nodes: {', '.join(n.name for n in self.nodes)})")

    def replace_node(self, name: str, **changes: Any) -> RigConfig:
        """A copy with fields of node ``name`` changed (tests, tools)."""
        nodes = tuple(
            dataclasses.replace(n, **changes) if n.name == name else n for n in self.nodes
        )
        return msgspec.structs.replace(self, nodes=nodes)

    def bus(self, name: str) -> BusConfig:
        """The bus called ``name``."""
        for bus in self.buses:
            if bus.name == name:
                return bus
        raise KeyError(name)

    def with_bus(
        self, name: str, *, interface: str | None = None, channel: str | None = None
    ) -> RigConfig:
        """A copy with bus ``name`` moved to another interface or channel.

        Tests use it to give every test a fresh virtual channel.

        Raises:
            ConfigError: there is no bus called ``name``.
        """
        if name not in {b.name for b in self.buses}:
            raise ConfigError(f"{self.source}: no bus named {name!r} (buses: {self._bus_names()})")
        buses = tuple(
            dataclasses.replace(b, interface=interface or b.interface, channel=channel or b.channel)
            if b.name == name
            else b
            for b in self.buses
        )
        return msgspec.structs.replace(self, buses=buses)

    def with_dead_master_ms(self, consumer_ms: int) -> RigConfig:
        """A copy whose nodes watching the master (``dead_master``) wait ``consumer_ms``.

        Tests on a loaded machine use it, as they lengthen ``heartbeat_consumer_ms``.
        """
        nodes = tuple(
            dataclasses.replace(
                n, dead_master=dataclasses.replace(n.dead_master, consumer_ms=consumer_ms)
            )
            if n.dead_master is not None
            else n
            for n in self.nodes
        )
        return msgspec.structs.replace(self, nodes=nodes)

    def replace(self, **changes: Any) -> RigConfig:
        """A copy with top-level fields changed (``cycle_hz``, ``mode``, ...)."""
        return msgspec.structs.replace(self, **changes)

    def _bus_names(self) -> str:
        return ", ".join(b.name for b in self.buses)
