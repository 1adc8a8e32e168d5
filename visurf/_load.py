"""The one way a user's file is read: regular files only, a size cap per kind, UTF-8, bounded data.

Every file a user hands ViSurf (launch file, rig file, EDS, form, process,
experiment spec, recording) comes in through :func:`check_file` and, for the
text kinds, :func:`read_text` and :func:`load_data`. What they refuse, each
with one line naming the file, what is wrong and what to do:

* anything but a regular file: a folder, a FIFO (reading it would wait for a
  writer forever), a device such as ``/dev/zero`` (endless), a socket;
* a file over its kind's size cap (:class:`FileKind`), or one that cannot be
  read (``/proc`` files that fail with EIO included);
* bytes that are not UTF-8 (UTF-16, Latin-1, a pickle, binary garbage);
* data nested deeper than :data:`MAX_DEPTH` levels, or with more than
  :data:`MAX_VALUES` values, counted *after* YAML aliases are expanded (an
  alias bomb is refused before it is built, and the count needs no expansion).

YAML is read with libyaml's C loader when it is there (about ten times the
pure-Python parser's speed); only YAML's safe subset is ever constructed.
"""

from __future__ import annotations

import json
import math
import os
import stat
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

#: The deepest nesting of lists and mappings a file may have.
MAX_DEPTH = 64
#: The most values (scalars, lists, mappings) a file's data may hold, aliases expanded.
MAX_VALUES = 2_000_000

_MB = 1 << 20


@dataclass(frozen=True, slots=True)
class FileKind:
    """What a kind of user file is called and how large it may be.

    Attributes:
        noun: its name in messages ("launch file").
        max_bytes: the largest file accepted, bytes.
    """

    noun: str
    max_bytes: int

    def cap(self) -> str:
        """The size cap, for messages (``"4 MB"``)."""
        return f"{self.max_bytes / _MB:g} MB"


LAUNCH = FileKind("launch file", 1 * _MB)
RIG = FileKind("rig file", 4 * _MB)
EDS = FileKind("EDS file", 4 * _MB)
FORM = FileKind("form file", 512 * _MB)
PROCESS = FileKind("process file", 256 * _MB)
EXPERIMENT = FileKind("experiment spec", 1 * _MB)
RECORDING = FileKind("recording", 64 * 1024 * _MB)

_FILE_TYPES = (
    (stat.S_ISDIR, "a folder"),
    (stat.S_ISFIFO, "a FIFO, which would be read until somebody writes to it"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
)


def check_file(path: str | os.PathLike[str], kind: FileKind, error: type[Exception]) -> Path:
    """``path`` if it names a regular file within ``kind``'s size cap.

    Raises:
        Exception: ``error`` (the caller's class) with one line otherwise.
    """
    p = Path(path)
    try:
        info = p.stat()
    except FileNotFoundError:
        raise error(f"{p}: cannot read {kind.noun}: no such file; check the path") from None
    except OSError as err:
        raise error(f"{p}: cannot read {kind.noun}: {err.strerror or err}") from err
    if not stat.S_ISREG(info.st_mode):
        what = next((name for test, name in _FILE_TYPES if test(info.st_mode)), "not a file")
        raise error(f"{p}: is {what}, not a {kind.noun}; give the path of a regular file")
    if info.st_size > kind.max_bytes:
        raise error(
            f"{p}: {info.st_size / _MB:.1f} MB is more than a {kind.noun} may be "
            f"({kind.cap()}); is this the right file?"
        )
    return p


def read_bytes(path: str | os.PathLike[str], kind: FileKind, error: type[Exception]) -> bytes:
    """The bytes of a checked file (see :func:`check_file`), at most ``kind.max_bytes``.

    Raises:
        Exception: ``error`` with one line: not a regular file, too large, unreadable.
    """
    p = check_file(path, kind, error)
    try:
        with p.open("rb") as fh:
            data = fh.read(kind.max_bytes + 1)  # a file can grow (or lie, like /proc) after stat
    except OSError as err:
        raise error(f"{p}: cannot read {kind.noun}: {err.strerror or err}") from err
    if len(data) > kind.max_bytes:
        raise error(f"{p}: more than a {kind.noun} may be ({kind.cap()}); is this the right file?")
    return data


def read_text(path: str | os.PathLike[str], kind: FileKind, error: type[Exception]) -> str:
    """A checked file's text, decoded as UTF-8 (a BOM is allowed).

    Raises:
        Exception: ``error`` with one line, also for bytes that are not UTF-8.
    """
    data = read_bytes(path, kind, error)
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        line = data.count(b"\n", 0, err.start) + 1
        hint = " (it looks like UTF-16)" if data[:2] in (b"\xff\xfe", b"\xfe\xff") else ""
        raise error(
            f"{path}: not UTF-8 text: byte 0x{data[err.start]:02X} at line {line}{hint}; "
            f"save the {kind.noun} as UTF-8"
        ) from None


def load_data(
    path: str | os.PathLike[str],
    kind: FileKind,
    error: type[Exception],
    *,
    syntax: str | None = None,
) -> Any:
    """Read and parse a checked TOML, YAML or JSON file into bounded plain data.

    Args:
        path: the file.
        kind: its kind (noun and size cap).
        error: the caller's error class.
        syntax: ``"toml"``, ``"yaml"`` or ``"json"``; default by the file's suffix.

    Raises:
        Exception: ``error`` with one line: see the module docstring, and a
            syntax error with its line.
    """
    text = read_text(path, kind, error)
    syntax = syntax or _syntax_of(Path(path), kind, error)
    if syntax == "yaml":
        return _load_yaml(text, str(path), error)
    try:
        if syntax == "toml":
            data = tomllib.loads(text)
        else:
            data = json.loads(text, parse_constant=_no_constant)
    except (tomllib.TOMLDecodeError, json.JSONDecodeError, ValueError) as err:
        raise error(f"{path}: not valid {syntax.upper()}, syntax error: {_one_line(err)}") from err
    except RecursionError:
        raise error(_too_deep(path)) from None
    check_data(data, str(path), error)
    return data


def check_data(data: Any, source: str, error: type[Exception]) -> None:
    """Refuse data nested deeper than :data:`MAX_DEPTH` or larger than :data:`MAX_VALUES`.

    Walks without recursion, so any parsed data can be checked.
    """
    stack: list[tuple[Any, int]] = [(data, 1)]
    count = 0
    while stack:
        value, depth = stack.pop()
        count += 1
        if count > MAX_VALUES:
            raise error(f"{source}: more than {MAX_VALUES:,} values; is this the right file?")
        if isinstance(value, dict | list | tuple):
            if depth > MAX_DEPTH:
                raise error(_too_deep(source))
            children = value.values() if isinstance(value, dict) else value
            stack.extend((child, depth + 1) for child in children)


def _syntax_of(path: Path, kind: FileKind, error: type[Exception]) -> str:
    suffix = path.suffix.lower()
    if suffix == ".toml":
        return "toml"
    if suffix in (".yaml", ".yml"):
        return "yaml"
    if suffix == ".json":
        return "json"
    raise error(
        f"{path}: a {kind.noun} is .toml, .yaml, .yml or .json, not {suffix or 'no suffix'!r}"
    )


def _no_constant(name: str) -> float:
    raise ValueError(f"{name} is not a number JSON allows; write a finite number")


def _too_deep(source: str | os.PathLike[str]) -> str:
    return f"{source}: nested deeper than {MAX_DEPTH} levels; is this the right file?"


_YamlLoader: Any = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def _load_yaml(text: str, source: str, error: type[Exception]) -> Any:
    """YAML's safe subset, checked on the node graph before anything is built."""
    loader = _YamlLoader(text)
    try:
        try:
            node = loader.get_single_node()
        except yaml.YAMLError as err:
            if "nesting depth" in str(err):  # libyaml's own bound, below ours or above
                raise error(_too_deep(source)) from None
            raise error(f"{source}: not valid YAML, syntax error: {_one_line(err)}") from err
        except RecursionError:
            raise error(_too_deep(source)) from None
        if node is None:
            return None
        _check_yaml_nodes(node, source, error)
        try:
            return loader.construct_document(node)
        except yaml.YAMLError as err:
            raise error(f"{source}: not valid YAML: {_one_line(err)}") from err
    finally:
        loader.dispose()


def _check_yaml_nodes(root: yaml.Node, source: str, error: type[Exception]) -> None:
    """Depth and expanded value count of a YAML node graph, without expanding it.

    An alias is the same node object as its anchor, so the expanded size of a
    node is computed once per node (memoized), bottom-up, iteratively; a node
    that contains itself (a recursive alias) is refused.
    """
    size: dict[int, float] = {}
    depth: dict[int, int] = {}
    on_path: set[int] = set()
    stack: list[tuple[yaml.Node, bool]] = [(root, False)]
    while stack:
        node, done = stack.pop()
        key = id(node)
        if done:
            on_path.discard(key)
            kids = _children(node)
            size[key] = 1.0 + math.fsum(size[id(k)] for k in kids)
            depth[key] = 1 + max((depth[id(k)] for k in kids), default=0)
            if depth[key] > MAX_DEPTH:
                raise error(_too_deep(source))
            if size[key] > MAX_VALUES:
                raise error(
                    f"{source}: the YAML expands to more than {MAX_VALUES:,} values (aliases "
                    "repeat their anchors' values); write the values out or use fewer aliases"
                )
            continue
        if key in size:
            continue
        if key in on_path:
            raise error(f"{source}: a YAML alias refers to a value that contains it")
        on_path.add(key)
        stack.append((node, True))
        stack.extend((child, False) for child in _children(node) if id(child) not in size)


def _one_line(err: Exception) -> str:
    return " ".join(str(err).split())


def _children(node: yaml.Node) -> list[yaml.Node]:
    if isinstance(node, yaml.SequenceNode):
        return list(node.value)
    if isinstance(node, yaml.MappingNode):
        return [item for pair in node.value for item in pair]
    return []
