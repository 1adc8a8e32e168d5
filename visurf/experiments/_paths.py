"""Parameter paths of an experiment's axes: ``steps[*].tool.radius_m``, ``forms.plate.hardness_n``.

A path is keys joined by dots; a key may carry selectors in brackets::

    steps[*].tool.radius_m          every step's tool
    steps[2].loci.offset_m          the third step
    steps[kind=curving].tool        the steps whose tool is a curving tool
    forms.plate.hardness_n          the form whose id is "plate" (in a list, a
                                    plain key names the element by id or name)
    params."/hand/stiffness_n_per_m"  a quoted key holds any characters

:func:`parse_path` makes the tokens; :func:`set_in` sets a value at a path in
plain data (parsed TOML / JSON), every element a selector matches.
"""

from __future__ import annotations

import copy
import re
from collections.abc import Iterator, Mapping, MutableMapping, MutableSequence
from dataclasses import dataclass
from typing import Any

_NAME = r"[A-Za-z_][A-Za-z0-9_\-]*"
_SEGMENT = re.compile(rf'(?:(?P<name>{_NAME})|"(?P<quoted>[^"]+)")(?P<sel>(?:\[[^\]]*\])*)')
_SELECTOR = re.compile(r"\[([^\]]*)\]")
_MATCH = re.compile(rf"^({_NAME})=(.+)$")

#: In a list, a plain key names the element whose field of one of these names equals it.
NAMING_FIELDS = ("id", "name")


@dataclass(frozen=True, slots=True)
class Key:
    """A mapping key (or, in a list, the element named so)."""

    name: str


@dataclass(frozen=True, slots=True)
class Index:
    """A list element by position (negative counts from the end)."""

    index: int


@dataclass(frozen=True, slots=True)
class All:
    """Every element of a list."""


@dataclass(frozen=True, slots=True)
class Match:
    """The elements of a list whose ``field`` (anywhere one level down) is ``value``."""

    field: str
    value: str


Token = Key | Index | All | Match


def parse_path(text: str) -> tuple[Token, ...]:
    """The tokens of a parameter path.

    Raises:
        ValueError: for a path that does not parse, naming where.
    """
    if not isinstance(text, str) or not text:
        raise ValueError("a parameter path is a non-empty string like 'steps[*].tool.radius_m'")
    tokens: list[Token] = []
    pos = 0
    while True:
        m = _SEGMENT.match(text, pos)
        if m is None:
            raise ValueError(
                f"cannot read path {text!r} at character {pos + 1}: expected a key "
                "(letters, digits, _ -) or a quoted key"
            )
        tokens.append(Key(m.group("name") or m.group("quoted")))
        for raw in _SELECTOR.findall(m.group("sel")):
            tokens.append(_selector(raw.strip(), text))
        pos = m.end()
        if pos == len(text):
            return tuple(tokens)
        if text[pos] != ".":
            raise ValueError(f"cannot read path {text!r} at character {pos + 1}: expected '.'")
        pos += 1


def _selector(raw: str, text: str) -> Token:
    if raw == "*":
        return All()
    if re.fullmatch(r"-?\d+", raw):
        return Index(int(raw))
    m = _MATCH.match(raw)
    if m:
        return Match(m.group(1), m.group(2).strip().strip('"'))
    raise ValueError(
        f"path {text!r}: selector [{raw}] must be [*], [N] or [field=value], e.g. [kind=trowel]"
    )


def format_path(tokens: tuple[Token, ...]) -> str:
    """The text of a path (what :func:`parse_path` reads back)."""
    out = ""
    for t in tokens:
        if isinstance(t, Key):
            key = t.name if re.fullmatch(_NAME, t.name) else f'"{t.name}"'
            out += f".{key}" if out else key
        elif isinstance(t, Index):
            out += f"[{t.index}]"
        elif isinstance(t, All):
            out += "[*]"
        else:
            out += f"[{t.field}={t.value}]"
    return out


def _named(item: Any, name: str) -> bool:
    return isinstance(item, Mapping) and any(item.get(f) == name for f in NAMING_FIELDS)


def _matches(item: Any, token: Match) -> bool:
    if not isinstance(item, Mapping):
        return False
    if str(item.get(token.field)) == token.value:
        return True
    return any(
        isinstance(v, Mapping) and str(v.get(token.field)) == token.value for v in item.values()
    )


def _select(node: Any, token: Token, where: str) -> Iterator[tuple[Any, Any]]:
    """``(container, key)`` pairs a token picks in ``node``."""
    if isinstance(node, MutableSequence):
        if isinstance(token, All):
            yield from ((node, i) for i in range(len(node)))
            return
        if isinstance(token, Index):
            if not -len(node) <= token.index < len(node):
                raise ValueError(f"{where}: no element [{token.index}] (it has {len(node)})")
            yield node, token.index
            return
        if isinstance(token, Match):
            hits = [i for i, item in enumerate(node) if _matches(item, token)]
            if not hits:
                raise ValueError(f"{where}: no element has {token.field} = {token.value!r}")
            yield from ((node, i) for i in hits)
            return
        hits = [i for i, item in enumerate(node) if _named(item, token.name)]
        if not hits:
            known = [
                str(item.get(f))
                for item in node
                if isinstance(item, Mapping)
                for f in NAMING_FIELDS
                if f in item
            ]
            raise ValueError(
                f"{where}: no element named {token.name!r} (named: {', '.join(known) or 'none'})"
            )
        yield from ((node, i) for i in hits)
        return
    if isinstance(node, MutableMapping) and isinstance(token, Key):
        yield node, token.name
        return
    kind = "a table" if isinstance(node, Mapping) else type(node).__name__
    raise ValueError(f"{where}: {kind} here, which takes no {format_path((token,)) or 'key'}")


def set_in(data: Any, tokens: tuple[Token, ...], value: Any, *, create: bool = True) -> int:
    """Set ``value`` at the path in ``data`` (in place), at every element selected.

    A missing mapping key on the way is made a table when ``create`` (the
    schema that checks the data afterwards says whether the key is allowed).

    Returns:
        How many places were set.

    Raises:
        ValueError: a selector matches nothing, or the path runs into a value
            that is no table or list (names the path so far).
    """
    places = [data]
    for depth, token in enumerate(tokens):
        where = format_path(tokens[: depth + 1])
        last = depth == len(tokens) - 1
        nxt: list[Any] = []
        for node in places:
            for container, key in _select(node, token, where):
                if last:
                    container[key] = copy.deepcopy(value)
                    nxt.append(None)
                    continue
                if isinstance(container, MutableMapping) and key not in container:
                    if not create:
                        raise ValueError(f"{where}: no such key")
                    container[key] = {}
                nxt.append(container[key])
        places = nxt
    return len(places)
