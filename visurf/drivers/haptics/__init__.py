"""The haptic loop's control law: admittance control, contact hardness and safety.

Pure and scalar: the driver runs it inside its clock thread every cycle.
"""

from visurf.drivers.haptics._admittance import (
    AdmittanceController,
    ContactSample,
    HapticInput,
    HapticOutput,
)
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
    "HapticInput",
    "HapticOutput",
    "HapticsParams",
    "SafetyParams",
    "haptics_params_from_mapping",
]
