"""EDS import (through canopen), with errors that name file, section, key and reason.

The master and the simulated rig both read a node's EDS: the master to learn
the data type, access and limits of every object it maps or writes, the
simulator to build the device's object dictionary. canopen's importer reports
a bad value as ``invalid literal for int() with base 0: ''`` with no hint of
where, and drops some of what a master needs (the mapping ``Granularity`` in
bits). So a file is read twice: first by :func:`_lint` with the same
``configparser`` settings canopen uses, which checks every value canopen will
convert and says where a bad one is::

    drive.eds: [6040] DataType: 'word' is not a number; expected a data type index such as 0x0006

then by canopen. Empty *informational* numbers in ``[DeviceInfo]``
(``VendorNumber=``, ``ProductNumber=``, as some editors leave them) are not
errors: the identity a master checks is the device's 0x1018, which the rig
file may pin down; they are dropped with a warning before canopen sees them.
"""

from __future__ import annotations

import configparser
import copy
import io
import logging
import os
import re
from collections.abc import Callable
from dataclasses import dataclass
from typing import NoReturn

import canopen
from canopen import objectdictionary

from visurf._load import EDS, check_file
from visurf.errors import ConfigError

logger = logging.getLogger(__name__)

#: Access types CiA 306 allows (canopen lower-cases them).
ACCESS_TYPES = frozenset({"ro", "wo", "rw", "rwr", "rww", "const"})
#: [DeviceInfo] numbers that describe the device but drive nothing: empty is tolerated.
_INFORMATIONAL = frozenset({"VendorNumber", "ProductNumber", "RevisionNumber"})
#: [DeviceInfo] keys canopen converts with int(..., 0).
_DEVICE_INFO_NUMBERS = (
    "VendorNumber",
    "ProductNumber",
    "RevisionNumber",
    "SimpleBootUpMaster",
    "SimpleBootUpSlave",
    "Granularity",
    "DynamicChannelsSupported",
    "GroupMessaging",
    "NrOfRXPDO",
    "NrOfTXPDO",
    "LSS_Supported",
    *(f"BaudRate_{rate}" for rate in (10, 20, 50, 125, 250, 500, 800, 1000)),
)
_INDEX = re.compile(r"^[0-9A-Fa-f]{4}$")
_SUBINDEX = re.compile(r"^([0-9A-Fa-f]{4})[Ss]ub([0-9A-Fa-f]+)$")
_NAMES = re.compile(r"^([0-9A-Fa-f]{4})Name$")
_VAR, _DOMAIN, _ARRAY, _RECORD = 7, 2, 8, 9


@dataclass(frozen=True, slots=True)
class Eds:
    """An imported EDS file.

    Attributes:
        path: the file.
        od: canopen's object dictionary of it, ``$NODEID`` resolved.
        node_id: the node id ``$NODEID`` was resolved with.
        granularity: mapping granularity in bits (``[DeviceInfo] Granularity``):
            1 maps single bits, 8 whole bytes only, 0 a fixed mapping.
        warnings: what was tolerated on import, one line each.
    """

    path: str
    od: objectdictionary.ObjectDictionary
    node_id: int
    granularity: int = 8
    warnings: tuple[str, ...] = ()

    @property
    def name(self) -> str:
        """The file's base name, for messages."""
        return os.path.basename(self.path)

    def variable(self, index: int, subindex: int = 0) -> objectdictionary.ODVariable | None:
        """The variable at ``index:subindex``, or None when the EDS has none."""
        return od_variable(self.od, index, subindex)

    def default(self, index: int, subindex: int = 0) -> int | None:
        """The integer default of ``index:subindex``, or None when absent or not an integer."""
        return od_default(self.od, index, subindex)

    def for_node(self, node_id: int) -> Eds:
        """The same file for another node id (``$NODEID`` defaults moved)."""
        if node_id == self.node_id:
            return self
        od = copy.deepcopy(self.od)
        shift = node_id - self.node_id
        for var in _variables(od):
            if getattr(var, "relative", False) and isinstance(var.default, int):
                var.default += shift
        return Eds(self.path, od, node_id, self.granularity, self.warnings)


def _variables(od: objectdictionary.ObjectDictionary) -> list[objectdictionary.ODVariable]:
    out = []
    for obj in od.values():
        if isinstance(obj, objectdictionary.ODVariable):
            out.append(obj)
        else:
            out.extend(obj.values())
    return out


class EdsFiles:
    """EDS files read once each, for one load of a rig (nodes sharing a file share the read).

    Owned by whoever loads a rig (the rig loader, the master, the simulator);
    there is no module-level cache.
    """

    def __init__(self) -> None:
        self._read: dict[str, Eds] = {}

    def get(self, path: str, node_id: int) -> Eds:
        """The EDS at ``path`` for ``node_id``.

        Raises:
            ConfigError: see :func:`read_eds`.
        """
        first = self._read.get(path)
        if first is None:
            first = self._read[path] = read_eds(path, node_id)
        return first.for_node(node_id)


def read_eds(path: str, node_id: int) -> Eds:
    """Import an EDS file with canopen, after checking every value canopen converts.

    Args:
        path: the EDS file.
        node_id: the node id, which resolves ``$NODEID`` in default values.

    Raises:
        ConfigError: the file is missing or unreadable, or a value is malformed
            (the message names file, section, key and reason), or it defines no objects.
    """
    name = os.path.basename(path)
    if not os.path.exists(path):
        raise ConfigError(f"EDS file {path} does not exist; fix the node's 'eds' key")
    check_file(path, EDS, ConfigError)  # a regular file of sane size, not a FIFO or device
    parser = configparser.RawConfigParser(inline_comment_prefixes=(";",))
    parser.optionxform = str  # type: ignore[assignment, method-assign]
    try:
        with open(path, encoding="utf-8", errors="replace") as fh:
            parser.read_file(fh)
    except OSError as err:
        raise ConfigError(f"cannot read EDS file {path}: {err.strerror}") from err
    except configparser.Error as err:
        reason = str(err).replace("\n", " ")
        raise ConfigError(f"{name}: not an EDS file (an INI file of sections): {reason}") from err
    warnings = _lint(parser, name)
    granularity = _int(parser.get("DeviceInfo", "Granularity", fallback="8"), 8)
    text = io.StringIO()
    parser.write(text)
    text.seek(0)
    text.name = path  # canopen picks the importer by the file name's suffix
    try:
        od = canopen.import_od(text, node_id)
    except (configparser.Error, ValueError, KeyError, UnicodeDecodeError) as err:
        raise ConfigError(f"{name}: not a valid EDS file: {err}") from err
    if len(od) == 0:
        raise ConfigError(f"{name}: the EDS file defines no objects")
    for line in warnings:
        logger.warning("%s", line)
    return Eds(path, od, node_id, granularity, tuple(warnings))


def load_eds(path: str, node_id: int) -> objectdictionary.ObjectDictionary:
    """canopen's object dictionary of an EDS file (see :func:`read_eds`).

    Raises:
        ConfigError: the file is missing, unreadable or malformed.
    """
    return read_eds(path, node_id).od


def _int(text: str, fallback: int) -> int:
    try:
        return int(text, 0)
    except ValueError:
        return fallback


def _number(text: str) -> bool:
    value = text.replace(" ", "").upper()
    if not value:
        return False
    value = re.sub(r"\+?\$NODEID\+?", "", value) or "0"
    try:
        int(value, 0)
    except ValueError:
        return False
    return True


def _lint(parser: configparser.RawConfigParser, name: str) -> list[str]:
    """Check what canopen converts; fix what is harmless (returned as warnings).

    Raises:
        ConfigError: a value canopen would choke on, named by section and key.
    """

    def fail(section: str, key: str, reason: str) -> NoReturn:
        raise ConfigError(f"{name}: [{section}] {key}: {reason}")

    warnings: list[str] = []
    if parser.has_section("DeviceInfo"):
        for key in _DEVICE_INFO_NUMBERS:
            value = parser.get("DeviceInfo", key, fallback=None)
            if value is None or _number(value):
                continue
            if not value.strip():
                parser.remove_option("DeviceInfo", key)
                what = "describes the device only" if key in _INFORMATIONAL else "is optional"
                warnings.append(f"{name}: [DeviceInfo] {key} is empty; ignored (it {what})")
                continue
            fail("DeviceInfo", key, f"{value!r} is not a number")
    if parser.has_section("Comments"):
        lines = parser.get("Comments", "Lines", fallback="0")
        if not _number(lines):
            fail("Comments", "Lines", f"{lines!r} is not a number")
    for section in parser.sections():
        if section.lower() == "dummyusage":
            for i in range(1, 8):
                key = f"Dummy{i:04d}"
                value = parser.get(section, key, fallback=None)
                if value is None or not value.strip():
                    parser.set(section, key, "0")  # CiA 306: absent means not supported
                elif not _number(value):
                    fail(section, key, f"{value!r} is not 0 or 1")
        elif _INDEX.match(section):
            object_type = parser.get(section, "ObjectType", fallback="0x7")
            if not _number(object_type):
                fail(
                    section,
                    "ObjectType",
                    f"{object_type!r} is not 7 (VAR), 8 (ARRAY) or 9 (RECORD)",
                )
            if not parser.has_option(section, "ParameterName"):
                fail(section, "ParameterName", "is missing; every object needs a name")
            if int(object_type, 0) in (_VAR, _DOMAIN):
                _lint_variable(parser, section, fail)
        elif match := _SUBINDEX.match(section):
            parent = match.group(1).upper()
            if not any(s.upper() == parent for s in parser.sections()):
                fail(section, "(section)", f"has no parent object [{parent}]")
            if not parser.has_option(section, "ParameterName"):
                fail(section, "ParameterName", "is missing; every sub-object needs a name")
            _lint_variable(parser, section, fail)
        elif _NAMES.match(section):
            entries = parser.get(section, "NrOfEntries", fallback="")
            if not _number(entries):
                fail(section, "NrOfEntries", f"{entries!r} is not a number")
    return warnings


def _lint_variable(
    parser: configparser.RawConfigParser, section: str, fail: Callable[[str, str, str], NoReturn]
) -> None:
    data_type = parser.get(section, "DataType", fallback=None)
    if data_type is None:
        fail(section, "DataType", "is missing; a variable needs its data type (e.g. 0x0007)")
    elif not _number(data_type):
        fail(
            section,
            "DataType",
            f"{data_type!r} is not a number; expected a data type index such as 0x0006",
        )
    access = parser.get(section, "AccessType", fallback=None)
    if access is None:
        fail(section, "AccessType", "is missing; one of ro, wo, rw, rwr, rww, const")
    elif access.strip().lower() not in ACCESS_TYPES:
        fail(section, "AccessType", f"{access!r} is not one of ro, wo, rw, rwr, rww, const")
    mapping = parser.get(section, "PDOMapping", fallback="0")
    if not _number(mapping):
        fail(section, "PDOMapping", f"{mapping!r} is not 0 or 1")
    default = parser.get(section, "DefaultValue", fallback="")
    if default.strip() and data_type is not None and _number(data_type):
        kind = int(data_type, 0)
        numeric = kind in objectdictionary.INTEGER_TYPES or kind == objectdictionary.BOOLEAN
        if numeric and not _number(default):
            fail(section, "DefaultValue", f"{default!r} is not a number (an integer object)")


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


def subindices(od: objectdictionary.ObjectDictionary, index: int) -> list[int]:
    """The subindices ``od`` defines for ``index`` (``[0]`` for a plain variable, [] when absent)."""
    if index not in od:
        return []
    obj = od[index]
    if isinstance(obj, objectdictionary.ODVariable):
        return [0]
    return sorted(obj.subindices)
