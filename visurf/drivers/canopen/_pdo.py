"""PDO data: the bit length of every mappable data type, and one PDO's byte codec.

CiA 301 maps objects into a PDO bit by bit, in mapping order, least significant
bit first: a BOOLEAN takes 1 bit, an INTEGER24 3 bytes, a REAL32 4, an
UNSIGNED64 all 8. A mapping entry is ``index << 16 | subindex << 8 | bits``;
an entry whose index is a data type (0x0001..0x0007) is a dummy: it reserves
the bits of that type and carries nothing. Whether a device takes dummies is in
its EDS (``[DummyUsage]``), and whether it maps single bits (``Granularity``,
1 for bits, 8 for whole bytes).

A PDO whose fields are all whole bytes of 1, 2, 4 or 8 is packed by a
``struct.Struct`` (the cycle's hot path); any other is packed by a
:class:`BitCodec`, which has the same ``pack`` / ``unpack_from`` / ``size``.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Sequence
from dataclasses import dataclass

from canopen.objectdictionary import datatypes as dt

#: Bits each mappable data type occupies in a PDO (CiA 301 table of basic types).
BIT_LENGTHS: dict[int, int] = {
    dt.BOOLEAN: 1,
    dt.INTEGER8: 8,
    dt.INTEGER16: 16,
    dt.INTEGER24: 24,
    dt.INTEGER32: 32,
    dt.INTEGER40: 40,
    dt.INTEGER48: 48,
    dt.INTEGER56: 56,
    dt.INTEGER64: 64,
    dt.UNSIGNED8: 8,
    dt.UNSIGNED16: 16,
    dt.UNSIGNED24: 24,
    dt.UNSIGNED32: 32,
    dt.UNSIGNED40: 40,
    dt.UNSIGNED48: 48,
    dt.UNSIGNED56: 56,
    dt.UNSIGNED64: 64,
    dt.REAL32: 32,
    dt.REAL64: 64,
}
#: Readable names of the data types, for messages.
TYPE_NAMES: dict[int, str] = {
    dt.BOOLEAN: "BOOLEAN",
    dt.INTEGER8: "INTEGER8",
    dt.INTEGER16: "INTEGER16",
    dt.INTEGER24: "INTEGER24",
    dt.INTEGER32: "INTEGER32",
    dt.INTEGER40: "INTEGER40",
    dt.INTEGER48: "INTEGER48",
    dt.INTEGER56: "INTEGER56",
    dt.INTEGER64: "INTEGER64",
    dt.UNSIGNED8: "UNSIGNED8",
    dt.UNSIGNED16: "UNSIGNED16",
    dt.UNSIGNED24: "UNSIGNED24",
    dt.UNSIGNED32: "UNSIGNED32",
    dt.UNSIGNED40: "UNSIGNED40",
    dt.UNSIGNED48: "UNSIGNED48",
    dt.UNSIGNED56: "UNSIGNED56",
    dt.UNSIGNED64: "UNSIGNED64",
    dt.REAL32: "REAL32",
    dt.REAL64: "REAL64",
    dt.VISIBLE_STRING: "VISIBLE_STRING",
    dt.OCTET_STRING: "OCTET_STRING",
    dt.UNICODE_STRING: "UNICODE_STRING",
    dt.DOMAIN: "DOMAIN",
}
#: The struct letter of each type a ``struct.Struct`` packs as whole bytes.
_STRUCT_LETTERS: dict[int, str] = {
    dt.INTEGER8: "b",
    dt.INTEGER16: "h",
    dt.INTEGER32: "i",
    dt.INTEGER64: "q",
    dt.UNSIGNED8: "B",
    dt.UNSIGNED16: "H",
    dt.UNSIGNED32: "I",
    dt.UNSIGNED64: "Q",
    dt.REAL32: "f",
    dt.REAL64: "d",
}
#: Mapping-entry indices that are dummies: the data types CiA 306's [DummyUsage] lists.
DUMMY_INDICES = range(0x0001, 0x0008)
#: The most data bits a classic CAN frame carries.
FRAME_BITS = 64


def type_name(data_type: int | None) -> str:
    """``INTEGER16`` for 0x0003, ``0x0042`` for a type without a name."""
    if data_type is None:
        return "no data type"
    return TYPE_NAMES.get(data_type, f"0x{data_type:04X}")


def bit_length(data_type: int | None) -> int | None:
    """The bits a data type takes in a PDO, or None when no PDO carries it."""
    return None if data_type is None else BIT_LENGTHS.get(data_type)


def value_range(data_type: int | None) -> tuple[float, float] | None:
    """The values a numeric type holds, ``(low, high)``; None for other types."""
    bits = bit_length(data_type)
    if bits is None:
        return None
    if data_type == dt.BOOLEAN:
        return 0, 1
    if data_type == dt.REAL32:
        return -3.4028234663852886e38, 3.4028234663852886e38
    if data_type == dt.REAL64:
        return -math.inf, math.inf
    if data_type in dt.SIGNED_TYPES:
        return -(1 << (bits - 1)), (1 << (bits - 1)) - 1
    return 0, (1 << bits) - 1


@dataclass(frozen=True, slots=True)
class Field:
    """One mapped object of a PDO.

    Attributes:
        index: object index (a data type index 0x0001..0x0007 for a dummy).
        subindex: object subindex.
        data_type: its CANopen data type.
        bits: how many bits it takes in the frame.
    """

    index: int
    subindex: int
    data_type: int
    bits: int

    @property
    def dummy(self) -> bool:
        """Whether the entry only reserves space (index is a data type)."""
        return self.index in DUMMY_INDICES

    @property
    def entry(self) -> int:
        """The 32-bit mapping entry ``index << 16 | subindex << 8 | bits``."""
        return (self.index << 16) | (self.subindex << 8) | self.bits


class BitCodec:
    """Packs a PDO whose fields are not all whole bytes of 1, 2, 4 or 8 (see the module).

    Same face as ``struct.Struct``: :meth:`pack`, :meth:`unpack_from`,
    :attr:`size`, :attr:`format` (a description, not a struct format).

    Args:
        fields: the mapped fields in frame order.
    """

    __slots__ = ("_fields", "format", "size")

    def __init__(self, fields: Sequence[Field]) -> None:
        placed = []
        offset = 0
        for field in fields:
            placed.append((offset, field.bits, field.data_type))
            offset += field.bits
        self._fields = tuple(placed)
        self.size = (offset + 7) // 8
        self.format = "bits:" + ",".join(f"{f.bits}" for f in fields)

    def pack(self, *values: float) -> bytes:
        """The frame data for ``values`` (one per field; dummies take any value)."""
        word = 0
        for (offset, bits, data_type), value in zip(self._fields, values, strict=True):
            word |= (_to_raw(data_type, bits, value) & ((1 << bits) - 1)) << offset
        return word.to_bytes(self.size, "little")

    def unpack_from(self, buffer: bytes | bytearray, offset: int = 0) -> tuple[float, ...]:
        """The field values of a frame (``buffer[offset:offset + size]``)."""
        word = int.from_bytes(buffer[offset : offset + self.size], "little")
        return tuple(
            _from_raw(data_type, bits, (word >> at) & ((1 << bits) - 1))
            for at, bits, data_type in self._fields
        )


def _to_raw(data_type: int, bits: int, value: float) -> int:
    if data_type == dt.REAL32:
        return int(struct.unpack("<I", struct.pack("<f", value))[0])
    if data_type == dt.REAL64:
        return int(struct.unpack("<Q", struct.pack("<d", value))[0])
    return int(value)  # two's complement falls out of the mask for negative values


def _from_raw(data_type: int, bits: int, raw: int) -> float:
    if data_type == dt.REAL32:
        return float(struct.unpack("<f", struct.pack("<I", raw))[0])
    if data_type == dt.REAL64:
        return float(struct.unpack("<d", struct.pack("<Q", raw))[0])
    if data_type in dt.SIGNED_TYPES and raw >> (bits - 1):
        return raw - (1 << bits)
    return raw


def make_codec(fields: Sequence[Field]) -> struct.Struct | BitCodec:
    """A ``struct.Struct`` when every field is whole bytes it packs, else a :class:`BitCodec`."""
    letters = []
    for field in fields:
        letter = _STRUCT_LETTERS.get(field.data_type)
        if letter is None or field.bits != BIT_LENGTHS[field.data_type]:
            return BitCodec(fields)
        letters.append(letter)
    return struct.Struct("<" + "".join(letters))


def parse_entry(entry: int) -> tuple[int, int, int]:
    """``(index, subindex, bits)`` of a 32-bit mapping entry."""
    return entry >> 16, (entry >> 8) & 0xFF, entry & 0xFF
