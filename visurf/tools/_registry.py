"""Tools registered by name, so designers add tools without editing ViSurf.

A :class:`ToolRegistry` maps a kind (``"push"``, ``"trowel"``, ...) to a
factory: a callable, or a lazy import path ``"package.module:Attribute"``
resolved on first use. It stands on ViSurf's one plugin registry
(:class:`visurf._plugins.Registry`, shared with the CAN backends and the
export formats), entry-point group ``visurf.tools``.

Every kind has one spec class, a frozen :class:`~visurf.tools.ToolSpec`
tagged with the kind: the factory's ``spec_type``, or one derived from the
factory's signature (its keyword parameters, their annotations and defaults).
:meth:`ToolRegistry.spec` turns data (``{"kind": "push", "size_m": 0.05}``)
into that typed value, naming the key of any mistake; :meth:`ToolRegistry.make`
builds the tool from it, once per distinct spec: the tool actor and the form
actor sharing a registry deform with the one tool object.

Three ways to add a tool (see ``examples/dimple_tool``):

1. In code: ``registry.register("dimple", DimpleTool)``.
2. From a config mapping: ``registry.register_paths({"dimple": "dimple_tool:DimpleTool"})``
   (for a config file that maps tool kinds to import paths).
3. As an installed package declaring an entry point in the ``visurf.tools``
   group (``[project.entry-points."visurf.tools"] dimple = "dimple_tool:DimpleTool"``);
   :func:`default_registry` picks those up. A built-in kind wins over an
   entry point of the same name (a warning is logged).

There is no module-level registry: :func:`default_registry` returns a new one
each call.
"""

from __future__ import annotations

import inspect
import logging
import typing
from collections.abc import Callable, Mapping
from typing import Any

import msgspec

from visurf import _schema
from visurf._plugins import Registry
from visurf.errors import ToolSpecError
from visurf.tools._protocol import Tool
from visurf.tools._specs import ToolSpec
from visurf.typing import ToolSpecLike

logger = logging.getLogger(__name__)

#: Entry-point group scanned by :func:`default_registry`.
ENTRY_POINT_GROUP = "visurf.tools"

#: Built-in tools, by lazy import path.
BUILTIN_TOOLS: Mapping[str, str] = {
    "push": "visurf.tools._push:PushTool",
    "swell": "visurf.tools._push:SwellTool",
    "trowel": "visurf.tools._trowel:TrowelTool",
    "curving": "visurf.tools._curving:CurvingTool",
    "twist": "visurf.tools._twist:TwistTool",
}

#: How many built tools a registry keeps (one per distinct spec) before it starts afresh.
BUILT_TOOLS_KEPT = 64

Factory = Callable[..., Tool]


def _plain(obj: Any) -> Any:
    """A numpy scalar or array as the Python number or list it holds."""
    if hasattr(obj, "tolist"):
        return obj.tolist()
    raise NotImplementedError(f"a tool parameter cannot be a {type(obj).__name__}")


def _callable(obj: object) -> str:
    return "" if callable(obj) else f"{obj!r} is not callable"


class ToolRegistry:
    """Tool factories and their spec classes by kind.

    Not thread-safe; build it at start-up, then only ``spec`` and ``make``.
    """

    __slots__ = ("_built", "_plugins", "_spec_types")

    def __init__(self) -> None:
        self._plugins: Registry[Factory] = Registry(
            "tool kind", ToolSpecError, group=ENTRY_POINT_GROUP, check=_callable
        )
        self._spec_types: dict[str, type[ToolSpec]] = {}
        self._built: dict[ToolSpec, Tool] = {}

    def __getstate__(self) -> dict[str, Any]:
        # a worker process gets the registrations, not the tools built here
        return {"_plugins": self._plugins}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self._plugins = state["_plugins"]
        self._spec_types = {}
        self._built = {}

    def register(self, kind: str, factory: Factory | str, *, replace: bool = False) -> None:
        """Register ``factory`` (a callable or ``"module:attr"`` path) as ``kind``.

        Raises:
            ToolSpecError: for a bad kind or path, or a kind already
                registered (unless ``replace``).
        """
        if not isinstance(factory, str) and not callable(factory):
            raise ToolSpecError(f"tool {kind!r}: factory must be callable or a 'module:attr' path")
        self._plugins.register(kind, factory, replace=replace)
        self._spec_types.pop(kind, None)
        self._built.clear()

    def register_paths(self, paths: Mapping[str, Any]) -> None:
        """Register every ``kind: "module:attr"`` of a config mapping.

        Raises:
            ToolSpecError: naming the first bad entry; nothing is registered then.
        """
        self._plugins.register_paths(paths, where="tools")

    def add_entry_points(self) -> list[str]:
        """Register the entry points of the ``visurf.tools`` group (loaded lazily); return their kinds.

        A kind already registered is kept and the entry point skipped (logged).
        """
        return self._plugins.add_entry_points()

    def kinds(self) -> tuple[str, ...]:
        """Registered kinds, sorted."""
        return self._plugins.names()

    def __contains__(self, kind: object) -> bool:
        return kind in self._plugins

    def factory(self, kind: str) -> Factory:
        """The factory for ``kind``, importing it if needed.

        Raises:
            ToolSpecError: for an unknown kind or a failed import.
        """
        return self._plugins.load(kind)

    def spec_type(self, kind: str) -> type[ToolSpec]:
        """The spec class of ``kind`` (tagged with it), importing the tool if needed.

        Raises:
            ToolSpecError: for an unknown kind, or a factory whose parameters
                no spec can describe.
        """
        known = self._spec_types.get(kind)
        if known is not None:
            return known
        factory = self.factory(kind)
        declared = getattr(factory, "spec_type", None)
        try:
            if isinstance(declared, type) and issubclass(declared, ToolSpec):
                spec_type = declared
                if declared.__struct_config__.tag != kind:  # registered under another name
                    spec_type = typing.cast(
                        type[ToolSpec],
                        msgspec.defstruct(
                            declared.__name__, [], bases=(declared,), tag=kind, frozen=True
                        ),
                    )
            else:
                spec_type = _derived_spec(kind, factory)
        except (TypeError, ValueError, NameError) as err:
            raise ToolSpecError(f"tool {kind!r}: no spec describes its parameters: {err}") from err
        self._spec_types[kind] = spec_type
        return spec_type

    def spec_types(self) -> tuple[type[ToolSpec], ...]:
        """The spec class of every registered kind (imports every tool).

        Raises:
            ToolSpecError: as :meth:`spec_type`.
        """
        return tuple(self.spec_type(kind) for kind in self.kinds())

    def spec_type_of(self, data: Any) -> type[ToolSpec]:
        """The spec class of the kind that ``data`` (``{"kind": ..., ...}``) names.

        Raises:
            ToolSpecError: for data that is not a mapping, has no ``kind``, or
                names an unknown kind.
        """
        if not isinstance(data, Mapping):
            raise ToolSpecError(f"a tool spec must be a mapping with 'kind', got {data!r}")
        if "kind" not in data:
            raise ToolSpecError("tool spec has no field 'kind'")
        return self.spec_type(data["kind"])

    def spec(self, data: Any, *, source: str | None = None, path: str = "$") -> ToolSpec:
        """``data`` (a spec, or a mapping with ``kind``) as the typed spec of its kind.

        Args:
            data: a :class:`ToolSpec`, or ``{"kind": ..., **params}``.
            source: where the data came from, for messages (default: the tool).
            path: its JSON path there.

        Raises:
            ToolSpecError: for a missing or unknown kind, or a parameter that is
                unknown or of the wrong type (the message names its path).
        """
        if isinstance(data, ToolSpec):
            if type(data) is self.spec_type(data.kind):
                return data
            data = msgspec.to_builtins(data)
        elif isinstance(data, Mapping):
            # data made in Python may hold numpy numbers, which msgspec takes as no number
            data = msgspec.to_builtins(data, enc_hook=_plain)
        wanted = self.spec_type_of(data)
        return _schema.convert(
            data,
            wanted,
            source=source or f"tool {data['kind']!r}",
            path=path,
            error=ToolSpecError,
            dec_hook=None,
            noun="parameter",
        )

    def dec_hook(self, type_: type, obj: Any) -> Any:
        """msgspec's decode hook for a :class:`~visurf.typing.ToolSpecLike` field.

        A field typed by the protocol (a message's, a launch file's ``tool``)
        is decoded as the spec of the kind its data names; msgspec adds the
        field's path to any error.

        Raises:
            ToolSpecError: for an unknown or missing kind.
            ValueError: for a parameter that does not fit (msgspec's message,
                which then gets the field's path in front of the parameter's).
            NotImplementedError: for another custom type.
        """
        if type_ is not ToolSpecLike:
            raise NotImplementedError(f"cannot decode {type_.__name__}")
        try:
            return msgspec.convert(obj, self.spec_type_of(obj))
        except msgspec.ValidationError as err:
            # msgspec passes a hook's ValidationError on as it is; a ValueError
            # gets the outer path appended, so the message names the whole path
            raise ValueError(str(err)) from err

    def resolve(self, type_: type, value: Any) -> type[ToolSpec] | None:
        """The spec class that describes ``value`` in a ``ToolSpecLike`` field, if known
        (for :func:`visurf._schema.explain`)."""
        if type_ is ToolSpecLike and isinstance(value, Mapping) and value.get("kind") in self:
            return self.spec_type(value["kind"])
        return None

    def make(self, spec: Any) -> Tool:
        """The tool a spec describes (a spec or ``{"kind": ..., **params}``), built once per spec.

        Raises:
            ToolSpecError: as :meth:`spec`, for a bad parameter value (the tool
                says which), or a factory that does not return a :class:`Tool`.
        """
        typed = self.spec(spec)
        try:
            tool = self._built.get(typed)
        except TypeError:  # a derived spec holding an unhashable value: build, do not keep
            return self._build(typed)
        if tool is None:
            tool = self._build(typed)
            if len(self._built) >= BUILT_TOOLS_KEPT:
                self._built.clear()
            self._built[typed] = tool
        return tool

    def _build(self, spec: ToolSpec) -> Tool:
        kind = spec.kind
        try:
            tool = self.factory(kind)(**msgspec.structs.asdict(spec))
        except (ValueError, TypeError) as err:
            raise ToolSpecError(f"tool {kind!r}: {err}") from err
        if not isinstance(tool, Tool):
            raise ToolSpecError(
                f"tool {kind!r}: factory returned {type(tool).__name__}, which lacks the "
                "Tool protocol (kind, spec, collide, deform)"
            )
        return tool


def _derived_spec(kind: str, factory: Factory) -> type[ToolSpec]:
    """A spec class from the factory's keyword parameters, their annotations and defaults."""
    target = factory.__init__ if inspect.isclass(factory) else factory  # type: ignore[misc]
    try:
        parameters = inspect.signature(factory).parameters
    except (TypeError, ValueError):  # a builtin without a signature: it takes no parameters
        parameters = {}  # type: ignore[assignment]
    hints = typing.get_type_hints(target) if parameters else {}
    fields: list[Any] = []
    for name, param in parameters.items():
        if param.kind not in (
            inspect.Parameter.POSITIONAL_OR_KEYWORD,
            inspect.Parameter.KEYWORD_ONLY,
        ):
            continue
        hint = hints.get(name, Any)
        fields.append(
            (name, hint)
            if param.default is inspect.Parameter.empty
            else (name, hint, param.default)
        )
    return typing.cast(
        type[ToolSpec],
        msgspec.defstruct(
            f"{kind}_spec", fields, bases=(ToolSpec,), tag=kind, frozen=True, kw_only=True
        ),
    )


def default_registry(*, entry_points: bool = True) -> ToolRegistry:
    """A new registry with the built-in tools and (by default) the installed entry points."""
    registry = ToolRegistry()
    for kind, path in BUILTIN_TOOLS.items():
        registry.register(kind, path)
    if entry_points:
        registry.add_entry_points()
    return registry
