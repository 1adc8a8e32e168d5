"""The haptic loop: admittance control, contact force with hardness, and safety.

* The control law (:class:`AdmittanceController`), pure and scalar: the
  driver runs it inside its clock thread every cycle.
* :class:`HapticLoop`: the CANopen master's in-cycle hook around it (sample +
  latest contact in, velocity command out, quick stop in the same cycle).
* Configuration: the rig file's ``haptics`` section (:func:`load_haptics`),
  overrides (:func:`merge_haptics`) and scripted hands as data
  (:func:`hand_from_mapping`).

The device node that runs this loop in an actor system is
:class:`visurf.nodes.DeviceNode`; nothing here imports the actor runtime.
"""

from visurf.drivers.haptics._admittance import (
    AdmittanceController,
    ContactSample,
    HapticInput,
    HapticOutput,
)
from visurf.drivers.haptics._config import (
    ForceHandSpec,
    HandSpec,
    TrajectoryHandSpec,
    hand_from_mapping,
    hand_from_spec,
    load_haptics,
    merge_haptics,
)
from visurf.drivers.haptics._loop import HapticLoop, PoseRing
from visurf.drivers.haptics._params import (
    AdmittanceParams,
    ContactParams,
    HapticsParams,
    SafetyParams,
    haptics_params_from_mapping,
)

__all__ = [
    "AdmittanceController",
    "AdmittanceParams",
    "ContactParams",
    "ContactSample",
    "ForceHandSpec",
    "HandSpec",
    "HapticInput",
    "HapticLoop",
    "HapticOutput",
    "HapticsParams",
    "PoseRing",
    "SafetyParams",
    "TrajectoryHandSpec",
    "hand_from_mapping",
    "hand_from_spec",
    "haptics_params_from_mapping",
    "load_haptics",
    "merge_haptics",
]
