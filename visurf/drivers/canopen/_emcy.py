"""EMCY frames: a received emergency, with canopen's readable name for its error code.

The names are canopen's own (:class:`canopen.emcy.EmcyError`, after CiA 301's
table of error classes: current, voltage, temperature, ...), so ViSurf keeps
no second table; the exact code is always shown beside it, and kept on the
error (:attr:`visurf.errors.DeviceError.code`).
"""

from __future__ import annotations

from dataclasses import dataclass

from canopen.emcy import EmcyError


def describe_emcy(code: int) -> str:
    """canopen's readable name for EMCY error ``code`` (its CiA 301 class)."""
    return EmcyError(code, 0, b"", 0.0).get_desc() or "unknown error class"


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
