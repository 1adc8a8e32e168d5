"""A generic codec between frozen dataclass messages and JSON, with JSON schemas.

Used by recording (MCAP ``json`` message encoding, ``jsonschema`` schemas) so
that recordings open in the ecosystem's tools (Foxglove, ``mcap`` CLI). The
rules are data-only: nothing is evaluated or unpickled when decoding.

* floats, ints, strings, bools map to JSON scalars; floats are written with
  Python's shortest round-trip repr, so decoding gives the identical float;
* tuples (``Vec3``, ``Quat``, regions) map to arrays and back to tuples, as
  the field's type hint says;
* a form (anything with ``to_dict()``) maps to its dict, restored with
  :func:`visurf.forms.form_from_dict` (recognised by ``"format": "visurf.form"``);
* numpy arrays and scalars are written as lists / numbers.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import types
import typing
from collections.abc import Iterable
from typing import Any

from visurf import messages
from visurf.errors import RecordingError
from visurf.forms import BSplineCurve, BSplineSurface
from visurf.forms._serialize import form_json

logger = logging.getLogger(__name__)

FORM_FORMAT_TAG = "visurf.form"


def message_types() -> tuple[type, ...]:
    """Every dataclass message defined in :mod:`visurf.messages`, in definition order."""
    return tuple(
        obj
        for obj in vars(messages).values()
        if isinstance(obj, type)
        and dataclasses.is_dataclass(obj)
        and obj.__module__ == messages.__name__
    )


def _to_json(value: Any, raw: dict[str, str] | None = None) -> Any:
    """The JSON value of ``value``; forms go into ``raw`` as ready text behind a placeholder."""
    if value is None or isinstance(value, bool | int | str):
        return value
    if isinstance(value, float):
        return float(value)
    if isinstance(value, tuple | list):
        return [_to_json(v, raw) for v in value]
    if isinstance(value, dict):
        return {str(k): _to_json(v, raw) for k, v in value.items()}
    if raw is not None and isinstance(value, BSplineCurve | BSplineSurface):
        key = f"\x00form{len(raw)}\x00"
        raw[key] = form_json(value)  # made once per form value, maybe by a worker
        return key
    if hasattr(value, "to_dict"):
        return _to_json(value.to_dict(), raw)
    if hasattr(value, "tolist"):  # numpy arrays and scalars
        return _to_json(value.tolist())
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: _to_json(getattr(value, f.name), raw) for f in dataclasses.fields(value)}
    raise TypeError(f"cannot encode {type(value).__name__} as JSON")


def _from_json(value: Any, hint: Any) -> Any:
    origin = typing.get_origin(hint)
    if hint is Any or hint is object:
        if isinstance(value, dict) and value.get("format") == FORM_FORMAT_TAG:
            from visurf.forms import form_from_dict

            return form_from_dict(value)
        return value
    if origin is tuple:
        args = typing.get_args(hint)
        if not isinstance(value, list):
            raise TypeError(f"expected an array, got {type(value).__name__}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_from_json(v, args[0]) for v in value)
        if len(args) != len(value):
            raise ValueError(f"expected {len(args)} items, got {len(value)}")
        return tuple(_from_json(v, a) for v, a in zip(value, args, strict=True))
    if origin in (typing.Union, types.UnionType):
        if value is None:
            return None
        members = [a for a in typing.get_args(hint) if a is not type(None)]
        return _from_json(value, members[0]) if len(members) == 1 else value
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise TypeError(f"expected a number, got {type(value).__name__}")
        return float(value)
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise TypeError(f"expected an integer, got {type(value).__name__}")
        return value
    if hint in (str, bool):
        if not isinstance(value, hint):
            raise TypeError(f"expected {hint.__name__}, got {type(value).__name__}")
        return value
    if origin is dict or hint is dict:
        if not isinstance(value, dict):
            raise TypeError(f"expected an object, got {type(value).__name__}")
        return value
    if isinstance(hint, type) and dataclasses.is_dataclass(hint):
        return _decode_fields(hint, value)
    return value


def _decode_fields(cls: type, data: Any) -> Any:
    if not isinstance(data, dict):
        raise TypeError(f"{cls.__name__}: expected an object, got {type(data).__name__}")
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - names)
    if unknown:
        raise ValueError(f"{cls.__name__}: unknown fields {unknown}")
    kwargs = {}
    for name, raw in data.items():
        try:
            kwargs[name] = _from_json(raw, hints[name])
        except (TypeError, ValueError) as err:
            raise ValueError(f"{cls.__name__}.{name}: {err}") from err
    return cls(**kwargs)


def _schema_for(hint: Any) -> dict[str, Any]:
    origin = typing.get_origin(hint)
    if hint is float:
        return {"type": "number"}
    if hint is int:
        return {"type": "integer"}
    if hint is str:
        return {"type": "string"}
    if hint is bool:
        return {"type": "boolean"}
    if origin is tuple:
        args = typing.get_args(hint)
        if len(args) == 2 and args[1] is Ellipsis:
            return {"type": "array", "items": _schema_for(args[0])}
        return {
            "type": "array",
            "prefixItems": [_schema_for(a) for a in args],
            "minItems": len(args),
            "maxItems": len(args),
        }
    if origin is dict or hint is dict:
        return {"type": "object"}
    if origin in (typing.Union, types.UnionType):
        return {"anyOf": [_schema_for(a) for a in typing.get_args(hint)]}
    if hint is type(None):
        return {"type": "null"}
    return {}


class MessageCodec:
    """Encodes and decodes a known set of message classes by name.

    Args:
        types_: the message classes (default: every class in :mod:`visurf.messages`).
    """

    def __init__(self, types_: Iterable[type] | None = None) -> None:
        self._types: dict[str, type] = {}
        for cls in types_ if types_ is not None else message_types():
            if not dataclasses.is_dataclass(cls):
                raise TypeError(f"{cls!r} is not a dataclass message")
            self._types[cls.__name__] = cls

    def type_names(self) -> list[str]:
        """Names of the known message classes."""
        return sorted(self._types)

    def knows(self, cls: type) -> bool:
        """Whether ``cls`` is one of the codec's message classes."""
        return self._types.get(cls.__name__) is cls

    def lookup(self, name: str) -> type:
        """The message class called ``name``.

        Raises:
            RecordingError: if unknown, naming the known ones.
        """
        try:
            return self._types[name]
        except KeyError:
            raise RecordingError(
                f"unknown message type {name!r}; known: {', '.join(self.type_names())}"
            ) from None

    def encode(self, message: Any) -> bytes:
        """Return ``message`` as compact JSON bytes.

        Raises:
            RecordingError: if the message holds a value JSON cannot carry (NaN,
                an unknown object).
        """
        try:
            raw: dict[str, str] = {}
            text = json.dumps(_to_json(message, raw), separators=(",", ":"), allow_nan=False)
            for key, form_text in raw.items():
                text = text.replace(json.dumps(key), form_text, 1)
            return text.encode()
        except (TypeError, ValueError) as err:
            raise RecordingError(f"cannot encode {type(message).__name__}: {err}") from err

    def decode(self, type_name: str, data: bytes) -> Any:
        """Rebuild a message of class ``type_name`` from JSON bytes.

        Raises:
            RecordingError: if the type is unknown or the data does not fit it.
        """
        cls = self.lookup(type_name)
        try:
            return _decode_fields(cls, json.loads(data))
        except (TypeError, ValueError) as err:
            raise RecordingError(f"cannot decode a {type_name}: {err}") from err

    def schema(self, cls: type) -> dict[str, Any]:
        """A JSON schema (draft 2020-12) for message class ``cls``."""
        hints = typing.get_type_hints(cls)
        props = {}
        required = []
        for f in dataclasses.fields(cls):
            prop = _schema_for(hints[f.name])
            if f.name == "form":
                prop = {"type": "object", "description": "form.to_dict() (visurf.form format)"}
            props[f.name] = prop
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                required.append(f.name)
        doc = (cls.__doc__ or "").strip().splitlines()
        return {
            "$schema": "https://json-schema.org/draft/2020-12/schema",
            "title": cls.__name__,
            "description": doc[0] if doc else "",
            "type": "object",
            "properties": props,
            "required": required,
            "additionalProperties": False,
        }
