"""EMCY error codes (CiA 301 classes, CiA 402 drive codes) with readable names."""

from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType

#: Specific codes a CiA 402 drive or the sensor may send.
EMCY_CODES: MappingProxyType[int, str] = MappingProxyType(
    {
        0x0000: "error reset / no error",
        0x1000: "generic error",
        0x2310: "continuous over-current",
        0x2320: "short circuit at outputs",
        0x3210: "DC link over-voltage",
        0x3220: "DC link under-voltage",
        0x4210: "excess temperature device",
        0x4310: "excess temperature drive",
        0x5530: "data storage (EEPROM) failure",
        0x7121: "motor blocked",
        0x7305: "incremental sensor 1 fault",
        0x8130: "life guard or heartbeat error",
        0x8611: "following error",
        0x8612: "reference limit",
        0xFF00: "device specific",
    }
)

#: Error classes by the code's high byte / nibble (CiA 301 table 21).
_CLASSES: tuple[tuple[int, int, str], ...] = (
    (0xFF00, 0x1000, "generic"),
    (0xF000, 0x2000, "current"),
    (0xF000, 0x3000, "voltage"),
    (0xF000, 0x4000, "temperature"),
    (0xFF00, 0x5000, "device hardware"),
    (0xF000, 0x6000, "device software"),
    (0xFF00, 0x7000, "additional modules"),
    (0xF000, 0x8000, "monitoring"),
    (0xFF00, 0x9000, "external error"),
    (0xFF00, 0xF000, "additional functions"),
    (0xFF00, 0xFF00, "device specific"),
)


def describe_emcy(code: int) -> str:
    """A readable name for EMCY error ``code`` (specific name, else its class)."""
    if code in EMCY_CODES:
        return EMCY_CODES[code]
    for mask, value, name in _CLASSES:
        if code & mask == value:
            return f"{name} error"
    return "unknown error"


@dataclass(frozen=True, slots=True)
class EmcyRecord:
    """One received EMCY frame, copied off the Notifier thread.

    Attributes:
        node: the sending node's rig-file name.
        code: the EMCY error code.
        register: the error register (object 0x1001).
        data: the five manufacturer-specific bytes.
    """

    node: str
    code: int
    register: int
    data: bytes

    def __str__(self) -> str:
        return (
            f"node {self.node} sent EMCY 0x{self.code:04X} ({describe_emcy(self.code)}), "
            f"error register 0x{self.register:02X}, data {self.data.hex()}"
        )
