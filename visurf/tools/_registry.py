"""Tools registered by name, so designers add tools without editing ViSurf.

A :class:`ToolRegistry` maps a kind (``"push"``, ``"trowel"``, ...) to a
factory: a callable, or a lazy import path ``"package.module:Attribute"``
resolved on first use. ``registry.make({"kind": "push", "size_m": 0.05})``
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

import importlib
import importlib.metadata
import inspect
import logging
import re
from collections.abc import Callable, Mapping
from typing import Any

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

_KIND = re.compile(r"^[a-z][a-z0-9_.-]{0,63}$")
_PATH = re.compile(r"^[A-Za-z_][\w.]*:[A-Za-z_][\w.]*$")

Factory = Callable[..., Tool]


def _check_kind(kind: object) -> str:
    if not isinstance(kind, str) or not _KIND.match(kind):
        raise ToolSpecError(
            f"tool kind must be a lower-case name like 'push' (letters, digits, _ . -), "
            f"got {kind!r}"
        )
    return kind


def _import_path(path: str, kind: str) -> Factory:
    module_name, _, attr = path.partition(":")
    try:
        obj: Any = importlib.import_module(module_name)
        for part in attr.split("."):
            obj = getattr(obj, part)
    except (ImportError, AttributeError) as err:
        raise ToolSpecError(f"tool {kind!r}: cannot import {path!r}: {err}") from err
    if not callable(obj):
        raise ToolSpecError(f"tool {kind!r}: {path!r} is not callable")
    return obj  # type: ignore[no-any-return]


class ToolRegistry:
    """Tool factories by kind. Not thread-safe; build it at start-up, then only ``make``."""

    __slots__ = ("_factories",)

    def __init__(self) -> None:
        self._factories: dict[str, Factory | str | importlib.metadata.EntryPoint] = {}

    def register(self, kind: str, factory: Factory | str, *, replace: bool = False) -> None:
        """Register ``factory`` (a callable or ``"module:attr"`` path) as ``kind``.

        Raises:
            ToolSpecError: for a bad kind or path, or a kind already
                registered (unless ``replace``).
        """
        _check_kind(kind)
        if isinstance(factory, str):
            if not _PATH.match(factory):
                raise ToolSpecError(
                    f"tool {kind!r}: import path must look like 'package.module:Class', "
                    f"got {factory!r}"
                )
        elif not callable(factory):
            raise ToolSpecError(f"tool {kind!r}: factory must be callable or a 'module:attr' path")
        if kind in self._factories and not replace:
            raise ToolSpecError(f"tool kind {kind!r} is already registered; pass replace=True")
        self._factories[kind] = factory

    def register_paths(self, paths: Mapping[str, Any]) -> None:
        """Register every ``kind: "module:attr"`` of a config mapping.

        Raises:
            ToolSpecError: naming the first bad entry; nothing is registered then.
        """
        if not isinstance(paths, Mapping):
            raise ToolSpecError(
                f"tools config must be a mapping kind -> 'module:attr', got {paths!r}"
            )
        trial = ToolRegistry()
        trial._factories = dict(self._factories)
        for kind, path in paths.items():
            if not isinstance(path, str):
                raise ToolSpecError(f"tools[{kind!r}] must be a 'module:attr' string, got {path!r}")
            trial.register(kind, path)
        self._factories = trial._factories

    def add_entry_points(self, group: str = ENTRY_POINT_GROUP) -> list[str]:
        """Register the entry points of ``group`` (loaded lazily); return their kinds.

        A kind already registered is kept and the entry point skipped (logged).
        """
        added = []
        for ep in importlib.metadata.entry_points(group=group):
            try:
                _check_kind(ep.name)
            except ToolSpecError:
                logger.warning("skipping entry point %r: not a valid tool kind", ep.name)
                continue
            if ep.name in self._factories:
                logger.warning(
                    "entry point %r (%s) shadowed by a registered tool", ep.name, ep.value
                )
                continue
            self._factories[ep.name] = ep
            added.append(ep.name)
        return added

    def kinds(self) -> tuple[str, ...]:
        """Registered kinds, sorted."""
        return tuple(sorted(self._factories))

    def __contains__(self, kind: object) -> bool:
        return kind in self._factories

    def factory(self, kind: str) -> Factory:
        """The factory for ``kind``, importing it if needed.

        Raises:
            ToolSpecError: for an unknown kind or a failed import.
        """
        entry = self._factories.get(kind)
        if entry is None:
            raise ToolSpecError(
                f"unknown tool kind {kind!r} (field 'kind'); known: {', '.join(self.kinds())}"
            )
        if isinstance(entry, str):
            return _import_path(entry, kind)
        if isinstance(entry, importlib.metadata.EntryPoint):
            try:
                loaded = entry.load()
            except Exception as err:  # a third-party package may raise anything on import
                raise ToolSpecError(
                    f"tool {kind!r}: entry point {entry.value!r} failed: {err}"
                ) from err
            if not callable(loaded):
                raise ToolSpecError(f"tool {kind!r}: entry point {entry.value!r} is not callable")
            return loaded  # type: ignore[no-any-return]
        return entry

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
        kind = _check_kind(spec["kind"])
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
