"""Data into typed values with msgspec, and one line per problem naming file, path and reason.

Every file and message schema of ViSurf is a ``msgspec.Struct`` (launch
files, rig files, the haptics parameters, tool specs, messages). This module
converts plain data (parsed TOML, YAML or JSON) into those types with
:func:`convert` and, when the data does not fit, raises the caller's error
class with one line::

    demo.toml: $.tools[0].stiffness_n_per_m: expected a number >= 0, got "x"

The path is msgspec's JSON path; the reason is read off the type at that
path (:mod:`msgspec.inspect`), so it says what the key takes, and the value
found there. A check a type cannot express (one field against another, a
name against a list) raises ``ValueError`` in the Struct's ``__post_init__``
and its text is the reason; :func:`fail` makes the same line for a check
made after conversion.
"""

from __future__ import annotations

import json
import re
from collections.abc import Callable, Mapping, Sequence
from typing import Any, NoReturn

import msgspec
import msgspec.inspect as mi

#: Resolves a custom type at a path (a protocol a hook decodes) to the type
#: the value there is decoded as, or None: ``resolve(custom_type, value)``.
Resolver = Callable[[type, Any], Any]

_AT = re.compile(r" - at `(\$[^`]*)`")
_SEGMENT = re.compile(r"\.([^.\[]+)|\[(\d+|\.\.\.)\]")
_MISSING = object()


def convert(
    data: Any,
    type_: Any,
    *,
    source: str,
    path: str = "$",
    error: type[Exception],
    dec_hook: Callable[[type, Any], Any] | None = None,
    resolve: Resolver | None = None,
    noun: str = "key",
) -> Any:
    """``data`` as a ``type_`` value, or ``error`` with one line naming source, path and reason.

    Args:
        data: parsed data (dicts, lists, scalars).
        type_: the msgspec type (a Struct, or a union of tagged Structs).
        source: what the data came from, for the message (a file name).
        path: the JSON path of ``data`` in its source (``$.device.haptics``).
        error: the exception class to raise (``ConfigError``, ``RecordingError``...).
        dec_hook: msgspec's hook for the custom types in ``type_``.
        resolve: maps a custom type and its value to the type to describe it by.
        noun: what a mapping's entries are called: ``"key"`` (files) or ``"field"``.

    Raises:
        Exception: ``error``, for data that does not fit.
    """
    try:
        return msgspec.convert(data, type_, dec_hook=dec_hook)
    except msgspec.ValidationError as err:
        at, reason = explain(err, data, type_, resolve=resolve, noun=noun)
        raise error(f"{source}: {join(path, at)}: {reason}") from err


def fail(error: type[Exception], source: str, path: str, reason: str) -> NoReturn:
    """Raise ``error`` with the one-line format of :func:`convert`."""
    raise error(f"{source}: {path}: {reason}")


def join(base: str, relative: str) -> str:
    """JSON path ``relative`` (``$.a[0]``) below ``base`` (``$.x``): ``$.x.a[0]``."""
    return base + relative[1:]


def explain(
    err: msgspec.ValidationError,
    data: Any,
    type_: Any,
    *,
    resolve: Resolver | None = None,
    noun: str = "key",
) -> tuple[str, str]:
    """The JSON path and the reason of a msgspec validation error.

    Returns:
        ``(path, reason)``, the path starting with ``$``.
    """
    text = str(err)
    paths = _AT.findall(text)
    message = _AT.split(text, maxsplit=1)[0] if paths else text
    # a hook's own error comes first, the outer path last: join them outward in
    path = "$"
    for p in reversed(paths):
        path = join(path, p)
    field = re.match(r"^Object (contains unknown|missing required) field `([^`]+)`$", message)
    if field:
        path = f"{path}.{field.group(2)}"
    info = _type_at(mi.type_info(type_), data, path, resolve)
    if field and field.group(1) == "missing required":
        return path, "is required"
    if field:
        parent = _type_at(mi.type_info(type_), data, path.rsplit(".", 1)[0], resolve)
        allowed = _keys(parent)
        hint = f" (allowed here: {', '.join(allowed)})" if allowed else ""
        return path, f"unknown {noun}{hint}"
    if not re.match(r"^(Expected `|Invalid (enum )?value )", message):
        return path, message  # a __post_init__ check or a hook said it in its own words
    value = _value_at(data, path)
    wanted = describe(info, noun) if info is not None else _lower(message)
    if value is _MISSING:
        return path, f"expected {wanted}"
    return path, f"expected {wanted}, got {show(value)}"


def _lower(message: str) -> str:
    return message[0].lower() + message[1:] if message else message


def _segments(path: str) -> list[str | int | None]:
    out: list[str | int | None] = []
    for name, index in _SEGMENT.findall(path[1:]):
        if name:
            out.append(name)
        else:
            out.append(None if index == "..." else int(index))
    return out


def _value_at(data: Any, path: str) -> Any:
    node = data
    for seg in _segments(path):
        if isinstance(seg, str) and isinstance(node, Mapping) and seg in node:
            node = node[seg]
        elif isinstance(seg, int) and isinstance(node, Sequence) and not isinstance(node, str):
            if not -len(node) <= seg < len(node):
                return _MISSING
            node = node[seg]
        else:
            return _MISSING
    return node


def _unwrap(info: Any, value: Any, resolve: Resolver | None) -> Any:
    """The type info that describes ``value``: past optional and tagged unions.

    A :class:`msgspec.inspect.Metadata` with a description is kept (its words
    describe the value); one without is looked through.
    """
    while True:
        if isinstance(info, mi.Metadata):
            if (info.extra_json_schema or {}).get("description"):
                return info
            info = info.type
        elif isinstance(info, mi.UnionType):
            members = [t for t in info.types if not isinstance(t, mi.NoneType)]
            chosen = members[0] if len(members) == 1 else None
            if isinstance(value, Mapping):
                for t in members:
                    if not isinstance(t, mi.StructType) or t.tag_field is None:
                        continue
                    if value.get(t.tag_field) == t.tag:
                        chosen = t
            if chosen is None:
                return info
            info = chosen
        elif isinstance(info, mi.CustomType) and resolve is not None:
            resolved = resolve(info.cls, value)
            if resolved is None:
                return info
            info = mi.type_info(resolved)
        else:
            return info


def _type_at(info: Any, data: Any, path: str, resolve: Resolver | None) -> Any:
    node = data
    for seg in _segments(path):
        info = _unwrap(info, node, resolve)
        tags = _tags(info)
        if tags and seg == tags[0]:  # the tag of a tagged union none of whose tags matched
            return mi.LiteralType(tuple(tags[1:]))
        if isinstance(info, mi.StructType) and isinstance(seg, str):
            if seg == info.tag_field:
                return mi.LiteralType((info.tag,))
            found = next((f for f in info.fields if f.encode_name == seg), None)
            if found is None:
                return None
            info = found.type
        elif isinstance(info, mi.DictType):
            info = info.value_type
        elif isinstance(info, mi.ListType | mi.VarTupleType | mi.SetType | mi.FrozenSetType):
            info = info.item_type
        elif isinstance(info, mi.TupleType) and isinstance(seg, int):
            if not 0 <= seg < len(info.item_types):
                return None
            info = info.item_types[seg]
        else:
            return None
        node = _value_at(node, f"$.{seg}" if isinstance(seg, str) else f"$[{seg}]")
    return _unwrap(info, node, resolve)


def _tags(info: Any) -> list[Any]:
    """``[tag field, tag, tag, ...]`` of a tagged union, or []."""
    if not isinstance(info, mi.UnionType):
        return []
    members = [t for t in info.types if isinstance(t, mi.StructType) and t.tag_field is not None]
    if not members:
        return []
    return [members[0].tag_field, *(t.tag for t in members)]


def _keys(info: Any) -> list[str]:
    """The keys a table takes (a field named ``_x`` is set by code, not by a file)."""
    if isinstance(info, mi.StructType):
        return [f.encode_name for f in info.fields if not f.encode_name.startswith("_")]
    return []


def _bounds(info: Any) -> str:
    lo = (">=", info.ge) if info.ge is not None else (">", info.gt) if info.gt is not None else None
    hi = ("<=", info.le) if info.le is not None else ("<", info.lt) if info.lt is not None else None
    if lo and hi and lo[0] == ">=" and hi[0] == "<=":
        return f"in [{_num(lo[1])}, {_num(hi[1])}]"
    return " and ".join(f"{op} {_num(v)}" for op, v in (b for b in (lo, hi) if b is not None))


def _num(value: float) -> str:
    return str(int(value)) if float(value).is_integer() and abs(value) < 1e15 else repr(value)


def describe(info: Any, noun: str = "key") -> str:
    """What a type takes, in words: ``a number >= 0``, ``"wall" or "sim"``, ``an array of 3 numbers``."""
    table = "a table" if noun == "key" else "an object"
    if isinstance(info, mi.Metadata):
        # a type may say what it takes in words: Meta(description="a name without '/'")
        words = (info.extra_json_schema or {}).get("description")
        return str(words) if words else describe(info.type, noun)
    if isinstance(info, mi.FloatType | mi.IntType):
        word = "a number" if isinstance(info, mi.FloatType) else "an integer"
        bounds = _bounds(info)
        return f"{word} {bounds}" if bounds else word
    if isinstance(info, mi.BoolType):
        return "true or false"
    if isinstance(info, mi.StrType):
        if info.pattern is not None:
            return f"a string matching {info.pattern!r}"
        return "a non-empty string" if info.min_length else "a string"
    if isinstance(info, mi.LiteralType | mi.EnumType):
        values = [
            json.dumps(v)
            for v in (
                info.values if isinstance(info, mi.LiteralType) else [m.value for m in info.cls]
            )
        ]
        return values[0] if len(values) == 1 else f"{', '.join(values[:-1])} or {values[-1]}"
    if isinstance(info, mi.TupleType):
        items = [describe(t, noun) for t in info.item_types]
        if items and len(set(items)) == 1:
            return f"an array of {len(items)} {_plural(items[0])}"
        return f"an array [{', '.join(items)}]"
    if isinstance(info, mi.ListType | mi.VarTupleType | mi.SetType | mi.FrozenSetType):
        item = _plural(describe(info.item_type, noun))
        return f"a non-empty array of {item}" if info.min_length else f"an array of {item}"
    if isinstance(info, mi.DictType):
        return table
    if isinstance(info, mi.StructType):
        return table
    if isinstance(info, mi.UnionType):
        return " or ".join(describe(t, noun) for t in info.types)
    if isinstance(info, mi.NoneType):
        return "null"
    if isinstance(info, mi.CustomType):
        return f"a {info.cls.__name__}"
    return "a value of another type"


def _plural(words: str) -> str:
    for article in ("a ", "an "):
        if words.startswith(article):
            words = words[len(article) :]
            break
    head, _, tail = words.partition(" ")
    head = head if head.endswith("s") or head == "true" else head + "s"
    return f"{head} {tail}".strip()


def show(value: Any) -> str:
    """A value as the message shows it: JSON-like, cut at 60 characters."""
    try:
        text = json.dumps(value, default=str)
    except (TypeError, ValueError):
        text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."
