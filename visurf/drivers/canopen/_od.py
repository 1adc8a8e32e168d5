"""Object-dictionary indices and the names a rig file may use for them.

Indices follow CiA 301 (communication profile) and CiA 402 (drives). The force/
torque sensor objects (0x6130..0x6132) are those of ``configs/eds/ft_sensor.eds``.
"""

from __future__ import annotations

from types import MappingProxyType

DEVICE_TYPE = 0x1000
ERROR_REGISTER = 0x1001
COB_ID_SYNC = 0x1005
COMM_CYCLE_PERIOD = 0x1006
CONSUMER_HEARTBEAT_TIME = 0x1016
PRODUCER_HEARTBEAT_TIME = 0x1017
IDENTITY = 0x1018
ERROR_BEHAVIOUR = 0x1029
RPDO_COMM_BASE = 0x1400
RPDO_MAP_BASE = 0x1600
TPDO_COMM_BASE = 0x1800
TPDO_MAP_BASE = 0x1A00

ABORT_CONNECTION_OPTION_CODE = 0x6007
ERROR_CODE = 0x603F
CONTROLWORD = 0x6040
STATUSWORD = 0x6041
QUICK_STOP_OPTION_CODE = 0x605A
FAULT_REACTION_OPTION_CODE = 0x605E
MODES_OF_OPERATION = 0x6060
MODES_OF_OPERATION_DISPLAY = 0x6061
POSITION_ACTUAL_VALUE = 0x6064
VELOCITY_ACTUAL_VALUE = 0x606C
TARGET_POSITION = 0x607A
SOFTWARE_POSITION_LIMIT = 0x607D
MAX_MOTOR_SPEED = 0x6080
PROFILE_DECELERATION = 0x6084
QUICK_STOP_DECELERATION = 0x6085
MAX_ACCELERATION = 0x60C5
TARGET_VELOCITY = 0x60FF
SUPPORTED_DRIVE_MODES = 0x6502

FORCE_VALUE = 0x6130
TORQUE_VALUE = 0x6131
SENSOR_STATUS = 0x6132

NMT_BROADCAST_ID = 0x000
SYNC_ID = 0x080
EMCY_BASE_ID = 0x080
HEARTBEAT_BASE_ID = 0x700

#: CiA 402 modes of operation (object 0x6060).
MODE_CSP = 8
MODE_CSV = 9
#: The rig file's modes as CiA 402 mode numbers.
MODES = {"csp": MODE_CSP, "csv": MODE_CSV}
#: CiA 402 modes by number, as 0x6502 lists them (bit ``mode - 1``).
MODE_NAMES = {
    1: "PP (profile position)",
    2: "VL (velocity)",
    3: "PV (profile velocity)",
    4: "TQ (profile torque)",
    6: "HM (homing)",
    7: "IP (interpolated position)",
    8: "CSP (cyclic synchronous position)",
    9: "CSV (cyclic synchronous velocity)",
    10: "CST (cyclic synchronous torque)",
    11: "CSTCA (cyclic synchronous torque with commutation angle)",
}

#: NMT states as carried by a heartbeat frame.
NMT_BOOTUP = 0x00
NMT_STOPPED = 0x04
NMT_OPERATIONAL = 0x05
NMT_PRE_OPERATIONAL = 0x7F

#: Bit 31 of a PDO COB-ID: the PDO is not valid (disabled).
COB_ID_INVALID = 0x8000_0000

#: Names a rig file may use in a PDO mapping, mapped to (index, subindex).
OBJECT_NAMES: MappingProxyType[str, tuple[int, int]] = MappingProxyType(
    {
        "controlword": (CONTROLWORD, 0),
        "statusword": (STATUSWORD, 0),
        "error_code": (ERROR_CODE, 0),
        "modes_of_operation_display": (MODES_OF_OPERATION_DISPLAY, 0),
        "position_actual_value": (POSITION_ACTUAL_VALUE, 0),
        "velocity_actual_value": (VELOCITY_ACTUAL_VALUE, 0),
        "target_position": (TARGET_POSITION, 0),
        "target_velocity": (TARGET_VELOCITY, 0),
        "force_x": (FORCE_VALUE, 1),
        "force_y": (FORCE_VALUE, 2),
        "force_z": (FORCE_VALUE, 3),
        "torque_x": (TORQUE_VALUE, 1),
        "torque_y": (TORQUE_VALUE, 2),
        "torque_z": (TORQUE_VALUE, 3),
        "sensor_status": (SENSOR_STATUS, 0),
        "modes_of_operation": (MODES_OF_OPERATION, 0),
        "dummy8": (0x0005, 0),
        "dummy16": (0x0006, 0),
        "dummy32": (0x0007, 0),
    }
)

#: The six wrench objects of the sensor, in (Fx, Fy, Fz, Tx, Ty, Tz) order.
WRENCH_OBJECTS: tuple[tuple[int, int], ...] = (
    (FORCE_VALUE, 1),
    (FORCE_VALUE, 2),
    (FORCE_VALUE, 3),
    (TORQUE_VALUE, 1),
    (TORQUE_VALUE, 2),
    (TORQUE_VALUE, 3),
)


def supports_mode(supported_drive_modes: int, mode: int) -> bool:
    """Whether a 0x6502 value lists CiA 402 mode ``mode`` (1..11)."""
    return bool(supported_drive_modes >> (mode - 1) & 1)


def describe_modes(supported_drive_modes: int) -> str:
    """The modes a 0x6502 value lists, in words (``PP (profile position), HM (homing)``)."""
    names = [
        name for mode, name in MODE_NAMES.items() if supports_mode(supported_drive_modes, mode)
    ]
    vendor = supported_drive_modes >> 16
    if vendor:
        names.append(f"manufacturer-specific bits 0x{vendor:04X}")
    return ", ".join(names) or "none"


def describe_object(index: int, subindex: int) -> str:
    """``0x6041:00 (statusword)``, or ``0x2222:00`` for an object without a rig-file name."""
    name = object_label(index, subindex)
    hexa = f"0x{index:04X}:{subindex:02X}"
    return hexa if name == hexa else f"{hexa} ({name})"


def object_label(index: int, subindex: int) -> str:
    """A readable label for an object: its rig-file name or ``0xIIII:SS``."""
    for name, key in OBJECT_NAMES.items():
        if key == (index, subindex):
            return name
    return f"0x{index:04X}:{subindex:02X}"
