"""The byte layout of every configured PDO, checked against the node's EDS.

Used when the rig file is loaded (so a mapping the device cannot carry is
refused before any bus opens), by the master (to pack RPDOs and unpack
TPDOs) and by the bus-load computation. Every refusal is a
:class:`~visurf.errors.ConfigError` of one line naming the rig file, the
PDO's JSON path and the reason, with the EDS file and the object::

    rig.yaml: $.nodes.axis_x.rpdo[0]: drive.eds: object 0x6041:00 (statusword) is read-only; an RPDO carries what the master writes
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from typing import NoReturn

from canopen.objectdictionary import datatypes as dt

from visurf import _schema
from visurf.errors import ConfigError

from . import _od
from ._eds import Eds, subindices
from ._pdo import (
    BIT_LENGTHS,
    DUMMY_INDICES,
    FRAME_BITS,
    BitCodec,
    Field,
    bit_length,
    make_codec,
    type_name,
)
from ._rigmodel import NodeConfig, PdoConfig


@dataclass(frozen=True, slots=True)
class PdoLayout:
    """How one PDO's bytes map to objects.

    Attributes:
        number: PDO number, 1..512 (RPDO n uses 0x1400+n-1 / 0x1600+n-1).
        cob_id: CAN identifier (11-bit).
        objects: mapped objects ``(index, subindex)`` in frame order (dummies included).
        codec: packs the objects' values in order (``pack``, ``unpack_from``, ``size``).
        fields: the mapped fields, with data types and bit lengths.
        existing: the mapping is the device's own (``use_existing_mapping``):
            the master reads it back instead of writing it.
    """

    number: int
    cob_id: int
    objects: tuple[tuple[int, int], ...]
    codec: struct.Struct | BitCodec
    fields: tuple[Field, ...] = ()
    existing: bool = False

    @property
    def size_bytes(self) -> int:
        """Data length of the frame, bytes."""
        return self.codec.size

    def mapping_entries(self) -> tuple[int, ...]:
        """The 32-bit mapping entries (index << 16 | subindex << 8 | bit length)."""
        return tuple(field.entry for field in self.fields)


def comm_index(receive: bool, number: int) -> int:
    """The communication parameter object of RPDO / TPDO ``number``."""
    return (_od.RPDO_COMM_BASE if receive else _od.TPDO_COMM_BASE) + number - 1


def map_index(receive: bool, number: int) -> int:
    """The mapping parameter object of RPDO / TPDO ``number``."""
    return (_od.RPDO_MAP_BASE if receive else _od.TPDO_MAP_BASE) + number - 1


def capacity(eds: Eds, receive: bool, number: int) -> int:
    """How many objects the EDS lets the PDO map (its mapping sub-indices 1..n)."""
    return len([s for s in subindices(eds.od, map_index(receive, number)) if s > 0])


def existing_objects(eds: Eds, receive: bool, number: int) -> tuple[tuple[int, int, int], ...]:
    """The EDS's default mapping of a PDO: ``(index, subindex, bits)`` per entry."""
    mapping = map_index(receive, number)
    count = eds.default(mapping, 0)
    if count is None:  # some files leave sub 0 without a default: count the non-zero entries
        count = sum(
            1 for s in range(1, capacity(eds, receive, number) + 1) if eds.default(mapping, s)
        )
    out = []
    for sub in range(1, count + 1):
        entry = eds.default(mapping, sub) or 0
        out.append((entry >> 16, (entry >> 8) & 0xFF, entry & 0xFF))
    return tuple(out)


def field_problem(
    eds: Eds, index: int, subindex: int, receive: bool, bits: int | None = None
) -> tuple[Field | None, str]:
    """The field of ``index:subindex`` in an RPDO (``receive``) or TPDO, or why it cannot be.

    Returns:
        ``(field, "")`` when the object can be mapped, else ``(None, reason)``.
    """
    label = f"object {_od.describe_object(index, subindex)}"
    if index in DUMMY_INDICES:
        if eds.variable(index, 0) is None:
            return None, (
                f"dummy entry 0x{index:04X}:00 ({type_name(index)}): the "
                f"device does not take it ([DummyUsage] Dummy{index:04d}=0 in its EDS)"
            )
        return Field(index, 0, index, BIT_LENGTHS[index]), ""
    var = eds.variable(index, subindex)
    if var is None:
        return None, f"{label} is not in the EDS; remove it from the PDO or use another EDS"
    if not var.pdo_mappable:
        return None, f"{label} is not PDO-mappable (PDOMapping=0 in the EDS)"
    if receive and not var.writable:
        return (
            None,
            f"{label} is read-only ({var.access_type}); an RPDO carries what the master writes",
        )
    if not receive and not var.readable:
        return None, f"{label} is write-only; a TPDO carries what the device reads out"
    length = bit_length(var.data_type)
    if length is None:
        return None, (
            f"{label} has data type {type_name(var.data_type)}, which no PDO carries here "
            "(only BOOLEAN, integers of 8..64 bits and REAL32/64)"
        )
    if bits is not None and bits != length:
        return None, f"{label} is {length} bits ({type_name(var.data_type)}), mapped with {bits}"
    if eds.granularity and length % eds.granularity:
        return None, (
            f"{label} is a {length}-bit {type_name(var.data_type)} but the device maps whole "
            f"{eds.granularity}-bit units only (Granularity={eds.granularity} in its EDS)"
        )
    return Field(index, subindex, var.data_type or 0, length), ""


def pdo_layout(eds: Eds, node: NodeConfig, pdo: PdoConfig, receive: bool, source: str) -> PdoLayout:
    """The byte layout of one of the node's PDOs.

    Raises:
        ConfigError: the device has no such PDO, cannot map an object, its
            mapping is full or fixed, or the PDO needs more than 8 bytes.
    """
    kind = "RPDO" if receive else "TPDO"
    where = pdo.path or f"$.nodes.{node.name}.{kind.lower()}"

    def fail(reason: str) -> NoReturn:
        _schema.fail(ConfigError, source, where, f"{eds.name}: {reason}")

    comm, mapping = comm_index(receive, pdo.number), map_index(receive, pdo.number)
    for index in (comm, mapping):
        if index not in eds.od:
            fail(
                f"the EDS has no object 0x{index:04X}, so the device has no {kind}{pdo.number}; "
                f"use a {kind} number it has"
            )
    room = capacity(eds, receive, pdo.number)
    if len(pdo.objects) > room:
        fail(
            f"{kind}{pdo.number} maps at most {room} object{'s' if room != 1 else ''} (0x{mapping:04X} "
            f"has sub-indices 1..{room} in the EDS) but the rig maps {len(pdo.objects)}; "
            f"move {'some' if len(pdo.objects) - room > 1 else 'one'} to another {kind}"
        )
    if not pdo.existing:
        count = eds.variable(mapping, 0)
        if count is not None and not count.writable:
            fail(
                f"the mapping of {kind}{pdo.number} is fixed (0x{mapping:04X}:00 is "
                f"{count.access_type}); set use_existing_mapping: true to use it as it is"
            )
    fields = []
    for index, sub in pdo.objects:
        field, reason = field_problem(eds, index, sub, receive)
        if field is None:
            fail(reason)
        fields.append(field)
    bits = sum(f.bits for f in fields)
    if bits > FRAME_BITS:
        fail(
            f"the mapped objects need {(bits + 7) // 8} bytes ({bits} bits) but a classic CAN "
            "frame carries 8; move objects to another PDO"
        )
    return PdoLayout(
        number=pdo.number,
        cob_id=pdo.cob_id,
        objects=pdo.objects,
        codec=make_codec(fields),
        fields=tuple(fields),
        existing=pdo.existing,
    )


def pdo_layouts(
    eds: Eds, node: NodeConfig, receive: bool, source: str = "<rig>"
) -> tuple[PdoLayout, ...]:
    """The byte layouts of the node's RPDOs (``receive``) or TPDOs (see :func:`pdo_layout`)."""
    pdos = node.rpdos if receive else node.tpdos
    return tuple(pdo_layout(eds, node, pdo, receive, source) for pdo in pdos)


def is_float(field: Field) -> bool:
    """Whether a field carries a REAL32 / REAL64."""
    return field.data_type in (dt.REAL32, dt.REAL64)
