"""Tools registered by name, so designers add tools without editing ViSurf.

A :class:`ToolRegistry` maps a kind (``"push"``, ``"trowel"``, ...) to a
factory: a callable, or a lazy import path ``"package.module:Attribute"``
resolved on first use. It is ViSurf's one plugin registry
(:class:`visurf._plugins.Registry`, shared with the CAN backends and the
export formats) for the ``visurf.tools`` group. ``registry.make({"kind": "push", "size_m": 0.05})``
calls the factory with the remaining keys as keyword arguments, checking
them against its signature first so a typo names the key.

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
from collections.abc import Callable, Mapping
from typing import Any

from visurf._plugins import Registry
from visurf.errors import ToolSpecError
from visurf.tools._protocol import Tool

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

Factory = Callable[..., Tool]


def _callable(obj: object) -> str:
    return "" if callable(obj) else f"{obj!r} is not callable"


class ToolRegistry:
    """Tool factories by kind, on the one plugin registry (:mod:`visurf._plugins`).

    Not thread-safe; build it at start-up, then only ``make``.
    """

    __slots__ = ("_plugins",)

    def __init__(self) -> None:
        self._plugins: Registry[Factory] = Registry(
            "tool kind", ToolSpecError, group=ENTRY_POINT_GROUP, check=_callable
        )

    def register(self, kind: str, factory: Factory | str, *, replace: bool = False) -> None:
        """Register ``factory`` (a callable or ``"module:attr"`` path) as ``kind``.

        Raises:
            ToolSpecError: for a bad kind or path, or a kind already
                registered (unless ``replace``).
        """
        if not isinstance(factory, str) and not callable(factory):
            raise ToolSpecError(f"tool {kind!r}: factory must be callable or a 'module:attr' path")
        self._plugins.register(kind, factory, replace=replace)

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

    def make(self, spec: Mapping[str, Any]) -> Tool:
        """Build a tool from ``{"kind": ..., **params}``.

        Raises:
            ToolSpecError: for a missing or unknown kind, an unknown or
                missing parameter, a bad parameter value (the message names
                the key), or a factory that does not return a :class:`Tool`.
        """
        if not isinstance(spec, Mapping):
            raise ToolSpecError(f"a tool spec must be a mapping with 'kind', got {spec!r}")
        if "kind" not in spec:
            raise ToolSpecError("tool spec has no field 'kind'")
        kind = spec["kind"]
        factory = self.factory(kind)
        params = {k: v for k, v in spec.items() if k != "kind"}
        _check_params(kind, factory, params)
        try:
            tool = factory(**params)
        except (ValueError, TypeError) as err:
            raise ToolSpecError(f"tool {kind!r}: {err}") from err
        if not isinstance(tool, Tool):
            raise ToolSpecError(
                f"tool {kind!r}: factory returned {type(tool).__name__}, which lacks the "
                "Tool protocol (kind, spec, collide, deform)"
            )
        return tool


def _check_params(kind: str, factory: Factory, params: Mapping[str, Any]) -> None:
    """Name the first unknown or missing keyword before calling the factory."""
    try:
        sig = inspect.signature(factory)
    except (TypeError, ValueError):  # builtins without a signature: let the call check
        return
    accepted = {
        name: p
        for name, p in sig.parameters.items()
        if p.kind in (inspect.Parameter.POSITIONAL_OR_KEYWORD, inspect.Parameter.KEYWORD_ONLY)
    }
    if not any(p.kind is inspect.Parameter.VAR_KEYWORD for p in sig.parameters.values()):
        for key in params:
            if key not in accepted:
                raise ToolSpecError(
                    f"tool {kind!r} has no parameter {key!r}; "
                    f"it takes: {', '.join(accepted) or 'no parameters'}"
                )
    for name, p in accepted.items():
        if p.default is inspect.Parameter.empty and name not in params:
            raise ToolSpecError(f"tool {kind!r} needs parameter {name!r}")


def default_registry(*, entry_points: bool = True) -> ToolRegistry:
    """A new registry with the built-in tools and (by default) the installed entry points."""
    registry = ToolRegistry()
    for kind, path in BUILTIN_TOOLS.items():
        registry.register(kind, path)
    if entry_points:
        registry.add_entry_points()
    return registry
