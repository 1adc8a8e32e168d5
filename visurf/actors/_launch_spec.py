"""Launch files: parse (safe TOML / YAML) and validate into a :class:`LaunchSpec`.

A launch file declares the system (clock, supervision), the forms, the tool
actors, the scripted input nodes or the haptic device (``[device]``, see
:mod:`visurf.drivers.haptics._node`), parameters and recording. Everything is
data: TOML through :mod:`tomllib`, YAML through ``yaml.safe_load``. Unknown
keys and wrong types are rejected with :class:`~visurf.errors.ConfigError`
naming the file, the key (``tools[0].stiffness_n_per_m``) and the reason.
See ``configs/launch/*.toml`` for examples.
"""

from __future__ import annotations

import logging
import os
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import yaml

from visurf.actors._scripted import SelectEvent, Waypoint
from visurf.errors import ConfigError

logger = logging.getLogger(__name__)

_NUM = (int, float)


@dataclass(frozen=True, slots=True)
class FormSpec:
    """A form node: ``shape`` (factory call) or ``file`` (a saved form).

    ``compaction_tol_m``: knot removal after each deformation may move the form
    this far, metres (None: 1e-9 of the form's size; 0: no compaction).
    ``history_limit_mb``: most megabytes its undo history may hold (None: no bound).
    """

    id: str
    shape: dict[str, Any] | None
    file: str | None
    hardness_n: float
    history_limit: int
    compaction_tol_m: float | None = None
    history_limit_mb: float | None = None


@dataclass(frozen=True, slots=True)
class ToolSpec:
    """A tool actor node."""

    name: str
    tool: dict[str, Any]
    forms: tuple[str, ...]
    stiffness_n_per_m: float
    mailbox_capacity: int


@dataclass(frozen=True, slots=True)
class ScriptedSpec:
    """A scripted pose source node."""

    name: str
    rate_hz: float
    waypoints: tuple[Waypoint, ...]
    events: tuple[SelectEvent, ...]


@dataclass(frozen=True, slots=True)
class DeviceSpec:
    """The ``[device]`` node: the haptic rig with the haptic loop (replaces ``[[scripted]]``).

    Attributes:
        name: node name (``"device"`` unless given).
        rig: the rig file, resolved against the launch file's folder.
        hand: the simulated rig's scripted hand as data (see
            :func:`visurf.drivers.haptics.hand_from_mapping`), or None.
        haptics: overrides of the rig file's ``haptics`` section.
        settle_s: how long the node keeps running after the hand's script ends.
        events: timed tool switches, on the rig's time.
    """

    name: str
    rig: str
    hand: dict[str, Any] | None
    haptics: dict[str, Any]
    settle_s: float
    events: tuple[SelectEvent, ...] = ()


@dataclass(frozen=True, slots=True)
class RecordSpec:
    """Recording: where, and which topics (empty = all)."""

    path: str
    topics: tuple[str, ...]


@dataclass(frozen=True, slots=True)
class LaunchSpec:
    """A validated launch file."""

    source: str
    clock: str
    strategy: str
    max_restarts: int
    window_s: float
    duration_s: float | None
    forms: tuple[FormSpec, ...]
    tools: tuple[ToolSpec, ...]
    scripted: tuple[ScriptedSpec, ...]
    params: dict[str, Any] = field(default_factory=dict)
    record: RecordSpec | None = None
    device: DeviceSpec | None = None
    #: How the run ends as it should: ``"done"`` (every script played, every
    #: actor idle; reaching ``duration_s`` is then a failure, the cap is a
    #: safety net) or ``"duration"`` (the run lasts ``duration_s``).
    end: str = "done"


#: The values of ``system.end``.
RUN_ENDS = ("done", "duration")


class _Checker:
    """Reads a mapping key by key, complaining in the launch file's terms."""

    def __init__(self, source: str, data: Any, where: str) -> None:
        self.source = source
        self.where = where
        if not isinstance(data, dict):
            self.fail(where or "(top level)", f"must be a table, got {type(data).__name__}")
        self.data: dict[str, Any] = data
        self.used: set[str] = set()

    def fail(self, key: str, reason: str) -> None:
        raise ConfigError(f"{self.source}: {key}: {reason}")

    def key(self, name: str) -> str:
        return f"{self.where}.{name}" if self.where else name

    def get(
        self, name: str, types: type | tuple[type, ...], default: Any = ..., check: Any = None
    ) -> Any:
        self.used.add(name)
        if name not in self.data:
            if default is ...:
                self.fail(self.key(name), "is required")
            return default
        value = self.data[name]
        ok = isinstance(value, types) and not (
            isinstance(value, bool) and bool not in _as_tuple(types)
        )
        if not ok:
            names = " or ".join(t.__name__ for t in _as_tuple(types))
            self.fail(self.key(name), f"must be {names}, got {type(value).__name__} {value!r}")
        if check is not None:
            reason = check(value)
            if reason:
                self.fail(self.key(name), reason)
        return value

    def sub(self, name: str, default: Any = ...) -> _Checker | None:
        value = self.get(name, dict, default)
        return None if value is None else _Checker(self.source, value, self.key(name))

    def items(self, name: str) -> list[_Checker]:
        value = self.get(name, list, [])
        return [_Checker(self.source, v, f"{self.key(name)}[{i}]") for i, v in enumerate(value)]

    def done(self) -> None:
        unknown = sorted(set(self.data) - self.used)
        if unknown:
            self.fail(
                self.key(unknown[0]),
                f"unknown key (allowed here: {', '.join(sorted(self.used))})",
            )


def _as_tuple(types: type | tuple[type, ...]) -> tuple[type, ...]:
    return types if isinstance(types, tuple) else (types,)


def _positive(v: Any) -> str:
    return "" if v > 0 else f"must be > 0, got {v}"


def _non_negative(v: Any) -> str:
    return "" if v >= 0 else f"must be >= 0, got {v}"


def _vec(n: int) -> Any:
    def check(v: Any) -> str:
        if len(v) != n or not all(isinstance(x, _NUM) and not isinstance(x, bool) for x in v):
            return f"must be a list of {n} numbers, got {v!r}"
        return ""

    return check


def _tool_dict(v: Any) -> str:
    return "" if isinstance(v.get("kind"), str) else "must have a string 'kind'"


def _float_or_none(value: Any) -> float | None:
    return None if value is None else float(value)


def _form_spec(c: _Checker) -> FormSpec:
    fid = c.get(
        "id",
        str,
        check=lambda v: "" if v and "/" not in v else "must be a non-empty name without '/'",
    )
    shape = c.get("shape", dict, None, check=_tool_dict)
    file = c.get("file", str, None)
    if (shape is None) == (file is None):
        c.fail(c.where, "give exactly one of 'shape' (e.g. {kind = \"flat_patch\", ...}) or 'file'")
    spec = FormSpec(
        id=fid,
        shape=shape,
        file=file,
        hardness_n=float(c.get("hardness_n", _NUM, 2.0, check=_non_negative)),
        history_limit=c.get("history_limit", int, 100, check=_positive),
        compaction_tol_m=_float_or_none(c.get("compaction_tol_m", _NUM, None, check=_non_negative)),
        history_limit_mb=_float_or_none(c.get("history_limit_mb", _NUM, None, check=_positive)),
    )
    c.done()
    return spec


def _tool_spec(c: _Checker, form_ids: set[str]) -> ToolSpec:
    forms = c.get(
        "forms",
        list,
        check=lambda v: (
            ""
            if v and all(isinstance(x, str) for x in v)
            else "must be a non-empty list of form ids"
        ),
    )
    for f in forms:
        if f not in form_ids:
            c.fail(
                c.key("forms"),
                f"unknown form {f!r}; declared forms: {', '.join(sorted(form_ids)) or 'none'}",
            )
    spec = ToolSpec(
        name=c.get("name", str, check=lambda v: "" if v else "must not be empty"),
        tool=dict(c.get("tool", dict, check=_tool_dict)),
        forms=tuple(forms),
        stiffness_n_per_m=float(c.get("stiffness_n_per_m", _NUM, 1000.0, check=_non_negative)),
        mailbox_capacity=c.get("mailbox_capacity", int, 64, check=_positive),
    )
    c.done()
    return spec


def _scripted_spec(c: _Checker, tool_names: set[str]) -> ScriptedSpec:
    name = c.get("name", str, check=lambda v: "" if v else "must not be empty")
    rate = float(c.get("rate_hz", _NUM, 500.0, check=_positive))
    waypoints = []
    for w in c.items("waypoints"):
        waypoints.append(
            Waypoint(
                t_s=float(w.get("t_s", _NUM, check=_non_negative)),
                position_m=tuple(float(x) for x in w.get("position_m", list, check=_vec(3))),  # type: ignore[arg-type]
                orientation_xyzw=tuple(  # type: ignore[arg-type]
                    float(x)
                    for x in w.get("orientation_xyzw", list, [0.0, 0.0, 0.0, 1.0], check=_vec(4))
                ),
            )
        )
        w.done()
    if len(waypoints) < 2:
        c.fail(c.key("waypoints"), f"needs at least 2 waypoints, got {len(waypoints)}")
    for i in range(1, len(waypoints)):
        if not waypoints[i].t_s > waypoints[i - 1].t_s:
            c.fail(
                c.key(f"waypoints[{i}].t_s"),
                f"must be later than waypoints[{i - 1}].t_s ({waypoints[i - 1].t_s})",
            )
    events = _events(c, tool_names)
    c.done()
    return ScriptedSpec(name, rate, tuple(waypoints), events)


def _events(c: _Checker, tool_names: set[str]) -> tuple[SelectEvent, ...]:
    events = []
    for e in c.items("events"):
        target = e.get("tool_actor", str)
        if target not in tool_names:
            e.fail(
                e.key("tool_actor"),
                f"unknown tool actor {target!r}; declared: {', '.join(sorted(tool_names)) or 'none'}",
            )
        events.append(
            SelectEvent(
                float(e.get("t_s", _NUM, check=_non_negative)),
                target,
                dict(e.get("tool", dict, check=_tool_dict)),
            )
        )
        e.done()
    return tuple(events)


def _device_spec(c: _Checker, tool_names: set[str]) -> DeviceSpec:
    from visurf.drivers.haptics import HapticsParams, hand_from_mapping, merge_haptics

    name = c.get("name", str, "device", check=lambda v: "" if v else "must not be empty")
    rig = c.get("rig", str, check=lambda v: "" if v else "must name a rig file")
    hand = c.get("hand", dict, None)
    haptics = c.get("haptics", dict, {})
    try:
        if hand is not None:
            hand_from_mapping(hand, where=c.key("hand"))
        merge_haptics(HapticsParams(), haptics, where=c.key("haptics"))
    except ConfigError as err:
        raise ConfigError(f"{c.source}: {err}") from err
    spec = DeviceSpec(
        name=name,
        rig=rig,
        hand=None if hand is None else dict(hand),
        haptics=dict(haptics),
        settle_s=float(c.get("settle_s", _NUM, 0.5, check=_non_negative)),
        events=_events(c, tool_names),
    )
    c.done()
    return spec


def parse_launch(data: Any, source: str = "<launch>") -> LaunchSpec:
    """Validate an already-parsed launch mapping.

    Raises:
        ConfigError: naming ``source``, the key and the reason.
    """
    top = _Checker(source, data, "")
    system = top.sub("system", {}) or _Checker(source, {}, "system")
    clock = system.get(
        "clock",
        str,
        "wall",
        check=lambda v: "" if v in ("wall", "sim") else f"must be 'wall' or 'sim', got {v!r}",
    )
    sup = system.sub("supervision", {}) or _Checker(source, {}, "system.supervision")
    strategy = sup.get(
        "strategy",
        str,
        "restart",
        check=lambda v: (
            "" if v in ("restart", "stop") else f"must be 'restart' or 'stop', got {v!r}"
        ),
    )
    max_restarts = sup.get("max_restarts", int, 3, check=_non_negative)
    window_s = float(sup.get("window_s", _NUM, 60.0, check=_positive))
    sup.done()
    duration = system.get("duration_s", _NUM, None, check=_positive)
    end = system.get(
        "end",
        str,
        "done",
        check=lambda v: "" if v in RUN_ENDS else f"must be 'done' or 'duration', got {v!r}",
    )
    if end == "duration" and duration is None:
        system.fail(
            system.key("end"), 'end = "duration" needs system.duration_s, the run\'s length'
        )
    system.done()

    forms = tuple(_form_spec(c) for c in top.items("forms"))
    if not forms:
        top.fail("forms", "at least one form is required")
    form_ids = [f.id for f in forms]
    if len(set(form_ids)) != len(form_ids):
        top.fail("forms", f"form ids must be unique, got {form_ids}")
    tools = tuple(_tool_spec(c, set(form_ids)) for c in top.items("tools"))
    names = [t.name for t in tools]
    scripted = tuple(_scripted_spec(c, set(names)) for c in top.items("scripted"))
    dev = top.sub("device", None)
    device = None if dev is None else _device_spec(dev, set(names))
    if device is not None and clock == "sim":
        top.fail("system.clock", 'a [device] runs in real time: use clock = "wall"')
    if device is not None and scripted:
        top.fail(
            "scripted",
            "a launch with a [device] takes its poses from the device; remove [[scripted]] "
            "(or the [device] section)",
        )
    all_names = names + [s.name for s in scripted] + ([device.name] if device else [])
    if len(set(all_names)) != len(all_names):
        top.fail("tools/scripted", f"node names must be unique, got {all_names}")

    params = top.get("params", dict, {})
    for k, v in params.items():
        if not isinstance(k, str) or not k.startswith("/"):
            top.fail(f"params.{k}", "parameter names start with '/'")
        if not isinstance(v, int | float | str | bool):
            top.fail(f"params.{k}", f"must be a number, string or boolean, got {type(v).__name__}")
    rec = top.sub("record", None)
    record = None
    if rec is not None:
        topics = rec.get(
            "topics",
            list,
            [],
            check=lambda v: (
                ""
                if all(isinstance(x, str) and x.startswith("/") for x in v)
                else "must be a list of topic names starting with '/'"
            ),
        )
        record = RecordSpec(rec.get("path", str), tuple(topics))
        rec.done()
    top.done()
    return LaunchSpec(
        source=source,
        clock=clock,
        strategy=strategy,
        max_restarts=max_restarts,
        window_s=window_s,
        duration_s=None if duration is None else float(duration),
        end=end,
        forms=forms,
        tools=tools,
        scripted=scripted,
        params=dict(params),
        record=record,
        device=device,
    )


def load_launch(path: str | os.PathLike[str]) -> LaunchSpec:
    """Read and validate a launch file (``.toml``, ``.yaml`` or ``.yml``).

    Relative ``file`` paths of forms are resolved against the launch file's folder.

    Raises:
        ConfigError: for a missing file, a syntax error, an unknown key or a wrong type.
    """
    p = Path(path)
    if not p.exists() and not p.suffix:
        for suffix in (".toml", ".yaml", ".yml"):
            if p.with_suffix(suffix).is_file():
                p = p.with_suffix(suffix)
                break
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as err:
        raise ConfigError(f"{p}: cannot read launch file: {err.strerror or err}") from err
    try:
        if p.suffix == ".toml":
            data = tomllib.loads(text)
        elif p.suffix in (".yaml", ".yml"):
            data = yaml.safe_load(text)
        else:
            raise ConfigError(f"{p}: launch files are .toml, .yaml or .yml, not {p.suffix!r}")
    except (tomllib.TOMLDecodeError, yaml.YAMLError) as err:
        raise ConfigError(f"{p}: syntax error: {err}") from err
    spec = parse_launch(data, str(p))
    resolved = tuple(
        replace(f, file=str((p.parent / f.file).resolve()) if f.file else None) for f in spec.forms
    )
    device = spec.device
    if device is not None:
        device = replace(device, rig=str((p.parent / device.rig).resolve()))
    return LaunchSpec(**{**_fields(spec), "forms": resolved, "device": device})


def _fields(spec: LaunchSpec) -> dict[str, Any]:
    return {name: getattr(spec, name) for name in LaunchSpec.__dataclass_fields__}
