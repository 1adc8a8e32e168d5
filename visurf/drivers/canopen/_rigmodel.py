"""The validated rig: buses, nodes, PDOs, joints and simulator parameters.

Built by :func:`~visurf.drivers.canopen._rigfile.load_rig`; every value here has
passed validation, so the driver and the simulator use it without re-checking.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from visurf.errors import ConfigError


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


@dataclass(frozen=True, slots=True)
class JointConfig:
    """Scaling, direction and limits of one axis. Units: m for linear, rad for rotary.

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

    kind: str
    axis: str
    direction: int
    position_counts_per_unit: float
    velocity_counts_per_unit_per_s: float
    position_min: float
    position_max: float
    velocity_max: float
    accel_max: float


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


@dataclass(frozen=True, slots=True)
class SimConfig:
    """Parameters of the simulated rig (ignored by the hardware backend).

    Attributes:
        seed: seed of the sensor-noise generator.
        handle_mass_kg: moving mass of the handle on the linear axes, kg.
        handle_inertia_kg_m2: rotary inertia of the handle, kg·m².
        velocity_loop_gain_per_s: bandwidth of each drive's velocity loop, 1/s.
        force_noise_n: standard deviation of the force noise, N.
        torque_noise_nm: standard deviation of the torque noise, N·m.
    """

    seed: int = 1
    handle_mass_kg: float = 0.8
    handle_inertia_kg_m2: float = 0.002
    velocity_loop_gain_per_s: float = 150.0
    force_noise_n: float = 0.02
    torque_noise_nm: float = 0.0005


@dataclass(frozen=True, slots=True)
class RigConfig:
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
        buses: the buses.
        nodes: every node; drives in kinematic order, then the sensor.
        sim: simulated-rig parameters.
    """

    source: str
    backend: str
    cycle_hz: float
    mode: str
    bus_load_ceiling: float
    bit_stuffing: str
    boot_timeout_s: float
    sdo_timeout_s: float
    state_timeout_s: float
    heartbeat_producer_ms: int
    heartbeat_consumer_ms: int
    pdo_miss_limit: int
    buses: tuple[BusConfig, ...]
    nodes: tuple[NodeConfig, ...]
    sim: SimConfig = field(default_factory=SimConfig)
    foreign_sync: str = "warn"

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
        return dataclasses.replace(self, buses=buses)

    def replace(self, **changes: Any) -> RigConfig:
        """A copy with top-level fields changed (``cycle_hz``, ``mode``, ...)."""
        return dataclasses.replace(self, **changes)

    def _bus_names(self) -> str:
        return ", ".join(b.name for b in self.buses)
