"""The one plugin mechanism of ViSurf: a lazy registry ``name -> "module:attr"``.

Every kind of plugin (tools, CAN backends, export formats, metrics) is a
:class:`Registry`: a name maps to an object, or to an import path
``"package.module:attribute"`` resolved on first use, or to an installed
package's entry point in the kind's group, loaded on first use too. So the
hardware path never imports the simulator, a missing optional package only
matters when its format is asked for, and a designer adds a tool without
editing ViSurf (python-can's ``can/interfaces/__init__.py`` does the same for
its interfaces).

============================  ======================  ============================
kind                          entry-point group       where
============================  ======================  ============================
tools                         ``visurf.tools``        :mod:`visurf.tools`
CAN backends                  ``visurf.can_backends`` :mod:`visurf.drivers.canopen`
export formats                ``visurf.exports``      :mod:`visurf.exports`
experiment metrics            ``visurf.metrics``      :mod:`visurf.experiments`
============================  ======================  ============================

There is no module-level registry: each package makes a new one from its
built-ins (``default_registry()`` and friends), so nothing is shared by
accident. :func:`lazy_attributes` gives a package the same lazy import for
the names it exports from heavy modules (vispy, the simulator).
"""

from __future__ import annotations

import contextlib
import importlib
import importlib.metadata
import logging
import re
import signal
import threading
from collections.abc import Callable, Iterator, Mapping
from typing import Any, Generic, TypeVar

logger = logging.getLogger(__name__)

T = TypeVar("T")

_NAME = re.compile(r"^[a-z0-9][a-z0-9_.-]{0,63}$")
_PATH = re.compile(r"^[A-Za-z_][\w.]*:[A-Za-z_][\w.]*$")


class _EntryPoint:
    """An installed entry point, held until first use.

    Kept in a class of ours rather than tested with ``isinstance(...,
    importlib.metadata.EntryPoint)``: once the ``importlib_metadata`` backport
    is imported (Dask does), ``entry_points()`` hands out the backport's class.
    """

    __slots__ = ("entry_point",)

    def __init__(self, entry_point: Any) -> None:
        self.entry_point = entry_point

    @property
    def value(self) -> str:
        return str(self.entry_point.value)

    def load(self) -> Any:
        return self.entry_point.load()


@contextlib.contextmanager
def interrupts_held() -> Iterator[None]:
    """Hold a Ctrl-C that comes during the block, and raise it when the block ends.

    For imports of third-party packages: some catch every exception while they
    load their optional parts (trimesh keeps a KeyboardInterrupt as a stand-in
    for the module it was importing, and fails later with a TypeError), or
    report it as an ImportError (OpenCASCADE, rhino3dm: taken for a missing
    package, a Ctrl-C would end in "install X"). Held, it reaches the command
    whole, a moment later. Outside the main thread (where no signal handler
    runs) the block runs as it is.

    Raises:
        KeyboardInterrupt: after the block, if Ctrl-C came during it.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    held: list[int] = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: held.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
    if held:
        raise KeyboardInterrupt


def import_path(path: str) -> Any:
    """Import ``"package.module:attr.sub"`` and return the attribute.

    Raises:
        ImportError: the module cannot be imported.
        AttributeError: it has no such attribute.
        KeyboardInterrupt: a Ctrl-C came while it was imported.
    """
    module_name, _, attr = path.partition(":")
    with interrupts_held():
        obj: Any = importlib.import_module(module_name)
    for part in attr.split("."):
        obj = getattr(obj, part)
    return obj


class Registry(Generic[T]):
    """Plugins of one kind, by name. Not thread-safe: fill it at start-up, then ``load``.

    Args:
        what: the kind in messages (``"tool kind"``, ``"device backend"``).
        error: the error class raised for a bad name, path or plugin.
        group: the entry-point group of this kind (None: no entry points).
        builtins: the built-in plugins, by name: objects or import paths.
        check: validates a loaded plugin; returns what is wrong, or "" if nothing.
        hint: appended to an unknown-name error (``"set rig.backend to one of"``).

    Raises:
        Exception: ``error``, for a bad built-in name or path.
    """

    __slots__ = ("_check", "_entries", "_error", "_group", "_hint", "_loaded", "what")

    def __init__(
        self,
        what: str,
        error: type[Exception],
        *,
        group: str | None = None,
        builtins: Mapping[str, T | str] | None = None,
        check: Callable[[Any], str] | None = None,
        hint: str = "known:",
    ) -> None:
        self.what = what
        self._error = error
        self._group = group
        self._check = check
        self._hint = hint
        self._entries: dict[str, T | str | _EntryPoint] = {}
        self._loaded: dict[str, T] = {}
        for name, target in (builtins or {}).items():
            self.register(name, target)

    def __getstate__(self) -> dict[str, Any]:
        # pickled (to a worker process) without what it imported: it imports afresh there
        return {slot: getattr(self, slot) for slot in self.__slots__ if slot != "_loaded"}

    def __setstate__(self, state: dict[str, Any]) -> None:
        for slot, value in state.items():
            setattr(self, slot, value)
        self._loaded = {}

    def _name(self, name: object) -> str:
        if not isinstance(name, str) or not _NAME.match(name):
            raise self._error(
                f"{self.what} must be a lower-case name like 'push' (letters, digits, _ . -), "
                f"got {name!r}"
            )
        return name

    def register(self, name: str, target: T | str, *, replace: bool = False) -> None:
        """Register ``target`` (an object, or a ``"module:attr"`` path) as ``name``.

        Raises:
            Exception: the registry's error class, for a bad name or path, or a
                name already registered (unless ``replace``).
        """
        self._name(name)
        if isinstance(target, str) and not _PATH.match(target):
            raise self._error(
                f"{self.what} {name!r}: import path must look like 'package.module:Class', "
                f"got {target!r}"
            )
        if name in self._entries and not replace:
            raise self._error(f"{self.what} {name!r} is already registered; pass replace=True")
        self._entries[name] = target
        self._loaded.pop(name, None)

    def register_paths(self, paths: Mapping[str, Any], *, where: str = "plugins") -> None:
        """Register every ``name: "module:attr"`` of a config mapping, all or nothing.

        Args:
            paths: the mapping (e.g. read from a config file).
            where: the mapping's name in messages (``tools['oops']``).

        Raises:
            Exception: the registry's error class, naming the first bad entry;
                nothing is registered then.
        """
        if not isinstance(paths, Mapping):
            raise self._error(f"{where} must be a mapping name -> 'module:attr', got {paths!r}")
        trial: Registry[T] = Registry(self.what, self._error, check=self._check, hint=self._hint)
        trial._entries = dict(self._entries)
        for name, path in paths.items():
            if not isinstance(path, str):
                raise self._error(f"{where}[{name!r}] must be a 'module:attr' string, got {path!r}")
            trial.register(name, path)
        self._entries = trial._entries

    def add_entry_points(self) -> list[str]:
        """Register the installed entry points of this kind's group; return their names.

        A name already registered is kept and the entry point skipped (logged).
        """
        if self._group is None:
            return []
        added = []
        for ep in importlib.metadata.entry_points(group=self._group):
            try:
                self._name(ep.name)
            except self._error:
                logger.warning("skipping entry point %r: not a valid %s", ep.name, self.what)
                continue
            if ep.name in self._entries:
                logger.warning(
                    "entry point %r (%s) shadowed by a registered one", ep.name, ep.value
                )
                continue
            self._entries[ep.name] = _EntryPoint(ep)
            added.append(ep.name)
        return added

    def names(self) -> tuple[str, ...]:
        """Registered names, sorted."""
        return tuple(sorted(self._entries))

    def __contains__(self, name: object) -> bool:
        return name in self._entries

    def load(self, name: str) -> T:
        """The plugin registered as ``name``, imported on first use.

        Raises:
            Exception: the registry's error class, for an unknown name, a failed
                import, or a plugin its ``check`` refuses.
        """
        loaded = self._loaded.get(name)
        if loaded is not None:
            return loaded
        entry = self._entries.get(name)
        if entry is None:
            self._name(name)
            raise self._error(
                f"unknown {self.what} {name!r}; {self._hint} {', '.join(self.names()) or 'none'}"
            )
        if isinstance(entry, str):
            try:
                obj = import_path(entry)
            except (ImportError, AttributeError) as err:
                raise self._error(f"{self.what} {name!r}: cannot import {entry!r}: {err}") from err
        elif isinstance(entry, _EntryPoint):
            try:
                obj = entry.load()
            except Exception as err:  # a third-party package may raise anything on import
                raise self._error(
                    f"{self.what} {name!r}: entry point {entry.value!r} failed: {err}"
                ) from err
        else:
            obj = entry
        problem = self._check(obj) if self._check is not None else ""
        if problem:
            raise self._error(f"{self.what} {name!r}: {problem}")
        self._loaded[name] = obj
        return obj  # type: ignore[no-any-return]


def lazy_attributes(module: str, paths: Mapping[str, str]) -> Callable[[str], Any]:
    """A module ``__getattr__`` that imports ``paths[name]`` (``"module:attr"``) on first use.

    Args:
        module: the package's ``__name__``, for the error message.
        paths: exported name -> import path.
    """

    def module_getattr(name: str) -> Any:
        path = paths.get(name)
        if path is None:
            raise AttributeError(f"module {module!r} has no attribute {name!r}")
        return import_path(path)

    return module_getattr
