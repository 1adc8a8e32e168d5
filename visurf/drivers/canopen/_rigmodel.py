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
        number: PDO number, 1..4 (RPDO n uses 0x1400+n-1 / 0x1600+n-1).
        cob_id: the CAN identifier of the PDO.
        objects: mapped objects, ``(index, subindex)`` in frame order.
    """

    number: int
    cob_id: int
    objects: tuple[tuple[int, int], ...]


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
    """One CANopen node (a drive or the force/torque sensor).

    Attributes:
        name: the node's name in the rig file.
        role: ``"drive"`` or ``"ft_sensor"``.
        bus: name of the bus it is on.
        node_id: CANopen node id, 1..127.
        eds_path: absolute path of its EDS file.
        rpdos: PDOs the node receives (master -> node).
        tpdos: PDOs the node sends on SYNC (node -> master).
        joint: axis configuration (drives only).
        force_n_per_count: sensor force scale, N per count (sensor only).
        torque_nm_per_count: sensor torque scale, N·m per count (sensor only).
        sensor_frame: ``"tool"`` (rotates with the handle) or ``"world"``.
    """

    name: str
    role: str
    bus: str
    node_id: int
    eds_path: str
    rpdos: tuple[PdoConfig, ...]
    tpdos: tuple[PdoConfig, ...]
    joint: JointConfig | None = None
    force_n_per_count: float = 0.0
    torque_nm_per_count: float = 0.0
    sensor_frame: str = "tool"


class SimConfig(_Table, frozen=True, kw_only=True):
    """Parameters of the simulated rig (the ``sim`` table; ignored by the hardware backend).

    Attributes:
        seed: seed of the sensor-noise generator.
        handle_mass_kg: moving mass of the handle on the linear axes, kg.
        handle_inertia_kg_m2: rotary inertia of the handle, kg·m².
        velocity_loop_gain_per_s: bandwidth of each drive's velocity loop, 1/s.
        force_noise_n: standard deviation of the force noise, N.
        torque_noise_nm: standard deviation of the torque noise, N·m.
    """

    seed: int = 1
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
    bus_load_ceiling: Annotated[float, _within(0.01, 1.0)] = 0.70
    bit_stuffing: Literal["none", "worst_case"] = "none"
    boot_timeout_s: Annotated[float, _within(0.01, 60.0)] = 2.0
    sdo_timeout_s: Annotated[float, _within(0.005, 10.0)] = 0.3
    state_timeout_s: Annotated[float, _within(0.01, 60.0)] = 0.5
    heartbeat_producer_ms: Annotated[int, _within(1, 65535)] = 100
    heartbeat_consumer_ms: Annotated[int, _within(1, 65535)] = 350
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
        bus_load_ceiling: highest allowed bus load, fraction of the bit rate.
        bit_stuffing: ``"none"`` (nominal frame lengths) or ``"worst_case"``.
        boot_timeout_s: wait for a boot-up or NMT state change, s.
        sdo_timeout_s: SDO response timeout, s.
        state_timeout_s: CiA 402 transition timeout, s.
        heartbeat_producer_ms: heartbeat period written to every node, ms.
        heartbeat_consumer_ms: a node silent this long is lost, ms.
        pdo_miss_limit: consecutive cycles without a node's TPDO before it is a fault.
        foreign_sync: what SYNC frames this master did not send do: ``"warn"``
            (reported on the device status and logged) or ``"quick_stop"``.
        realtime_priority: SCHED_FIFO for the device's threads: ``"on"`` (refuse
            to run without it), ``"off"``, or ``"auto"`` (when the device runs in
            a process of its own, try it and say in one line when it is not
            permitted; beside form nodes, off: their CPU-bound work would run at
            real-time priority too).
        buses: the buses.
        nodes: every node; drives in kinematic order, then the sensor.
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

    def replace(self, **changes: Any) -> RigConfig:
        """A copy with top-level fields changed (``cycle_hz``, ``mode``, ...)."""
        return msgspec.structs.replace(self, **changes)

    def _bus_names(self) -> str:
        return ", ".join(b.name for b in self.buses)
