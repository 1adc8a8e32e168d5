"""EDS import (through canopen) and the byte layout of every configured PDO.

The master and the simulated rig both read the node's EDS: the master to learn
the data type of each mapped object, the simulator to build its object
dictionary. A broken EDS or a mapping the EDS cannot carry is a
:class:`~visurf.errors.ConfigError` that says which file, which object and why.
"""

from __future__ import annotations

import configparser
import logging
import os
import struct
from dataclasses import dataclass

import canopen
from canopen import objectdictionary

from visurf._load import EDS, check_file
from visurf.errors import ConfigError

from . import _od
from ._rigfile import NodeConfig, PdoConfig

logger = logging.getLogger(__name__)

_FORMATS = {
    objectdictionary.BOOLEAN: "?",
    objectdictionary.INTEGER8: "b",
    objectdictionary.INTEGER16: "h",
    objectdictionary.INTEGER32: "i",
    objectdictionary.UNSIGNED8: "B",
    objectdictionary.UNSIGNED16: "H",
    objectdictionary.UNSIGNED32: "I",
}


@dataclass(frozen=True, slots=True)
class PdoLayout:
    """How one PDO's bytes map to objects.

    Attributes:
        number: PDO number, 1..4.
        cob_id: CAN identifier.
        objects: mapped objects ``(index, subindex)`` in frame order.
        codec: little-endian struct packing the objects in order.
    """

    number: int
    cob_id: int
    objects: tuple[tuple[int, int], ...]
    codec: struct.Struct

    @property
    def size_bytes(self) -> int:
        """Data length of the frame, bytes."""
        return self.codec.size

    def mapping_entries(self) -> tuple[int, ...]:
        """The 32-bit mapping entries (index << 16 | subindex << 8 | bit length)."""
        return tuple(
            (index << 16) | (sub << 8) | (8 * struct.calcsize("<" + fmt))
            for (index, sub), fmt in zip(self.objects, self.codec.format[1:], strict=True)
        )


def struct_format(var: objectdictionary.ODVariable) -> str:
    """The struct format character of a mappable variable.

    Raises:
        ValueError: the data type is not BOOLEAN or an 8/16/32-bit integer.
    """
    try:
        return _FORMATS[var.data_type]  # type: ignore[index]
    except KeyError:
        raise ValueError(
            f"data type 0x{var.data_type:04X} of {var.name} cannot be mapped by ViSurf"
        ) from None


def load_eds(path: str, node_id: int) -> objectdictionary.ObjectDictionary:
    """Import an EDS file with canopen and check it is usable.

    Args:
        path: the EDS file.
        node_id: the node id, which resolves ``$NODEID`` in default values.

    Raises:
        ConfigError: the file is missing or unreadable, or it is not an EDS.
    """
    if not os.path.exists(path):
        raise ConfigError(f"EDS file {path} does not exist; fix the node's 'eds' key")
    check_file(path, EDS, ConfigError)  # a regular file of sane size (canopen reads it)
    try:
        od = canopen.import_od(path, node_id)
    except (configparser.Error, ValueError, KeyError, UnicodeDecodeError) as err:
        raise ConfigError(f"{path}: not a valid EDS file: {err}") from err
    if len(od) == 0:
        raise ConfigError(f"{path}: the EDS file defines no objects")
    return od


def od_variable(
    od: objectdictionary.ObjectDictionary, index: int, subindex: int
) -> objectdictionary.ODVariable | None:
    """The variable at ``index:subindex`` of ``od``, or None when it has none."""
    if index not in od:
        return None
    obj = od[index]
    if isinstance(obj, objectdictionary.ODVariable):
        return obj if subindex == 0 else None
    return obj[subindex] if subindex in obj else None  # noqa: SIM401 - no .get on ODRecord


def od_default(od: objectdictionary.ObjectDictionary, index: int, subindex: int) -> int | None:
    """The EDS default of an integer variable, or None when absent."""
    var = od_variable(od, index, subindex)
    return None if var is None or not isinstance(var.default, int) else var.default


def required_objects(node: NodeConfig, mode: str) -> tuple[tuple[int, int], ...]:
    """Objects the EDS of ``node`` must define for the master to run it."""
    common = ((_od.PRODUCER_HEARTBEAT_TIME, 0), (_od.DEVICE_TYPE, 0))
    if node.role == "drive":
        target = _od.TARGET_VELOCITY if mode == "csv" else _od.TARGET_POSITION
        return (
            *common,
            (_od.CONTROLWORD, 0),
            (_od.STATUSWORD, 0),
            (_od.MODES_OF_OPERATION, 0),
            (_od.POSITION_ACTUAL_VALUE, 0),
            (target, 0),
        )
    return (*common, *_od.WRENCH_OBJECTS)


def check_od(od: objectdictionary.ObjectDictionary, node: NodeConfig, mode: str) -> None:
    """Check that the object dictionary has what the rig needs of this node.

    Raises:
        ConfigError: an object is missing; the message names it and the EDS.
    """
    for index, sub in required_objects(node, mode):
        if od_variable(od, index, sub) is None:
            raise ConfigError(
                f"{node.eds_path}: node {node.name} needs object "
                f"{_od.object_label(index, sub)} (0x{index:04X}:{sub:02X}) but the EDS lacks it; "
                "use an EDS that defines it or pick another node role"
            )


def pdo_layouts(
    od: objectdictionary.ObjectDictionary, node: NodeConfig, receive: bool
) -> tuple[PdoLayout, ...]:
    """The byte layouts of the node's RPDOs (``receive``) or TPDOs, checked against the EDS.

    Raises:
        ConfigError: an object is missing, not PDO-mappable, of an unsupported type
            or wrong access, the PDO exceeds 8 bytes, or the EDS has no such PDO.
    """
    pdos = node.rpdos if receive else node.tpdos
    return tuple(_layout(od, node, pdo, receive) for pdo in pdos)


def _layout(
    od: objectdictionary.ObjectDictionary, node: NodeConfig, pdo: PdoConfig, receive: bool
) -> PdoLayout:
    kind = "RPDO" if receive else "TPDO"
    where = f"{node.eds_path}: node {node.name} {kind}{pdo.number}"
    comm = (_od.RPDO_COMM_BASE if receive else _od.TPDO_COMM_BASE) + pdo.number - 1
    mapping = (_od.RPDO_MAP_BASE if receive else _od.TPDO_MAP_BASE) + pdo.number - 1
    for index in (comm, mapping):
        if index not in od:
            raise ConfigError(
                f"{where}: the EDS has no object 0x{index:04X}, so the device has no {kind}"
                f"{pdo.number}; use fewer {kind}s in the rig file"
            )
    fmt = "<"
    for index, sub in pdo.objects:
        label = _od.object_label(index, sub)
        var = od_variable(od, index, sub)
        if var is None:
            raise ConfigError(f"{where}: object {label} is not in the EDS; remove it from the PDO")
        if not var.pdo_mappable:
            raise ConfigError(f"{where}: object {label} is not PDO-mappable (PDOMapping=0)")
        if receive and not var.writable:
            raise ConfigError(f"{where}: object {label} is read-only and cannot be in an RPDO")
        if not receive and not var.readable:
            raise ConfigError(f"{where}: object {label} is write-only and cannot be in a TPDO")
        if var.data_type not in _FORMATS:
            raise ConfigError(
                f"{where}: object {label} has data type 0x{var.data_type:04X}; "
                "only BOOLEAN and 8/16/32-bit integers can be mapped"
            )
        fmt += _FORMATS[var.data_type]
    codec = struct.Struct(fmt)
    if codec.size > 8:
        raise ConfigError(
            f"{where}: the mapped objects need {codec.size} bytes but a classic CAN frame "
            "carries 8; move objects to another PDO"
        )
    return PdoLayout(number=pdo.number, cob_id=pdo.cob_id, objects=pdo.objects, codec=codec)
