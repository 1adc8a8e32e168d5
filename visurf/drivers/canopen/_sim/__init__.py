"""The simulated rig: a first-class backend speaking real CANopen on the bus.

Every drive and the force/torque sensor of the rig file is a canopen
``LocalNode`` on its configured bus, completed by :class:`SimNode` with what
LocalNode lacks: SYNC consumption, TPDOs on SYNC, RPDO data copied into the
object dictionary, the master's PDO remap honoured, PDOs ignored outside
OPERATIONAL, boot-up on NMT reset, a heartbeat producer and EMCY. The master
cannot tell it from hardware except by timing.

Physics: each drive runs a velocity loop (gain ``sim.velocity_loop_gain_per_s``)
with acceleration and velocity limits and hard position limits, on the handle's
mass (linear axes) or inertia (rotary axes), disturbed by a scripted hand
(:class:`ForceScript`, :class:`TrajectoryHand`) that the sensor measures with
Gaussian noise (seeded, so runs replay). Faults: dropped TPDO frames, a node
that falls silent, an EMCY, a drive fault (FAULT plus EMCY), a stuck sensor.

Limits, stated plainly:

- Time is the SYNC count times the nominal cycle, not wall time: a late SYNC
  does not lengthen the simulated step, and there is no dynamics between SYNCs.
- The axes are independent: no coupling inertia, friction, compliance, backlash
  or cable drag; a disabled drive holds its axis as if braked (no back-driving).
- Only expedited/segmented SDO via canopen's SdoServer; no SDO block transfer
  checks, no LSS, no TIME, no SYNC counter, no event-timer or RTR TPDOs.
- Transmission types 1..240 only (synchronous); asynchronous TPDOs are not sent.
- ``virtual`` buses do not cross processes, so master and rig share a process.
- No bus arbitration or bit timing: frames arrive in send order with Python
  thread latency, never lost unless a fault is injected.
- Lockstep (while the master's cycle clock runs, see ``SimRig.start_lockstep``):
  the rig's Notifier threads are paused and the master's clock thread drains
  the rig's bus objects right after each SYNC, running the same canopen
  handlers synchronously. The frames on the bus are unchanged, but device
  response timing is not exercised: TPDOs are never late unless dropped, and
  anything else (an SDO answer, an NMT command) is answered only at the next
  SYNC, i.e. within one cycle. Stepping the master by hand (``step()``) and
  boot use the Notifier threads as before.
"""

from ._backend import SimBackend
from ._drive import SimDrive
from ._hand import ForceScript, Hand, TrajectoryHand
from ._node import SimNode
from ._rig import SimRig, joint_efforts
from ._sensor import SimSensor

__all__ = [
    "ForceScript",
    "Hand",
    "SimBackend",
    "SimDrive",
    "SimNode",
    "SimRig",
    "SimSensor",
    "TrajectoryHand",
    "joint_efforts",
]
