"""Launch files: parse (safe TOML / YAML) and validate into a :class:`LaunchSpec`.

A launch file declares the system (clock, supervision), the forms, the tool
actors, the scripted input nodes or the haptic device (``[device]``, see
:class:`visurf.nodes.DeviceNode`), parameters and recording. Everything is
data: TOML through :mod:`tomllib`, YAML through ``yaml.safe_load``.

The classes below are the file's schema (frozen ``msgspec.Struct``\\ s, which
embed the nodes' own: :class:`~visurf.nodes.Waypoint`,
:class:`~visurf.nodes.SelectEvent`, the tool specs and the scripted hands):
an unknown key, a wrong type or a value out of range is refused with one
:class:`~visurf.errors.ConfigError` line naming the file, the key's JSON path
and the reason::

    demo.toml: $.tools[0].stiffness_n_per_m: expected a number >= 0, got "x"

Checks across keys (a tool's forms are declared, names are unique, waypoint
times increase) run after the conversion and name their path the same way.
See ``configs/launch/*.toml`` for examples.
"""

from __future__ import annotations

import itertools
import logging
import math
import os
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Annotated, Any, Literal, NoReturn

import msgspec
from msgspec import Meta

from visurf import _schema, names
from visurf._load import LAUNCH, check_file, load_data
from visurf.drivers.haptics import HandSpec, HapticsParams, merge_haptics
from visurf.errors import ConfigError
from visurf.nodes import SelectEvent, Waypoint
from visurf.tools import ToolRegistry, default_registry
from visurf.typing import ToolSpecLike

logger = logging.getLogger(__name__)

# Every number of a launch file has a range with a sane upper end: a NaN, an
# infinity or a value that would make the run endless or its memory huge is
# refused when the file is read, with its path.
#: The longest time a launch file may name, s (about 11.6 days).
MAX_SECONDS = 1e6
Seconds = Annotated[float, Meta(gt=0, le=MAX_SECONDS)]
NonNegativeSeconds = Annotated[float, Meta(ge=0, le=MAX_SECONDS)]
#: A side of a form, m.
Length = Annotated[float, Meta(gt=0, le=100.0)]
#: A coordinate, m.
Coordinate = Annotated[float, Meta(ge=-1e3, le=1e3)]
#: Control points per direction of a launch file's form, and in all.
MAX_NET_SIDE = 2000
MAX_NET_POINTS = 250_000
#: A node or form name: a plain name, no ``/`` (it becomes part of topic names).
Name = Annotated[
    str, Meta(min_length=1, pattern=r"^[^/]+$", description="a non-empty name without '/'")
]


class _Table(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """A table of a launch file: unknown keys are refused."""


class SupervisionSpec(_Table, frozen=True, kw_only=True):
    """``[system.supervision]``: what happens when an actor fails (see :class:`~visurf.actors.SupervisionPolicy`)."""

    strategy: Literal["restart", "stop"] = "restart"
    max_restarts: Annotated[int, Meta(ge=0, le=1000)] = 3
    window_s: Seconds = 60.0


class SystemSpec(_Table, frozen=True, kw_only=True):
    """``[system]``: the clock, supervision, a cap on the run's length and how it ends.

    Attributes:
        clock: ``"wall"`` or ``"sim"``.
        supervision: what happens when an actor fails.
        duration_s: the cap on the run, s (None: until done).
        end: how the run ends as it should: ``"done"`` (every script played,
            every actor idle; reaching ``duration_s`` is then a failure, the cap
            is a safety net) or ``"duration"`` (the run lasts ``duration_s``).
    """

    clock: Literal["wall", "sim"] = "wall"
    supervision: SupervisionSpec = SupervisionSpec()
    duration_s: Seconds | None = None
    end: Literal["done", "duration"] = "done"


class FlatPatchShape(_Table, frozen=True, kw_only=True, tag="flat_patch", tag_field="kind"):
    """``shape = {kind = "flat_patch", ...}``: :func:`visurf.forms.flat_patch`'s arguments.

    The net is bounded (:data:`MAX_NET_SIDE` a side, :data:`MAX_NET_POINTS` in
    all): every form state of a session copies it, so a net of 10^10 points
    would exhaust the memory before the run starts.
    """

    n_u: Annotated[int, Meta(ge=2, le=MAX_NET_SIDE)]
    n_v: Annotated[int, Meta(ge=2, le=MAX_NET_SIDE)]
    degree: tuple[Annotated[int, Meta(ge=1, le=9)], Annotated[int, Meta(ge=1, le=9)]] = (3, 3)
    size_m: tuple[Length, Length] = (1.0, 1.0)
    center_m: tuple[Coordinate, Coordinate, Coordinate] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        if self.n_u * self.n_v > MAX_NET_POINTS:
            raise ValueError(
                f"n_u x n_v = {self.n_u * self.n_v:,} control points is more than a form may "
                f"have here ({MAX_NET_POINTS:,}, ~{MAX_NET_POINTS * 24 / 1e6:.0f} MB a state); "
                "use fewer"
            )
        for n, p, axis in ((self.n_u, self.degree[0], "n_u"), (self.n_v, self.degree[1], "n_v")):
            if n <= p:
                raise ValueError(f"{axis} = {n} control points cannot carry degree {p}; use more")


#: The process of a node whose launch file names none.
MAIN_PROCESS = "main"


class FormSpec(_Table, frozen=True, kw_only=True):
    """A form node: ``shape`` (a factory call) or ``file`` (a saved form).

    Attributes:
        process: the process it runs in (see :class:`ProcessSpec`).
        compaction_tol_m: knot removal after each deformation may move the
            form this far, metres (None: 1e-9 of the form's size; 0: no compaction).
        history_limit_mb: most megabytes its undo history may hold (None: no bound).
    """

    id: Name
    process: Name = MAIN_PROCESS
    shape: FlatPatchShape | None = None
    file: str | None = None
    hardness_n: Annotated[float, Meta(ge=0, le=1e5)] = 2.0
    history_limit: Annotated[int, Meta(gt=0, le=1_000_000)] = 100
    compaction_tol_m: Annotated[float, Meta(ge=0, le=1.0)] | None = None
    history_limit_mb: Annotated[float, Meta(gt=0, le=1e6)] | None = None

    def __post_init__(self) -> None:
        if (self.shape is None) == (self.file is None):
            raise ValueError(
                "give exactly one of 'shape' (e.g. {kind = \"flat_patch\", ...}) or 'file'"
            )


class ToolNodeSpec(_Table, frozen=True, kw_only=True):
    """A tool actor node: its name, its tool, the forms it may touch (in its process)."""

    name: Name
    process: Name = MAIN_PROCESS
    tool: ToolSpecLike
    forms: Annotated[tuple[str, ...], Meta(min_length=1)]
    stiffness_n_per_m: Annotated[float, Meta(ge=0, le=1e8)] = 1000.0
    mailbox_capacity: Annotated[int, Meta(gt=0, le=1_000_000)] = 64


class ScriptedSpec(_Table, frozen=True, kw_only=True):
    """A scripted pose source node: a trajectory of waypoints and timed tool switches."""

    name: Name
    process: Name = MAIN_PROCESS
    rate_hz: Annotated[float, Meta(gt=0, le=10_000)] = 500.0
    waypoints: tuple[Waypoint, ...] = ()
    events: tuple[SelectEvent, ...] = ()


class DeviceSpec(_Table, frozen=True, kw_only=True):
    """The ``[device]`` node: the haptic rig with the haptic loop (replaces ``[[scripted]]``).

    Attributes:
        name: node name (``"device"`` unless given).
        rig: the rig file, resolved against the launch file's folder.
        hand: the simulated rig's scripted hand, or None.
        haptics: overrides of the rig file's ``haptics`` section (checked
            against its schema when the file is read).
        settle_s: how long the node keeps running after the hand's script ends.
        events: timed tool switches, on the rig's time.
        seed: the simulated rig's sensor-noise seed (None: the rig file's ``sim.seed``).
        process: the process it runs in; a process of its own (``"device"``)
            keeps the modeller's work off its cycle.

    With ``system.clock = "sim"`` the device runs in simulated time (backend
    ``sim`` only): the rig in lockstep, one cycle per period of the simulated
    clock, as fast as the machine computes it (see :class:`visurf.nodes.DeviceNode`).
    """

    rig: Annotated[str, Meta(min_length=1)]
    name: Name = "device"
    process: Name = MAIN_PROCESS
    hand: HandSpec | None = None
    haptics: dict[str, Any] = msgspec.field(default_factory=dict)
    settle_s: Annotated[float, Meta(ge=0, le=1e4)] = 0.5
    events: tuple[SelectEvent, ...] = ()
    seed: Annotated[int, Meta(ge=0)] | None = None


class ProcessSpec(_Table, frozen=True, kw_only=True):
    """``[processes.<name>]``: where one process of the launch listens and connects.

    Without it a process listens on a unix socket in the launch's runtime
    folder and connects to the others' there: loopback only. Name endpoints
    to reach another machine (the rig's computer listens on
    ``tcp/0.0.0.0:7447``, the modeller elsewhere connects to ``tcp/rig:7447``).

    Attributes:
        listen: Zenoh locators to listen on, besides the unix socket.
        connect: Zenoh locators to connect to, besides the other processes' sockets.
    """

    listen: tuple[Annotated[str, Meta(min_length=1)], ...] = ()
    connect: tuple[Annotated[str, Meta(min_length=1)], ...] = ()


class RecordSpec(_Table, frozen=True, kw_only=True):
    """``[record]``: where, which topics (empty = all), and the Foxglove channels.

    Attributes:
        path: the MCAP file.
        topics: the topics to record; empty records every topic.
        foxglove: also write the 3D scene in Foxglove's schemas (``/foxglove/...``
            channels beside visurf's own), so Foxglove's 3D panel shows the
            recording; needs the ``foxglove`` extra.
        foxglove_rate_hz: most scene frames per second of the recording.
    """

    path: str
    topics: tuple[names.Topic[Any], ...] = ()
    foxglove: bool = False
    foxglove_rate_hz: Annotated[float, Meta(gt=0, le=30)] = 30.0


class ViewerSpec(_Table, frozen=True, kw_only=True):
    """``[viewer]``: the live views of a run.

    Attributes:
        foxglove: serve the 3D scene to Foxglove over its WebSocket protocol at
            ``"HOST:PORT"`` (``true``: 127.0.0.1:8765; a port of 0 takes any
            free one); it runs beside the forms (the modeller), never in the
            device's process. Anything but a loopback address serves other
            machines too: give it only on purpose.
        rate_hz: most frames per second sent to Foxglove.
    """

    foxglove: str | bool = False
    rate_hz: Annotated[float, Meta(gt=0, le=30)] = 30.0


class LaunchSpec(_Table, frozen=True, kw_only=True):
    """A validated launch file.

    Attributes:
        system: clock, supervision, duration.
        forms: the form nodes (at least one).
        tools: the tool actor nodes.
        scripted: the scripted pose sources.
        device: the haptic device node, or None.
        params: parameters preset by name (numbers, strings, booleans).
        record: recording, or None.
        processes: endpoints of the processes, by name (see :class:`ProcessSpec`);
            each node names its process (``process = "modeller"``, default
            ``"main"``): more than one process runs as a child each, supervised.
        viewer: the live views (Foxglove), or None.
    """

    forms: Annotated[tuple[FormSpec, ...], Meta(min_length=1)]
    system: SystemSpec = SystemSpec()
    tools: tuple[ToolNodeSpec, ...] = ()
    scripted: tuple[ScriptedSpec, ...] = ()
    device: DeviceSpec | None = None
    params: dict[str, Any] = msgspec.field(default_factory=dict)
    record: RecordSpec | None = None
    processes: dict[Name, ProcessSpec] = msgspec.field(default_factory=dict)
    viewer: ViewerSpec | None = None
    _source: str = ""

    @property
    def source(self) -> str:
        """The file it was read from (for messages)."""
        return self._source

    @property
    def clock(self) -> str:
        """``"wall"`` or ``"sim"``."""
        return self.system.clock

    @property
    def strategy(self) -> str:
        """The supervision strategy."""
        return self.system.supervision.strategy

    @property
    def max_restarts(self) -> int:
        """Restarts allowed within :attr:`window_s`."""
        return self.system.supervision.max_restarts

    @property
    def window_s(self) -> float:
        """The window over which restarts are counted, s."""
        return self.system.supervision.window_s

    @property
    def duration_s(self) -> float | None:
        """The cap on the run, s (None: until done)."""
        return self.system.duration_s

    @property
    def end(self) -> str:
        """How the run ends as it should: ``"done"`` or ``"duration"``."""
        return self.system.end

    def process_names(self) -> tuple[str, ...]:
        """Every process that runs a node, sorted."""
        used = {f.process for f in self.forms} | {t.process for t in self.tools}
        used |= {s.process for s in self.scripted}
        if self.device is not None:
            used.add(self.device.process)
        return tuple(sorted(used))

    def only(self, process: str) -> LaunchSpec:
        """This launch with the nodes of ``process`` only (what that process runs)."""
        device = self.device if self.device and self.device.process == process else None
        return msgspec.structs.replace(
            self,
            forms=tuple(f for f in self.forms if f.process == process),
            tools=tuple(t for t in self.tools if t.process == process),
            scripted=tuple(s for s in self.scripted if s.process == process),
            device=device,
        )

    def has_sources(self, process: str) -> bool:
        """Whether ``process`` runs a pose source (the device or a script): it ends the run."""
        device = self.device is not None and self.device.process == process
        return device or any(s.process == process for s in self.scripted)


class _Hooks:
    """msgspec's hooks for the launch file's custom types: tool specs and topic names."""

    def __init__(self, registry: ToolRegistry) -> None:
        self.registry = registry

    def dec_hook(self, type_: type, obj: Any) -> Any:
        if typing.get_origin(type_) is names.Topic:
            if not isinstance(obj, str):
                raise ValueError(f"expected a topic name, got {obj!r}")
            return names.topic(obj)  # ValueError naming the closest names
        return self.registry.dec_hook(type_, obj)

    def resolve(self, type_: type, value: Any) -> Any:
        if typing.get_origin(type_) is names.Topic:
            return str
        return self.registry.resolve(type_, value)


def parse_launch(
    data: Any,
    source: str = "<launch>",
    registry: ToolRegistry | None = None,
    *,
    folder: str | os.PathLike[str] | None = None,
) -> LaunchSpec:
    """Validate an already-parsed launch mapping.

    Args:
        data: the parsed file.
        source: its name, for messages.
        registry: the tool registry that knows the tool kinds (default
            :func:`visurf.tools.default_registry`).
        folder: resolve the forms' relative ``file`` and the device's ``rig``
            against this folder (the launch file's); None leaves them as written.

    Raises:
        ConfigError: one line naming ``source``, the key's JSON path and the reason.
    """
    registry = registry if registry is not None else default_registry()
    if isinstance(data, Mapping) and "_source" in data:
        _fail(source, "$._source", "unknown key")
    hooks = _Hooks(registry)
    spec: LaunchSpec = _schema.convert(
        data,
        LaunchSpec,
        source=source,
        error=ConfigError,
        dec_hook=hooks.dec_hook,
        resolve=hooks.resolve,
    )
    spec = msgspec.structs.replace(spec, _source=source)
    _check(spec, registry)
    return spec if folder is None else _resolved(spec, Path(folder))


def _resolved(spec: LaunchSpec, folder: Path) -> LaunchSpec:
    """``spec`` with relative form files and rig resolved against ``folder``."""
    forms = tuple(
        msgspec.structs.replace(f, file=str((folder / f.file).resolve())) if f.file else f
        for f in spec.forms
    )
    device = spec.device
    if device is not None:
        device = msgspec.structs.replace(device, rig=str((folder / device.rig).resolve()))
    return msgspec.structs.replace(spec, forms=forms, device=device)


def read_launch_data(path: str | os.PathLike[str]) -> tuple[Any, Path]:
    """A launch file's data as parsed (``.toml``, ``.yaml`` or ``.yml``), and its path.

    Raises:
        ConfigError: a missing file or a syntax error (one line naming the file).
    """
    p = Path(path)
    if not p.exists() and not p.suffix:
        for suffix in (".toml", ".yaml", ".yml"):
            if p.with_suffix(suffix).is_file():
                p = p.with_suffix(suffix)
                break
    if p.exists():
        check_file(p, LAUNCH, ConfigError)  # a folder or a FIFO is said so, whatever its name
    if p.suffix.lower() not in (".toml", ".yaml", ".yml"):
        raise ConfigError(
            f"{p}: launch files are .toml, .yaml or .yml, not {p.suffix or 'no suffix'!r}"
        )
    return load_data(p, LAUNCH, ConfigError), p


def _fail(source: str, path: str, reason: str) -> NoReturn:
    _schema.fail(ConfigError, source, path, reason)


def _declared(known: set[str]) -> str:
    return ", ".join(sorted(known)) or "none"


def _check(spec: LaunchSpec, registry: ToolRegistry) -> None:
    """The rules across keys, each failure named by its path."""
    src = spec.source
    if spec.end == "duration" and spec.duration_s is None:
        _fail(src, "$.system.end", 'end = "duration" needs system.duration_s, the run\'s length')
    form_ids = [f.id for f in spec.forms]
    if len(set(form_ids)) != len(form_ids):
        _fail(src, "$.forms", f"form ids must be unique, got {form_ids}")
    tool_names = {t.name for t in spec.tools}
    form_process = {f.id: f.process for f in spec.forms}
    for i, t in enumerate(spec.tools):
        for f in t.forms:
            if f not in form_ids:
                _fail(
                    src,
                    f"$.tools[{i}].forms",
                    f"unknown form {f!r}; declared forms: {_declared(set(form_ids))}",
                )
            if form_process[f] != t.process:
                _fail(
                    src,
                    f"$.tools[{i}].process",
                    f"a tool node runs in the process of the forms it touches: form {f!r} is "
                    f"in {form_process[f]!r}, this tool in {t.process!r}",
                )
        try:
            registry.make(t.tool)  # the tool's own checks of its values, before anything runs
        except ConfigError as err:
            _fail(src, f"$.tools[{i}].tool", str(err))
    for i, s in enumerate(spec.scripted):
        where = f"$.scripted[{i}]"
        if len(s.waypoints) < 2:
            _fail(src, f"{where}.waypoints", f"needs at least 2 waypoints, got {len(s.waypoints)}")
        for j, (a, b) in enumerate(itertools.pairwise(s.waypoints)):
            if not b.t_s > a.t_s:
                _fail(
                    src,
                    f"{where}.waypoints[{j + 1}].t_s",
                    f"must be later than waypoints[{j}].t_s ({a.t_s})",
                )
        _check_events(src, f"{where}.events", s.events, tool_names, registry)
    device = spec.device
    if device is not None:
        _check_events(src, "$.device.events", device.events, tool_names, registry)
        merge_haptics(HapticsParams(), device.haptics, source=src, path="$.device.haptics")
        if spec.scripted:
            _fail(
                src,
                "$.scripted",
                "a launch with a [device] takes its poses from the device; remove [[scripted]] "
                "(or the [device] section)",
            )
    all_names = [t.name for t in spec.tools] + [s.name for s in spec.scripted]
    all_names += [device.name] if device is not None else []
    if len(set(all_names)) != len(all_names):
        _fail(src, "$.tools/scripted", f"node names must be unique, got {all_names}")
    for name in spec.processes:
        if name not in spec.process_names():
            _fail(
                src,
                f"$.processes[{name!r}]",
                f"no node runs in process {name!r}; processes: {', '.join(spec.process_names())}",
            )
    for key, value in spec.params.items():
        where = f"$.params[{key!r}]"
        if not key.startswith("/"):
            _fail(src, where, "parameter names start with '/'")
        if not isinstance(value, int | float | str | bool):
            _fail(src, where, f"expected a number, string or boolean, got {_schema.show(value)}")
        if isinstance(value, float) and not math.isfinite(value):
            _fail(src, where, f"expected a finite number, got {value!r}")


def _check_events(
    source: str,
    where: str,
    events: tuple[SelectEvent, ...],
    tool_names: set[str],
    registry: ToolRegistry,
) -> None:
    for k, event in enumerate(events):
        if event.tool_actor not in tool_names:
            _fail(
                source,
                f"{where}[{k}].tool_actor",
                f"unknown tool actor {event.tool_actor!r}; declared: {_declared(tool_names)}",
            )
        try:
            registry.make(event.tool)  # the switch would be refused mid-run otherwise
        except ConfigError as err:
            _fail(source, f"{where}[{k}].tool", str(err))


def load_launch(path: str | os.PathLike[str], registry: ToolRegistry | None = None) -> LaunchSpec:
    """Read and validate a launch file (``.toml``, ``.yaml`` or ``.yml``).

    Relative ``file`` paths of forms and the device's ``rig`` are resolved
    against the launch file's folder.

    Raises:
        ConfigError: for a missing file, a syntax error, an unknown key or a
            wrong value (one line naming the file, the key's path and the reason).
    """
    data, p = read_launch_data(path)
    return parse_launch(data, str(p), registry, folder=p.parent)
