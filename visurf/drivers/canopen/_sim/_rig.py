"""The simulated rig: every node of the rig file as a simulated CANopen slave."""

from __future__ import annotations

import logging
import math
import threading
from collections.abc import Callable, Sequence

import can

from visurf.errors import ConfigError
from visurf.messages import Vec3

from .. import _od
from .._eds import EdsFiles
from .._frames import MalformedFrame, Service
from .._kinematics import rotation_matrix
from .._network import GuardedNetwork, close_network, open_network
from .._realtime import make_process_realtime
from .._rigmodel import NodeConfig, RigConfig
from ._drive import SimDrive
from ._hand import ForceScript, Hand
from ._node import SimNode
from ._sdo import SimSdoServer
from ._sensor import SimSensor

logger = logging.getLogger(__name__)


def joint_efforts(q: Sequence[float], force_n: Vec3, torque_nm: Vec3) -> tuple[float, ...]:
    """Generalised forces on the six joints from a world wrench at the handle.

    Linear joints take the force components; the rotary joints take the torque
    projected on their axes, ``tau_joint = J^T tau`` with ``J``'s columns the joint
    axes ``ex``, ``Rx(a) ey`` and ``Rx(a) Ry(b) ez`` (see ``_kinematics``).
    """
    a, b = q[3], q[4]
    ca, sa, cb, sb = math.cos(a), math.sin(a), math.cos(b), math.sin(b)
    tx, ty, tz = torque_nm
    return (
        force_n[0],
        force_n[1],
        force_n[2],
        tx,
        ca * ty + sa * tz,
        sb * tx - sa * cb * ty + ca * cb * tz,
    )


class SimRig:
    """The rig's drives and sensor as simulated CANopen slaves on the rig's buses.

    Each bus gets its own python-can bus instance on the configured channel (for
    ``virtual``: same process only), with one canopen ``LocalNode`` per node. On
    every SYNC of a bus the nodes on it step once by the nominal cycle
    (``rig.cycle_s``) and send their TPDOs. Fault injection methods may be called
    from any thread; they act at the next frame or SYNC.

    Every device also watches the heartbeats its 0x1016 names (the master's,
    once the master configured it) on a timer thread of the rig, as a device's
    firmware does on its own clock: a master that stops cycling is noticed
    within the consumer time even though no SYNC (and so no simulated time)
    comes.

    Args:
        rig: the validated rig.
        hand: the scripted hand; no force when None. Settable later via :attr:`hand`.
        notifier_cycle_s: receive timeout of the sim side's Notifier threads, s.
        realtime_priority: raise the sim's Notifier threads to SCHED_FIFO when
            permitted (as a device's firmware would run); None: off.
        heartbeat_clock: the time the devices' heartbeat consumers measure against, s
            (tests inject one and call :meth:`check_heartbeats`); by default
            the monotonic clock, checked every :attr:`HEARTBEAT_CHECK_S`.
    """

    #: How often the devices' heartbeat consumers are checked (with the default clock), s.
    HEARTBEAT_CHECK_S = 0.005

    def __init__(
        self,
        rig: RigConfig,
        *,
        hand: Hand | None = None,
        notifier_cycle_s: float = 0.05,
        realtime_priority: int | None = None,
        heartbeat_clock: Callable[[], float] | None = None,
    ) -> None:
        self.rig = rig
        self.realtime_priority = realtime_priority
        self.hand: Hand = hand or ForceScript()
        self.notifier_cycle_s = notifier_cycle_s
        self.networks: dict[str, GuardedNetwork] = {}
        self.drives: list[SimDrive] = []
        self.sensor: SimSensor | None = None
        self.nodes: dict[str, SimNode] = {}
        self._sync_counts: dict[str, int] = {}
        self._lock = threading.Lock()
        self.lockstep = False
        #: Heartbeats, and the devices' consumers, on SYNC time (see :meth:`start_lockstep`).
        self.beats_on_sync = False
        self.heartbeat_clock = heartbeat_clock
        self._stop_watch = threading.Event()
        self._watch: threading.Thread | None = None
        files = EdsFiles()
        for config in rig.nodes:
            eds = files.get(config.eds_path, config.node_id)
            options = {"overrides": _overrides(rig, config), "clock": heartbeat_clock}
            if config.role == "drive":
                drive = SimDrive(config, eds, rig.sim, rig.cycle_s, **options)
                self.drives.append(drive)
                self.nodes[config.name] = drive
            elif config.role == "ft_sensor":
                self.sensor = SimSensor(config, eds, rig.sim, **options)
                self.nodes[config.name] = self.sensor
            else:
                self.nodes[config.name] = SimNode(
                    config.name,
                    config.node_id,
                    eds,
                    [],
                    **options,  # type: ignore[arg-type]
                )
        self._bus_of = {config.name: config.bus for config in rig.nodes}
        self._by_address = {(c.bus, c.node_id): self.nodes[c.name] for c in rig.nodes}

    # -- lifecycle ----------------------------------------------------------------

    def start(self) -> None:
        """Open the buses and power the nodes on (each sends its boot-up).

        Raises:
            CanBusError: a bus could not be opened; nothing stays open.
        """
        try:
            for bus in self.rig.buses:
                network = open_network(bus, notifier_cycle_s=self.notifier_cycle_s)
                self.networks[bus.name] = network
                if self.realtime_priority is not None:
                    make_process_realtime(self.realtime_priority)
                self._sync_counts[bus.name] = 0
                network.subscribe(_od.SYNC_ID, self._sync_handler(bus.name))
                network.malformed_listeners.append(self._on_malformed)
                network.malformed_log_level = logging.DEBUG  # the master reports them
            for name, node in self.nodes.items():
                node.attach(self.networks[self._bus_of[name]])
            if self.heartbeat_clock is None:
                self._start_heartbeat_watch()
        except BaseException:
            self.stop()
            raise

    def _start_heartbeat_watch(self) -> None:
        self._stop_watch.clear()
        self._watch = threading.Thread(
            target=self._watch_heartbeats, name="visurf-sim-heartbeat", daemon=True
        )
        self._watch.start()

    def _stop_heartbeat_watch(self) -> None:
        self._stop_watch.set()
        watch, self._watch = self._watch, None
        if watch is not None:
            watch.join(1.0)

    def _watch_heartbeats(self) -> None:
        while not self._stop_watch.wait(self.HEARTBEAT_CHECK_S):
            self.check_heartbeats()

    def check_heartbeats(self) -> None:
        """Let every device compare its watched heartbeats with its consumer times now."""
        for node in list(self.nodes.values()):
            try:
                node.check_heartbeats()
            except Exception:  # one device's bug must not stop the others' watch
                logger.exception("%s: heartbeat check failed", node.name)

    def stop(self) -> None:
        """Stop heartbeats and close the buses (idempotent)."""
        self.lockstep = self.beats_on_sync = False
        self._stop_heartbeat_watch()
        for node in self.nodes.values():
            node.detach()
        for network in self.networks.values():
            close_network(network)
        self.networks.clear()

    # -- lockstep service ------------------------------------------------------------

    def start_lockstep(self, *, beats_on_sync: bool = False) -> Callable[[], None]:
        """Pause the rig's Notifier threads; frames are then serviced by :meth:`service`.

        The master's clock thread calls the returned :meth:`service` right after
        each SYNC, so a cycle needs no thread hand-off to the simulator. The rig
        still speaks real CANopen frames on its own bus objects; only the thread
        that reads them changes. While in lockstep, nothing answers between
        services (an SDO answer waits for the next cycle).

        Args:
            beats_on_sync: the nodes' heartbeats go out on SYNCs (every producer
                time's worth of cycles, before the TPDOs) instead of on canopen's
                wall-clock timer, and the devices' heartbeat consumers count
                SYNC time, checked on each SYNC (no watch thread): in simulated
                time no wall clock is left on the bus, and a stall of the
                machine cannot starve a heartbeat.

        Returns:
            :meth:`service`, to be called once per cycle after SYNC.
        """
        for network in self.networks.values():
            if network.notifier is not None:
                network.notifier.stop(network.NOTIFIER_SHUTDOWN_TIMEOUT)
                network.notifier = None
        if beats_on_sync:
            self._stop_heartbeat_watch()
            self.beats_on_sync = True
            for node in self.nodes.values():
                node.clock_heartbeats_by_sync(True)
                with node.lock:  # the devices' consumers count SYNC time from now on
                    node.clock = self._sync_clock
                    node.heard = {}
        self.lockstep = True
        return self.service

    def _sync_clock(self) -> float:
        """Simulated time as the devices see it: the last SYNC's count times the cycle, s."""
        return max(self._sync_counts.values(), default=0) * self.rig.cycle_s

    def stop_lockstep(self) -> None:
        """Give the rig's buses back to Notifier threads (idempotent)."""
        if not self.lockstep:
            return
        self.lockstep = False
        if self.beats_on_sync:
            self.beats_on_sync = False
            for node in self.nodes.values():
                node.clock_heartbeats_by_sync(False)
                with node.lock:
                    node.clock = self.heartbeat_clock
                    node.heard = {}
            if self.heartbeat_clock is None:
                self._start_heartbeat_watch()
        for network in self.networks.values():
            if network.bus is not None and network.notifier is None:
                network.notifier = can.Notifier(
                    network.bus, network.listeners, network.NOTIFIER_CYCLE
                )

    def service(self) -> None:
        """Dispatch every frame queued on the rig's buses to its handlers, now.

        Lockstep only (see :meth:`start_lockstep`); runs on the caller's thread.
        A SYNC among the frames steps the rig and sends its TPDOs before returning.
        """
        if not self.lockstep:
            return
        for network in self.networks.values():
            bus = network.bus
            if bus is None:
                continue
            while (msg := bus.recv(0.0)) is not None:
                network.receive(msg)  # checked and dispatched as the Notifier would

    def __enter__(self) -> SimRig:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _on_malformed(self, frame: MalformedFrame) -> None:
        """A frame of the wrong length on the rig's bus: a drive answers an SDO
        request it cannot read with an abort; every other kind it ignores."""
        if frame.service is not Service.SDO_RX:
            return
        node = self._by_address.get((frame.bus, frame.node_id))
        if node is not None and not node.silent and node.network is not None:
            sdo = node.local.sdo
            if isinstance(sdo, SimSdoServer):
                sdo.abort_malformed(frame.data)

    # -- state for tests and the demo ---------------------------------------------

    def joint_positions(self) -> tuple[float, ...]:
        """The true joint positions (m, rad) in kinematic order."""
        return tuple(d.q for d in self.drives)

    def joint_velocities(self) -> tuple[float, ...]:
        """The true joint velocities (m/s, rad/s) in kinematic order."""
        return tuple(d.v for d in self.drives)

    def sync_count(self, bus: str | None = None) -> int:
        """SYNCs received on ``bus`` (the first bus by default)."""
        return self._sync_counts[bus or self.rig.buses[0].name]

    # -- fault injection ----------------------------------------------------------

    def node(self, name: str) -> SimNode:
        """The simulated node called ``name``.

        Raises:
            KeyError: no such node; the message lists the names.
        """
        try:
            return self.nodes[name]
        except KeyError:
            raise KeyError(f"no simulated node {name!r} (nodes: {', '.join(self.nodes)})") from None

    def drop_frames(self, name: str, count: int) -> None:
        """Drop the next ``count`` TPDO frames of node ``name``."""
        node = self.node(name)
        with node.lock:
            node.drop_tpdo_frames += count

    def silence(self, name: str) -> None:
        """Node ``name`` falls silent: no heartbeat, no PDO, no SDO answer."""
        self.node(name).go_silent()

    def mute_sdo(self, name: str, muted: bool = True) -> None:
        """Node ``name``'s SDO server stops answering (or answers again); all else goes on."""
        sdo = self.node(name).local.sdo
        if isinstance(sdo, SimSdoServer):
            sdo.muted = muted

    def reconnect(self, name: str) -> None:
        """Node ``name``, silent, is heard again as it was (a cable plugged back)."""
        self.node(name).come_back()

    def reset_node(self, name: str) -> None:
        """Node ``name`` resets itself (a brown-out, a watchdog): boot-up, default
        configuration, PRE-OPERATIONAL, a drive in SWITCH ON DISABLED."""
        self.node(name).reset()

    def emcy(self, name: str, code: int, register: int | None = None, data: bytes = b"") -> None:
        """Node ``name`` sends an EMCY frame now (its state is unchanged; the error
        register byte is its own plus the code's class, unless ``register`` is given)."""
        self.node(name).send_emcy(code, register, data)

    def drive_fault(self, name: str, code: int = 0x2310) -> None:
        """Drive ``name`` goes to FAULT at the next SYNC and sends EMCY ``code``.

        Raises:
            TypeError: ``name`` is not a drive.
        """
        node = self.node(name)
        if not isinstance(node, SimDrive):
            raise TypeError(f"{name} is not a drive")
        node.inject_fault(code)

    def stick_sensor(self, stuck: bool = True) -> None:
        """Freeze (or release) the force/torque sensor's output."""
        if self.sensor is not None:
            self.sensor.stick(stuck)

    # -- the cycle ----------------------------------------------------------------

    def _sync_handler(self, bus: str) -> Callable[[int, bytearray, float], None]:
        drives = [d for d in self.drives if self._bus_of[d.name] == bus]
        sensor = self.sensor if self.sensor and self._bus_of[self.sensor.name] == bus else None
        on_bus = [n for n in self.nodes.values() if self._bus_of[n.name] == bus]
        index = {id(d): i for i, d in enumerate(self.drives)}

        def on_sync(can_id: int, data: bytearray, timestamp: float) -> None:
            with self._lock:
                count = self._sync_counts[bus] + 1
                self._sync_counts[bus] = count
            t_s = count * self.rig.cycle_s
            if len(self.drives) != 6:  # a partial rig (tests): devices without the handle
                for node in on_bus:
                    node.send_tpdos(t_s)
                return
            q = self.joint_positions()
            qdot = self.joint_velocities()
            force, torque = self.hand.wrench(t_s, q, qdot)
            efforts = joint_efforts(q, force, torque)
            # a device's control loop runs in every NMT state (only its PDOs stop
            # outside OPERATIONAL): a drive dropped to PRE-OPERATIONAL keeps moving
            for drive in drives:
                if not drive.silent:
                    drive.step(efforts[index[id(drive)]])
            if sensor is not None and not sensor.silent:
                sensor.step(force, torque, rotation_matrix(q[3], q[4], q[5]))
            for node in on_bus:
                node.beat_on_sync(count, self.rig.cycle_s)
                if self.beats_on_sync:  # the devices' consumers, on SYNC time
                    node.check_heartbeats()
                node.send_tpdos(t_s)

        return on_sync


def _overrides(rig: RigConfig, config: NodeConfig) -> dict[tuple[int, int], int]:
    """The ``sim.objects`` values of one node, by ``(index, subindex)``.

    Raises:
        ConfigError: a key is not ``0xIIII`` or ``0xIIII:SS``.
    """
    out = {}
    for key, value in rig.sim.objects.get(config.name, {}).items():
        index_text, _, sub_text = str(key).partition(":")
        try:
            out[(int(index_text, 16), int(sub_text or "0", 16))] = int(value)
        except ValueError:
            raise ConfigError(
                f"{rig.source}: $.sim.objects.{config.name}: key {key!r} is not '0xIIII' or "
                "'0xIIII:SS'"
            ) from None
    return out
