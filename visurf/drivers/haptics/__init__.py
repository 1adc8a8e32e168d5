"""The haptic loop: admittance control, contact force with hardness, and safety.

* The control law (:class:`AdmittanceController`), pure and scalar: the
  driver runs it inside its clock thread every cycle.
* :class:`HapticLoop`: the CANopen master's in-cycle hook around it (sample +
  latest contact in, velocity command out, quick stop in the same cycle).
* :class:`DeviceNode`: the rig as an actor publishing ``/device/*`` and
  reading ``/tool/contact``; a launch file's ``[device]`` section makes one.
* Configuration: the rig file's ``haptics`` section (:func:`load_haptics`),
  overrides (:func:`merge_haptics`) and scripted hands as data
  (:func:`hand_from_mapping`).
"""

from visurf.drivers.haptics._admittance import (
    AdmittanceController,
    ContactSample,
    HapticInput,
    HapticOutput,
)
from visurf.drivers.haptics._config import hand_from_mapping, load_haptics, merge_haptics
from visurf.drivers.haptics._loop import HapticLoop, PoseRing
from visurf.drivers.haptics._node import FORCE_TOPIC, STATUS_TOPIC, TWIST_TOPIC, DeviceNode
from visurf.drivers.haptics._params import (
    AdmittanceParams,
    ContactParams,
    HapticsParams,
    SafetyParams,
    haptics_params_from_mapping,
)

__all__ = [
    "FORCE_TOPIC",
    "STATUS_TOPIC",
    "TWIST_TOPIC",
    "AdmittanceController",
    "AdmittanceParams",
    "ContactParams",
    "ContactSample",
    "DeviceNode",
    "HapticInput",
    "HapticLoop",
    "HapticOutput",
    "HapticsParams",
    "PoseRing",
    "SafetyParams",
    "hand_from_mapping",
    "haptics_params_from_mapping",
    "load_haptics",
    "merge_haptics",
]
