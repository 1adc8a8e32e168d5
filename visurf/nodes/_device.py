"""The device node: the haptic rig as an actor, with the haptic loop in its cycle.

:class:`DeviceNode` opens the rig (:func:`~visurf.drivers.canopen.open_device`,
the simulated rig with its scripted hand for backend ``sim``), installs a
:class:`~visurf.drivers.haptics.HapticLoop` as the master's in-cycle hook,
enables the drives and then, at the cycle rate (latest value wins: the
master hands each sample into the event loop with ``call_soon_threadsafe``
through a :class:`~visurf.drivers.canopen.LatestValue`), publishes

============================  =========================================  ==============
topic                         message                                    what
============================  =========================================  ==============
``/device/pose``              :class:`~visurf.messages.Pose`             tool pose
``/device/twist``             :class:`~visurf.messages.Twist`            tool velocity
``/device/wrench``            :class:`~visurf.messages.Wrench`           measured hand wrench
``/device/force``             :class:`~visurf.messages.ForceCommand`     rendered contact force
``/device/status``            :class:`~visurf.messages.DeviceStatus`     state, reason, rate
============================  =========================================  ==============

and subscribes ``/tool/proxy`` (:class:`~visurf.messages.ContactProxy`): each
proxy, a local plane with the tool's stiffness and the form's hardness in
force when the tool node computed it (so the force the user feels and the
point where the form yields agree, and a hardness changed at run time is felt
at once), goes to the loop, which renders it every cycle against the current
pose. ``/system/nodes`` (:class:`~visurf.messages.NodeStatus`, from the
transport bridge) says when a tool node of another process is gone: its
proxy's force fades out at once, without waiting for the proxy to go stale.
The device needs nothing from the modeller to stay safe: a modeller that
freezes or dies only stops the proxies, and their force fades to zero.

Stamps are the cycle's SYNC time on the monotonic clock, which is the
:class:`~visurf.actors.WallClock`'s time. Under a :class:`~visurf.actors.SimClock`
(``system.clock = "sim"``, backend ``sim`` only) the node runs in simulated
time instead: no clock thread, the simulated rig in lockstep, and one
:meth:`~visurf.drivers.canopen.CanopenMaster.step` per period of the
simulated clock, stamped with its time (see :meth:`DeviceNode._step`): the
whole device path, deterministic and faster than real time.

On a fault (heartbeat lost, EMCY, drive fault, stuck sensor, non-finite
input, loop overruns, a malformed EMCY, another master's NMT or RPDO frames,
a cycle that failed) the drives are quick-stopped in the cycle that saw it
(a cycle clock that stopped: as soon as the node's watchdog sees it);
the node then publishes the ``fault`` status with the reason, keeps
:attr:`DeviceNode.error` (a :class:`~visurf.errors.SafetyStopError`), stops
publishing the pose (so no tool deforms a form after the fault: every form
keeps its last good state) and is no longer :attr:`~DeviceNode.working`.

A launch file declares the node in its ``[device]`` section (see
:mod:`visurf.launch._spec`)::

    [device]
    rig = "../rig.yaml"            # relative to the launch file
    hand = {kind = "force", keyframes = [{t_s = 0.0, force_n = [0, 0, 0]},
                                         {t_s = 1.0, force_n = [0, 0, -2]}]}
    haptics = {admittance = {damping_n_s_per_m = 30.0}}   # optional overrides
    settle_s = 0.5                 # keep running this long after the hand's script
    events = [{t_s = 1.0, tool_actor = "hand", tool = {kind = "curving", radius_m = 0.03}}]

It replaces ``[[scripted]]`` as the pose source. The run is done when the
hand's script has played and ``settle_s`` has passed (a device without a
scripted hand runs until stopped or ``system.duration_s``).
"""

from __future__ import annotations

import asyncio
import contextlib
import gc
import logging
import os
import sys
from collections.abc import Sequence
from typing import Any, Literal

from visurf import names
from visurf.actors import Actor, OverflowPolicy, QoS, SimClock
from visurf.drivers.canopen import (
    CanopenMaster,
    DeviceSample,
    RigConfig,
    bounded_realtime,
    make_process_normal,
    open_device,
)
from visurf.drivers.haptics import HapticLoop, HapticsParams
from visurf.errors import ConfigError, DeviceError, SafetyStopError
from visurf.messages import DeviceStatus, ForceCommand, NodeStatus, SelectTool
from visurf.nodes._scripted import SelectEvent

logger = logging.getLogger(__name__)

#: The thread switch interval a node sets on hardware, s (see ``switch_interval_s``).
HARDWARE_SWITCH_INTERVAL_S = 0.0005
#: The thread switch interval a node sets on the simulated rig, s.
SIM_SWITCH_INTERVAL_S = 0.001
#: With no new cycle for this many periods (and at least CYCLE_WATCHDOG_MIN_S), the
#: node checks that the cycle still runs; a cycle that stopped is a fault.
CYCLE_WATCHDOG_CYCLES = 50
CYCLE_WATCHDOG_MIN_S = 0.5
#: In simulated time, how long a step waits for the rig's TPDOs, s (in lockstep they are
#: in before it waits; the bound only keeps a broken bus from hanging the run).
STEP_WAIT_S = 0.5


class DeviceNode(Actor):
    """The haptic device as a node of the actor system.

    Args:
        name: node name.
        rig: the validated rig.
        params: the haptic loop's parameters (default: the built-in defaults).
        hand: the simulated rig's scripted hand (backend ``sim`` only).
        run_s: the node is :attr:`working` until this much rig time (from the
            first SYNC) has passed; None: until stopped or faulted.
        events: timed tool switches, on the rig's time.
        notifier_cycle_s: receive timeout of the driver's Notifier threads, s.
        enable: enable the drives on start (False: they stay disabled, the
            node only measures).
        switch_interval_s: while the node runs, the interpreter's thread
            switch interval (``sys.setswitchinterval``; restored on stop). The
            cycle thread needs the GIL every cycle; with the default 5 ms a busy
            event loop (a tool colliding 500 times a second) can hold it past a
            2 ms cycle, and the clock skips cycles. None leaves it alone.
            ``"auto"`` (default): 0.5 ms on hardware, where the cycle thread
            waits for the TPDOs and must get the GIL back soon after; 1 ms on
            backend ``sim``, whose lockstep cycle (~0.4 ms) runs without waiting
            on another thread. Measured at 500 Hz with the tool colliding (30 s
            runs, one after the other): 0.5 ms 99.52/99.62 %, 1 ms 99.70/99.77 %,
            2 ms 99.39/99.26 % complete cycles; and at 250 Hz in the demo, whose
            event loop saturates as the form grows, an interval of one period
            (4 ms) made nearly every cycle then wait it out: 70-76 skipped
            cycles, against 8-40 with 1 ms.
        freeze_gc: once the drives are enabled, move every object alive to the
            garbage collector's permanent generation (``gc.freeze``; undone on
            stop), so a full collection later scans only what the session made:
            at start-up a full collection of the ~130k objects of the rig, the
            actors and numpy/numba took 50-100 ms here, 25-50 cycles at 500 Hz
            during which the event loop held the GIL.
        realtime_priority: SCHED_FIFO priority (1..99) of the node's process
            while the rig runs (every thread: see the driver's ``_realtime``;
            a thread that runs 0.2 s without blocking puts the process back
            under normal scheduling), None for normal scheduling.
        realtime_required: refuse to run when the priority is not granted.

    Attributes:
        realtime_granted: what the scheduler granted: ``"SCHED_FIFO <priority>"``,
            ``"off"`` or ``"refused"``.

    Raises:
        ValueError: a hand for a backend that is not ``sim``.
    """

    def __init__(
        self,
        name: str,
        rig: RigConfig,
        params: HapticsParams | None = None,
        *,
        hand: Any = None,
        run_s: float | None = None,
        events: Sequence[SelectEvent] = (),
        notifier_cycle_s: float = 0.05,
        enable: bool = True,
        switch_interval_s: float | Literal["auto"] | None = "auto",
        freeze_gc: bool = True,
        realtime_priority: int | None = None,
        realtime_required: bool = False,
    ) -> None:
        super().__init__(name, mailbox_capacity=16, overflow=OverflowPolicy.REJECT)
        if hand is not None and rig.backend != "sim":
            raise ValueError(
                f"{name}: a scripted hand needs the sim backend (rig.backend is {rig.backend!r})"
            )
        self.rig = rig
        self.params = params or HapticsParams()
        self.hand = hand
        self.run_s = run_s
        self.events = tuple(sorted(events, key=lambda e: e.t_s))
        self.notifier_cycle_s = notifier_cycle_s
        self.enable_drives = enable
        if switch_interval_s == "auto":
            switch_interval_s = (
                SIM_SWITCH_INTERVAL_S if rig.backend == "sim" else HARDWARE_SWITCH_INTERVAL_S
            )
        self.switch_interval_s: float | None = switch_interval_s
        self.freeze_gc = freeze_gc
        self.realtime_priority = realtime_priority
        self.realtime_required = realtime_required
        self.realtime_granted = "off"
        self.master: CanopenMaster | None = None
        self.loop = HapticLoop(self.params, rig.cycle_s, self._trip)
        self.error: SafetyStopError | None = None
        self.status: DeviceStatus | None = None
        self.samples = 0
        self.done = False
        self._stack: contextlib.AsyncExitStack | None = None
        self._stopping = False
        self._next_event = 0

    # -- lifecycle --------------------------------------------------------------------

    async def on_start(self) -> None:
        """Open and boot the rig, enable the drives, start publishing (once).

        Raises (the actor fails; nothing stays open):
            ConfigError, CanBusError, NodeTimeoutError: the rig did not come up.
            SafetyStopError, DriveFaultError: the drives could not be enabled.
        """
        self.subscribe(names.PROXY, self.loop.set_proxy, QoS.latest())
        self.subscribe(names.NODES, self._on_node, QoS(64))
        if self.master is not None:
            return  # a restart: the device is still open and publishing
        clock = self.system.clock
        simulated = isinstance(clock, SimClock)
        if simulated and self.rig.backend != "sim":
            raise ConfigError(
                f"{self.name}: a real rig ({self.rig.backend}) runs in real time; use the "
                "wall clock, or the sim backend for simulated time"
            )
        stack = contextlib.AsyncExitStack()
        if self.switch_interval_s is not None and not simulated:
            stack.callback(sys.setswitchinterval, sys.getswitchinterval())
            sys.setswitchinterval(self.switch_interval_s)
        try:
            options: dict[str, Any] = {}
            if self.rig.backend == "sim":
                options["hand"] = self.hand
            if self.realtime_priority is not None:
                stack.enter_context(bounded_realtime())  # a runaway cannot hold a core
            # booting takes real time in worker threads: simulated time waits for it
            with clock.held() if isinstance(clock, SimClock) else contextlib.nullcontext():
                master = await stack.enter_async_context(
                    open_device(
                        self.rig,
                        on_cycle=self.loop.on_cycle,
                        clock=not simulated,
                        notifier_cycle_s=self.notifier_cycle_s,
                        realtime_priority=self.realtime_priority,
                        **options,
                    )
                )
            if self.realtime_priority is not None:
                stack.callback(make_process_normal)
            # before enabling: the loop may need to quick-stop from its first enabled cycle
            self.master = master
            stream = master.subscribe()
            stack.callback(master.unsubscribe, stream)
            if simulated:
                master.start_stepping(simulated=True)
                self.system.add_task(self._step(master), name=f"{self.name}:cycle", daemon=True)
            if self.enable_drives:
                await master.enable()
            self._check_realtime()
            if self.freeze_gc:
                gc.freeze()
                stack.callback(gc.unfreeze)
        except BaseException:
            self.master = None
            await stack.aclose()
            raise
        self._stack = stack
        logger.info("%s: rig %s up at %.0f Hz", self.name, self.rig.source, self.rig.cycle_hz)
        self.system.add_task(self._pump(stream), name=f"{self.name}:samples", daemon=True)
        if not simulated:  # in simulated time the cycle is a task of the loop: no clock to watch
            self.system.add_task(self._watchdog(), name=f"{self.name}:watchdog", daemon=True)

    async def _step(self, master: CanopenMaster) -> None:
        """The cycle in simulated time: one :meth:`CanopenMaster.step` per period of the clock.

        Each step runs the whole cycle on the loop's thread (SYNC, the
        simulated rig in lockstep, its TPDOs, the haptic loop, the RPDOs),
        stamped with the simulated time, so a run is deterministic and as
        fast as the machine computes it.
        """
        clock = self.system.clock
        while self.master is master and not self._stopping:
            await clock.sleep(self.rig.cycle_s)
            if self.master is not master or self._stopping:
                return
            master.step(STEP_WAIT_S, start_s=clock.now_s())

    def _check_realtime(self) -> None:
        """Note what the scheduler granted (cycles have run: the clock asked for it)."""
        if self.realtime_priority is None:
            return
        getter = getattr(os, "sched_getscheduler", None)
        granted = getter is not None and getter(0) == os.SCHED_FIFO
        self.realtime_granted = f"SCHED_FIFO {self.realtime_priority}" if granted else "refused"
        if not granted and self.realtime_required:
            raise SafetyStopError(
                f"{self.name}: realtime_priority is on but SCHED_FIFO was refused; run as "
                "root, grant CAP_SYS_NICE or an rtprio limit, or set realtime_priority: auto"
            )
        logger.info("%s: scheduling %s", self.name, self.realtime_granted)

    async def on_stop(self) -> None:
        """Quick-stop the drives if moving and close the rig. Raises nothing it can avoid."""
        stack, self._stack = self._stack, None
        self._stopping = True  # the orderly quick stop on the way out is not a fault
        if stack is not None:
            clock = self.system.clock
            # closing takes real time in worker threads: simulated time waits for it
            with clock.held() if isinstance(clock, SimClock) else contextlib.nullcontext():
                await stack.aclose()
        self.done = True

    @property
    def working(self) -> bool:
        """True while the hand's script (plus settle time) runs and no fault stopped it."""
        return not self.done

    def _trip(self, reason: str) -> None:
        """Quick-stop now, from the clock thread (the control law faulted)."""
        master = self.master
        if master is not None:
            master.engine.trip(SafetyStopError(reason))

    def check(self) -> None:
        """Raise the fault that stopped the device, if any.

        Raises:
            SafetyStopError: naming the reason.
        """
        if self.error is not None:
            raise self.error

    # -- event-loop side ------------------------------------------------------------------

    def _on_node(self, status: NodeStatus) -> None:
        if not status.alive:
            self.loop.drop_proxy(status.node)

    async def _pump(self, stream: Any) -> None:
        async for sample in stream:
            await self._on_sample(sample)

    async def _watchdog(self) -> None:
        """Watch that cycles keep coming (a daemon task beside the pump).

        The master's cycle never raises, but its clock thread can still end (or
        stall for good): then no sample comes, and nothing would tell the
        user. Every :data:`CYCLE_WATCHDOG_CYCLES` periods the node looks: if no
        sample came meanwhile, a clock that stopped or a cycle count that did
        not move is a fault (drives quick-stopped, status ``fault``, reason
        said). An event loop that was merely busy finds the count moved and
        goes on. One wake-up per interval: nothing is added per sample.
        """
        timeout_s = max(CYCLE_WATCHDOG_MIN_S, CYCLE_WATCHDOG_CYCLES * self.rig.cycle_s)
        seen, samples = -1, self.samples
        while (master := self.master) is not None and not self._stopping:
            await asyncio.sleep(timeout_s)
            latest = master.latest
            cycle = -1 if latest is None else latest.cycle
            running = master.clock.running
            if self.samples == samples and (cycle == seen or not running) and self.error is None:
                self._cycle_lost(master, cycle, timeout_s, running)
            seen, samples = cycle, self.samples

    def _cycle_lost(
        self, master: CanopenMaster, cycle: int, timeout_s: float, running: bool
    ) -> None:
        """No cycle for ``timeout_s``: quick-stop, report the fault, stop publishing poses."""
        reason = (
            f"no control cycle for {timeout_s:.2f} s (the cycle clock "
            f"{'stalled' if running else 'stopped'})"
        )
        master.engine.trip(DeviceError(reason))
        master.engine.send_quick_stop_now()
        status = master.status()
        self.status = status
        self._stopped(cycle, status.reason or reason)
        self.publish(names.STATUS, status)

    def _stopped(self, cycle: int, reason: str) -> None:
        """The drives were quick-stopped: latch the reason, stop publishing poses."""
        if self.error is not None:
            return
        self.loop.fault(reason)
        self.loop.record_fault(cycle, reason)
        self.error = SafetyStopError(f"{self.name}: quick stop: {reason}")
        self.done = True
        logger.error("%s: %s", self.name, self.error)

    async def _on_sample(self, sample: DeviceSample) -> None:
        master = self.master
        if master is None:
            return
        self.samples += 1
        status = master.status()
        self.status = status
        if status.state in ("fault", "quick_stop") and not self._stopping:
            self._stopped(sample.cycle, status.reason or status.state)
        if not self.done:
            t_s = sample.cycle * self.rig.cycle_s
            await self._fire_events(t_s)
            self.publish(names.POSE, sample.pose())
            self.publish(names.TWIST, sample.twist())
            self.publish(names.WRENCH, sample.wrench())
            out = self.loop.last_output
            force = out.contact_force_n if out is not None else (0.0, 0.0, 0.0)
            self.publish(names.FORCE, ForceCommand(sample.stamp_s, force))
            if self.run_s is not None and t_s >= self.run_s:
                self.done = True
                logger.info("%s: the hand's script is done (%.2f s)", self.name, t_s)
        self.publish(names.STATUS, status)

    async def _fire_events(self, t_s: float) -> None:
        """Timed tool switches go out on the tool nodes' ``/<tool>/select`` topics, so a
        tool node in another process (the modeller) gets them as one in this one does."""
        while self._next_event < len(self.events) and self.events[self._next_event].t_s <= t_s:
            ev = self.events[self._next_event]
            self._next_event += 1
            self.publish(names.tool_select(ev.tool_actor), SelectTool(t_s, ev.tool))

    async def receive(self, message: Any) -> Any:
        """The node takes no mailbox messages.

        Raises:
            TypeError: always, naming the message.
        """
        raise TypeError(f"device node {self.name!r} takes no {type(message).__name__} messages")
