"""The message codec: every :mod:`visurf.messages` type as JSON (with its JSON schema) and MessagePack.

One schema library serves files, messages and the wire: the messages are
``msgspec.Struct`` classes, so msgspec encodes and decodes them, and
:func:`msgspec.json.schema` gives the JSON schema of each.

* JSON (:meth:`MessageCodec.encode` / :meth:`~MessageCodec.decode`): the MCAP
  recordings' ``json`` message encoding, one ``jsonschema`` per type, so
  Foxglove and the ``mcap`` CLI open them. Floats round-trip exactly; NaN and
  infinity are refused (JSON has no such numbers).
* MessagePack (:meth:`MessageCodec.encode_wire` / :meth:`~MessageCodec.decode_wire`):
  the compact encoding for a transport between processes. Each message is an
  envelope ``[type name, schema version, payload]``; a type this side does not
  know, another schema version, or a type the receiver did not expect is
  refused with a :class:`~visurf.errors.WireError` naming it.

The two custom field types are rebuilt as data, never executed or unpickled:
a form (:class:`visurf.typing.FormLike`) travels as its ``visurf.form``
mapping and is rebuilt with :func:`visurf.forms.form_from_dict` (every check
of a form file applies); in JSON the mapping is the form's own text, made once
per form value (:func:`visurf.forms.form_json`, maybe by the deform worker);
in MessagePack its control points and weights go as packed little-endian
float64 bytes with their shape (``{"f8": bytes, "shape": [...]}``), checked
against each other before the form's own checks: a 40 kB net costs a few
microseconds instead of a list of lists each way (measured: encode 1.2 ms and
decode 2.1 ms for a 38x38 net on this busy 2-core machine, as lists);
a tool spec (:class:`visurf.typing.ToolSpecLike`) travels tagged with its
``kind`` and is rebuilt by the codec's tool registry.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Iterable
from typing import Any

import msgspec
import numpy as np

from visurf import _schema, messages
from visurf.errors import FormatError, RecordingError, WireError
from visurf.forms import (
    FORM_FORMAT,
    FORM_VERSION,
    BSplineCurve,
    BSplineSurface,
    form_from_dict,
    form_json,
)
from visurf.tools import ToolRegistry, default_registry
from visurf.typing import FormLike, ToolSpecLike

logger = logging.getLogger(__name__)

JSON_SCHEMA_DRAFT = "https://json-schema.org/draft/2020-12/schema"


def message_types() -> tuple[type[messages.Message], ...]:
    """Every message class defined in :mod:`visurf.messages`, in definition order."""
    return tuple(
        obj
        for obj in vars(messages).values()
        if isinstance(obj, type)
        and issubclass(obj, messages.Message)
        and obj is not messages.Message
        and obj.__module__ == messages.__name__
    )


class _Envelope(msgspec.Struct, array_like=True, frozen=True):
    """A message on the wire: its type's name, its schema version and its fields."""

    type: str
    version: int
    data: msgspec.Raw


#: The fields of a form's mapping that MessagePack carries as packed float64 arrays.
_PACKED = ("control_points", "weights")


def _pack(array: Any) -> dict[str, Any]:
    packed = np.ascontiguousarray(array, dtype="<f8")
    return {"f8": packed.tobytes(), "shape": list(packed.shape)}


def _unpack(value: Any, name: str) -> Any:
    """A packed array back as a (read-only) ndarray; other values as they are.

    Raises:
        FormatError: the bytes and the shape do not agree.
    """
    if not isinstance(value, dict):
        return value
    data, shape = value.get("f8"), value.get("shape")
    if (
        value.keys() != {"f8", "shape"}
        or not isinstance(data, bytes)
        or not isinstance(shape, list)
        or not 1 <= len(shape) <= 3
        or not all(isinstance(n, int) and not isinstance(n, bool) and n >= 0 for n in shape)
        or len(data) != 8 * math.prod(shape)
    ):
        raise FormatError(f"field {name!r}: not a packed float64 array of its shape")
    return np.frombuffer(data, dtype="<f8").reshape(shape)


def _wire_form(form: Any) -> dict[str, Any]:
    """A form's ``visurf.form`` mapping with its large arrays packed (MessagePack)."""
    degree: list[int] | int
    if isinstance(form, BSplineSurface):
        kind, degree = "surface", list(form.degree)
        knots: Any = [form.knots[0].tolist(), form.knots[1].tolist()]
    elif isinstance(form, BSplineCurve):
        kind, degree, knots = "curve", form.degree, form.knots.tolist()
    else:
        return form.to_dict()  # type: ignore[no-any-return]
    weights = form.weights
    return {
        "format": FORM_FORMAT,
        "version": FORM_VERSION,
        "type": kind,
        "degree": degree,
        "knots": knots,
        "control_points": _pack(form.control_points),
        "weights": None if weights is None else _pack(weights),
    }


def _enc_hook(obj: Any) -> Any:
    if isinstance(obj, FormLike):
        return _wire_form(obj)
    if hasattr(obj, "tolist"):  # numpy arrays and scalars
        return obj.tolist()
    raise NotImplementedError(f"cannot encode {type(obj).__name__}")


def _json_enc_hook(obj: Any) -> Any:
    if isinstance(obj, BSplineCurve | BSplineSurface):
        # the form's JSON text, made once per form value (maybe by the deform worker
        # that computed it), goes in as it is: a large net's numbers are not encoded again
        return msgspec.Raw(form_json(obj).encode())
    if isinstance(obj, FormLike):
        return obj.to_dict()
    return _enc_hook(obj)


def _non_finite(value: Any, where: str) -> str:
    """The first NaN or infinity in a message's plain fields ("" if none), by path."""
    if isinstance(value, float):
        return "" if math.isfinite(value) else f"{where} is {value}"
    if isinstance(value, tuple):
        for i, item in enumerate(value):
            found = _non_finite(item, f"{where}[{i}]")
            if found:
                return found
    elif isinstance(value, msgspec.Struct):
        for name in value.__struct_fields__:
            found = _non_finite(getattr(value, name), f"{where}.{name}")
            if found:
                return found
    return ""  # a form checks its own numbers (a form is finite by construction)


class MessageCodec:
    """Encodes and decodes a known set of message classes by name.

    Args:
        types_: the message classes (default: every class in :mod:`visurf.messages`).
        registry: the tool registry that rebuilds tool specs (default
            :func:`visurf.tools.default_registry`).

    Raises:
        TypeError: for a class that is not a msgspec Struct.
    """

    def __init__(
        self,
        types_: Iterable[type] | None = None,
        registry: ToolRegistry | None = None,
    ) -> None:
        self._types: dict[str, type] = {}
        for cls in types_ if types_ is not None else message_types():
            if not (isinstance(cls, type) and issubclass(cls, msgspec.Struct)):
                raise TypeError(f"{cls!r} is not a msgspec.Struct message")
            self._types[cls.__name__] = cls
        self.registry = registry if registry is not None else default_registry()
        self._json = msgspec.json.Encoder(enc_hook=_json_enc_hook)
        self._msgpack = msgspec.msgpack.Encoder(enc_hook=_enc_hook)
        self._envelope = msgspec.msgpack.Decoder(_Envelope)
        self._json_decoders: dict[type, msgspec.json.Decoder[Any]] = {}
        self._wire_decoders: dict[type, msgspec.msgpack.Decoder[Any]] = {}

    # -- types -------------------------------------------------------------------------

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

    def _dec_hook(self, type_: type, obj: Any) -> Any:
        if type_ is FormLike:
            return form_from_dict(obj)
        return self.registry.dec_hook(type_, obj)

    def _wire_dec_hook(self, type_: type, obj: Any) -> Any:
        if type_ is FormLike and isinstance(obj, dict):
            obj = {k: _unpack(v, k) if k in _PACKED else v for k, v in obj.items()}
        return self._dec_hook(type_, obj)

    def _problem(self, err: msgspec.ValidationError, data: Any, cls: type) -> str:
        path, reason = _schema.explain(err, data, cls, resolve=self.registry.resolve, noun="field")
        return f"{path}: {reason}"

    # -- JSON ------------------------------------------------------------------------

    def encode(self, message: Any) -> bytes:
        """Return ``message`` as compact JSON bytes.

        Raises:
            RecordingError: if the message holds a value JSON cannot carry (NaN,
                infinity, an unknown object).
        """
        bad = _non_finite(message, "$")
        if bad:
            raise RecordingError(f"cannot encode {type(message).__name__}: {bad}")
        try:
            return self._json.encode(message)
        except (TypeError, ValueError, NotImplementedError) as err:
            raise RecordingError(f"cannot encode {type(message).__name__}: {err}") from err

    def decode(self, type_name: str, data: bytes) -> Any:
        """Rebuild a message of class ``type_name`` from JSON bytes.

        Raises:
            RecordingError: if the type is unknown or the data does not fit it
                (the message names the field's path).
        """
        cls = self.lookup(type_name)
        decoder = self._json_decoders.get(cls)
        if decoder is None:
            decoder = self._json_decoders[cls] = msgspec.json.Decoder(cls, dec_hook=self._dec_hook)
        try:
            return decoder.decode(data)
        except msgspec.ValidationError as err:
            raise RecordingError(
                f"cannot decode a {type_name}: {self._problem(err, _plain_json(data), cls)}"
            ) from err
        except msgspec.DecodeError as err:
            raise RecordingError(f"cannot decode a {type_name}: {err}") from err
        except RecursionError:
            raise RecordingError(
                f"cannot decode a {type_name}: its data is nested too deeply for any message"
            ) from None

    def schema(self, cls: type) -> dict[str, Any]:
        """A JSON schema (draft 2020-12) of message class ``cls``, self-contained.

        Tool specs are described by the schemas of every kind the codec's
        registry knows; a form by its ``visurf.form`` mapping.
        """
        spec_types = self.registry.spec_types()

        def hook(type_: type) -> dict[str, Any]:
            if type_ is FormLike:
                return {"type": "object", "description": "a form: form.to_dict() (visurf.form)"}
            if type_ is ToolSpecLike:
                return {"anyOf": [{"$ref": f"#/$defs/{t.__name__}"} for t in spec_types]}
            raise NotImplementedError(f"no schema for {type_.__name__}")

        (_top, *_), defs = msgspec.json.schema_components(
            [cls, *spec_types], schema_hook=hook, ref_template="#/$defs/{name}"
        )
        body = dict(defs.pop(cls.__name__))
        kept = {name: defs[name] for name in sorted(_reachable(body, defs))}
        out: dict[str, Any] = {"$schema": JSON_SCHEMA_DRAFT, **body}
        if kept:
            out["$defs"] = kept
        return out

    # -- MessagePack ---------------------------------------------------------------------

    def encode_wire(self, message: Any) -> bytes:
        """``message`` as a MessagePack envelope ``[type name, schema version, fields]``.

        Raises:
            WireError: for a message of a class the codec does not know, or one
                holding a value it cannot encode.
        """
        cls = type(message)
        if not self.knows(cls):
            raise WireError(f"cannot send a {cls.__name__}: not a known message type")
        try:
            return self._msgpack.encode((cls.__name__, cls.schema_version, message))
        except (TypeError, ValueError, NotImplementedError) as err:
            raise WireError(f"cannot encode {cls.__name__}: {err}") from err

    def decode_wire(self, data: bytes, expected: type | None = None) -> Any:
        """Rebuild a message from :meth:`encode_wire`'s bytes.

        Args:
            data: the envelope.
            expected: the only class the receiver takes (a topic's), or None.

        Raises:
            WireError: for bytes that are no envelope, an unknown type, another
                schema version, a type other than ``expected``, or fields that do
                not fit the type (named by path).
        """
        try:
            envelope = self._envelope.decode(data)
        except (msgspec.DecodeError, msgspec.ValidationError) as err:
            raise WireError(f"refused a message that is not a ViSurf envelope: {err}") from err
        except RecursionError:
            raise WireError("refused a message nested too deeply for any message") from None
        cls = self._types.get(envelope.type)
        if cls is None:
            raise WireError(
                f"refused a message of unknown type {envelope.type!r}; "
                f"known: {', '.join(self.type_names())}"
            )
        version = getattr(cls, "schema_version", 1)
        if envelope.version != version:
            raise WireError(
                f"refused a {envelope.type} of schema version {envelope.version}: this ViSurf "
                f"reads version {version}; run the same ViSurf version on both ends"
            )
        if expected is not None and cls is not expected:
            raise WireError(f"refused a {envelope.type}: expected a {expected.__name__}")
        decoder = self._wire_decoders.get(cls)
        if decoder is None:
            decoder = self._wire_decoders[cls] = msgspec.msgpack.Decoder(
                cls, dec_hook=self._wire_dec_hook
            )
        try:
            return decoder.decode(envelope.data)
        except msgspec.ValidationError as err:
            plain = msgspec.msgpack.decode(envelope.data)
            raise WireError(f"refused a {envelope.type}: {self._problem(err, plain, cls)}") from err
        except msgspec.DecodeError as err:
            raise WireError(f"refused a {envelope.type}: {err}") from err


def _plain_json(data: bytes) -> Any:
    try:
        return msgspec.json.decode(data)
    except msgspec.DecodeError:
        return None


def _refs(schema: Any) -> set[str]:
    """Names of the ``$defs`` a schema refers to."""
    found: set[str] = set()
    if isinstance(schema, dict):
        ref = schema.get("$ref")
        if isinstance(ref, str) and ref.startswith("#/$defs/"):
            found.add(ref.removeprefix("#/$defs/"))
        for value in schema.values():
            found |= _refs(value)
    elif isinstance(schema, list):
        for value in schema:
            found |= _refs(value)
    return found


def _reachable(body: dict[str, Any], defs: dict[str, Any]) -> set[str]:
    """The ``$defs`` a schema needs: those it refers to, and theirs in turn."""
    seen: set[str] = set()
    todo = [name for name in _refs(body) if name in defs]
    while todo:
        name = todo.pop()
        if name not in seen:
            seen.add(name)
            todo.extend(n for n in _refs(defs[name]) if n in defs)
    return seen
