"""Reading the rig file: buses, nodes, PDO mapping, scaling and limits of the haptic rig.

The layout is modelled on ros2_canopen's ``bus.yml``: a ``rig`` section with the
master's settings, ``buses`` by name, ``defaults`` per node role merged into every
node of that role, and ``nodes`` by name. See ``configs/rig.yaml`` for a fully
commented example. Every problem is a :class:`~visurf.errors.ConfigError` that
names the file, the key path and what to write instead.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Mapping
from typing import Any

import yaml

from visurf.errors import ConfigError

from . import _od
from ._rigmodel import (
    BusConfig,
    JointConfig,
    NodeConfig,
    PdoConfig,
    RigConfig,
    SimConfig,
)

logger = logging.getLogger(__name__)

#: Kinematic order of the six joints: three linear then three rotary axes.
JOINT_ORDER: tuple[tuple[str, str], ...] = (
    ("linear", "x"),
    ("linear", "y"),
    ("linear", "z"),
    ("rotary", "x"),
    ("rotary", "y"),
    ("rotary", "z"),
)
ROLES = ("drive", "ft_sensor")
MODES = ("csv", "csp")
STUFFING = ("none", "worst_case")
FOREIGN_SYNC = ("warn", "quick_stop")


class _Section:
    """A mapping read key by key, so unknown keys and wrong types are reported by path."""

    def __init__(self, source: str, path: str, data: Any) -> None:
        if not isinstance(data, Mapping):
            raise ConfigError(f"{source}: {path}: must be a mapping (got {type(data).__name__})")
        self.source = source
        self.path = path
        self.data = dict(data)
        self.used: set[str] = set()

    def error(self, key: str, message: str) -> ConfigError:
        return ConfigError(f"{self.source}: {self.path}.{key}: {message}")

    def get(self, key: str, default: Any = ..., kind: type | tuple[type, ...] = object) -> Any:
        self.used.add(key)
        if key not in self.data:
            if default is ...:
                raise self.error(key, "is required")
            return default
        value = self.data[key]
        if kind is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if not isinstance(value, kind) or (kind is int and isinstance(value, bool)):
            names = kind.__name__ if isinstance(kind, type) else "/".join(k.__name__ for k in kind)
            raise self.error(key, f"must be {names} (got {value!r})")
        return value

    def number(self, key: str, default: Any = ..., *, low: float, high: float) -> float:
        value = self.get(key, default, float)
        if not low <= value <= high:
            raise self.error(key, f"must be within [{low}, {high}] (got {value})")
        return float(value)

    def choice(self, key: str, choices: tuple[str, ...], default: Any = ...) -> str:
        value = self.get(key, default, str)
        if value not in choices:
            raise self.error(key, f"must be one of {', '.join(choices)} (got {value!r})")
        return str(value)

    def sub(self, key: str, default: Any = ...) -> _Section:
        return _Section(self.source, f"{self.path}.{key}", self.get(key, default))

    def done(self) -> None:
        unknown = sorted(set(self.data) - self.used)
        if unknown:
            raise ConfigError(
                f"{self.source}: {self.path}: unknown key(s) {', '.join(map(str, unknown))}; "
                "check the spelling against configs/rig.yaml"
            )


def load_rig(path: str | os.PathLike[str]) -> RigConfig:
    """Read and validate a rig file.

    Args:
        path: the YAML rig file; EDS paths in it are relative to its folder.

    Raises:
        ConfigError: the file is missing, is not YAML, or breaks a rule.
    """
    path = os.fspath(path)
    try:
        with open(path, encoding="utf-8") as fh:
            text = fh.read()
    except OSError as err:
        raise ConfigError(f"cannot read rig file {path}: {err.strerror}") from err
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise ConfigError(f"{path}: not valid YAML: {err}") from err
    return parse_rig(data, source=path, base_dir=os.path.dirname(os.path.abspath(path)))


def parse_rig(data: Any, *, source: str = "<rig>", base_dir: str = ".") -> RigConfig:
    """Validate a rig already parsed from YAML (see :func:`load_rig`).

    Raises:
        ConfigError: a rule is broken; the message names the key and the fix.
    """
    top = _Section(source, "<top>", data)
    rig = top.sub("rig")
    buses = _parse_buses(top.sub("buses"))
    defaults = top.sub("defaults", {})
    role_defaults = {role: dict(defaults.get(role, {}, Mapping)) for role in ROLES}
    defaults.done()
    mode = rig.choice("mode", MODES, "csv")
    nodes_section = top.sub("nodes")
    nodes = []
    for name in nodes_section.data:
        raw = nodes_section.get(name, kind=Mapping)
        role = raw.get("role") if isinstance(raw, Mapping) else None
        merged = {**role_defaults.get(role, {}), **raw} if isinstance(role, str) else raw
        nodes.append(_parse_node(_Section(source, f"nodes.{name}", merged), name, base_dir))
    nodes_section.done()
    ordered = _check_nodes(source, nodes, buses, mode)
    sim = _parse_sim(top.sub("sim", {}))
    top.get("haptics", None)  # the haptic loop's section, read by visurf.drivers.haptics
    config = RigConfig(
        source=source,
        backend=rig.get("backend", "sim", str),
        cycle_hz=rig.number("cycle_hz", 500.0, low=1.0, high=10_000.0),
        mode=mode,
        bus_load_ceiling=rig.number("bus_load_ceiling", 0.70, low=0.01, high=1.0),
        bit_stuffing=rig.choice("bit_stuffing", STUFFING, "none"),
        boot_timeout_s=rig.number("boot_timeout_s", 2.0, low=0.01, high=60.0),
        sdo_timeout_s=rig.number("sdo_timeout_s", 0.3, low=0.005, high=10.0),
        state_timeout_s=rig.number("state_timeout_s", 0.5, low=0.01, high=60.0),
        heartbeat_producer_ms=int(rig.number("heartbeat_producer_ms", 100, low=1, high=65535)),
        heartbeat_consumer_ms=int(rig.number("heartbeat_consumer_ms", 350, low=1, high=65535)),
        pdo_miss_limit=int(rig.number("pdo_miss_limit", 50, low=1, high=1_000_000)),
        buses=buses,
        nodes=ordered,
        sim=sim,
        foreign_sync=rig.choice("foreign_sync", FOREIGN_SYNC, "warn"),
    )
    rig.done()
    top.done()
    if config.heartbeat_consumer_ms <= config.heartbeat_producer_ms:
        raise ConfigError(
            f"{source}: rig.heartbeat_consumer_ms ({config.heartbeat_consumer_ms}) must exceed "
            f"rig.heartbeat_producer_ms ({config.heartbeat_producer_ms}); use about 3x the producer"
        )
    return config


def _parse_buses(section: _Section) -> tuple[BusConfig, ...]:
    buses = []
    for name in section.data:
        bus = section.sub(name)
        bitrate = int(bus.number("bitrate", 1_000_000, low=10_000, high=1_000_000))
        buses.append(
            BusConfig(
                name=str(name),
                interface=bus.get("interface", "virtual", str),
                channel=str(bus.get("channel", kind=(str, int))),
                bitrate=bitrate,
            )
        )
        bus.done()
    section.done()
    if not buses:
        raise section.error("", "declare at least one bus")
    return tuple(buses)


def _parse_pdos(section: _Section, key: str, node_id: int, base_cob: int) -> tuple[PdoConfig, ...]:
    raw = section.get(key, [], list)
    pdos = []
    for i, entry in enumerate(raw):
        path = f"{key}[{i}]"
        cob_id = base_cob + 0x100 * i + node_id
        if isinstance(entry, Mapping):
            entry_section = _Section(section.source, f"{section.path}.{path}", entry)
            objects_raw = entry_section.get("objects", kind=list)
            cob_id = entry_section.get("cob_id", cob_id, int)
            entry_section.done()
        else:
            objects_raw = entry
        if not isinstance(objects_raw, list) or not objects_raw:
            raise section.error(path, "must be a non-empty list of object names")
        objects = tuple(_parse_object(section, f"{path}", obj) for obj in objects_raw)
        if not 0x181 <= cob_id <= 0x57F:
            raise section.error(path, f"cob_id 0x{cob_id:X} is outside the PDO range 0x181..0x57F")
        pdos.append(PdoConfig(number=i + 1, cob_id=cob_id, objects=objects))
    if len(pdos) > 4:
        raise section.error(key, f"at most 4 PDOs are supported (got {len(pdos)})")
    return tuple(pdos)


def _parse_object(section: _Section, path: str, obj: Any) -> tuple[int, int]:
    if isinstance(obj, str) and obj in _od.OBJECT_NAMES:
        return _od.OBJECT_NAMES[obj]
    if isinstance(obj, str) and obj.lower().startswith("0x"):
        index_text, _, sub_text = obj.partition(":")
        try:
            return int(index_text, 16), int(sub_text or "0", 16)
        except ValueError:
            pass
    raise section.error(
        path,
        f"unknown object {obj!r}; use one of {', '.join(_od.OBJECT_NAMES)} or '0xIIII:SS'",
    )


def _parse_node(section: _Section, name: str, base_dir: str) -> NodeConfig:
    role = section.choice("role", ROLES)
    node_id = section.get("node_id", kind=int)
    if not 1 <= node_id <= 127:
        raise section.error("node_id", f"must be 1..127 (got {node_id})")
    eds = section.get("eds", kind=str)
    eds_path = eds if os.path.isabs(eds) else os.path.normpath(os.path.join(base_dir, eds))
    joint = None
    force_scale = torque_scale = 0.0
    frame = "tool"
    if role == "drive":
        joint = _parse_joint(section.sub("joint"))
    else:
        force_scale = section.number("force_n_per_count", low=1e-9, high=1e3)
        torque_scale = section.number("torque_nm_per_count", low=1e-9, high=1e3)
        frame = section.choice("frame", ("tool", "world"), "tool")
    node = NodeConfig(
        name=name,
        role=role,
        bus=section.get("bus", kind=str),
        node_id=node_id,
        eds_path=eds_path,
        rpdos=_parse_pdos(section, "rpdo", node_id, 0x200),
        tpdos=_parse_pdos(section, "tpdo", node_id, 0x180),
        joint=joint,
        force_n_per_count=force_scale,
        torque_nm_per_count=torque_scale,
        sensor_frame=frame,
    )
    section.done()
    return node


def _parse_joint(section: _Section) -> JointConfig:
    direction = section.get("direction", 1, int)
    if direction not in (1, -1):
        raise section.error("direction", f"must be 1 or -1 (got {direction})")
    joint = JointConfig(
        kind=section.choice("kind", ("linear", "rotary")),
        axis=section.choice("axis", ("x", "y", "z")),
        direction=direction,
        position_counts_per_unit=section.number("position_counts_per_unit", low=1e-6, high=1e12),
        velocity_counts_per_unit_per_s=section.number(
            "velocity_counts_per_unit_per_s", low=1e-6, high=1e12
        ),
        position_min=section.number("position_min", low=-1e6, high=1e6),
        position_max=section.number("position_max", low=-1e6, high=1e6),
        velocity_max=section.number("velocity_max", low=1e-9, high=1e6),
        accel_max=section.number("accel_max", low=1e-9, high=1e9),
    )
    section.done()
    if joint.position_min >= joint.position_max:
        raise section.error(
            "position_min",
            f"must be below position_max ({joint.position_min} >= {joint.position_max})",
        )
    if (
        joint.kind == "rotary"
        and joint.axis == "y"
        and max(abs(joint.position_min), abs(joint.position_max)) >= 1.5
    ):
        raise section.error(
            "position_max",
            "the rotary y axis must stay within ±1.5 rad (gimbal singularity at π/2)",
        )
    return joint


def _check_nodes(
    source: str, nodes: list[NodeConfig], buses: tuple[BusConfig, ...], mode: str
) -> tuple[NodeConfig, ...]:
    bus_names = {b.name for b in buses}
    seen: dict[tuple[str, int], str] = {}
    for node in nodes:
        if node.bus not in bus_names:
            raise ConfigError(
                f"{source}: nodes.{node.name}.bus: no bus named {node.bus!r} "
                f"(buses: {', '.join(sorted(bus_names))})"
            )
        key = (node.bus, node.node_id)
        if key in seen:
            raise ConfigError(
                f"{source}: nodes.{node.name}.node_id: {node.node_id} is already used by "
                f"{seen[key]} on bus {node.bus}; give every node on a bus its own id"
            )
        seen[key] = node.name
        _check_pdo_contents(source, node, mode)
    drives: dict[tuple[str, str], NodeConfig] = {}
    for node in nodes:
        if node.joint is not None:
            key2 = (node.joint.kind, node.joint.axis)
            if key2 in drives:
                raise ConfigError(
                    f"{source}: nodes.{node.name}.joint: {key2[0]} {key2[1]} is already "
                    f"driven by {drives[key2].name}"
                )
            drives[key2] = node
    missing = [f"{k} {a}" for k, a in JOINT_ORDER if (k, a) not in drives]
    if missing:
        raise ConfigError(
            f"{source}: nodes: the rig needs six drives (linear x, y, z and rotary x, y, z); "
            f"missing: {', '.join(missing)}"
        )
    sensors = [n for n in nodes if n.role == "ft_sensor"]
    if len(sensors) != 1:
        raise ConfigError(
            f"{source}: nodes: the rig needs exactly one ft_sensor node (got {len(sensors)})"
        )
    return (*(drives[k] for k in JOINT_ORDER), sensors[0])


def _check_pdo_contents(source: str, node: NodeConfig, mode: str) -> None:
    mapped_rx = {obj for pdo in node.rpdos for obj in pdo.objects}
    mapped_tx = {obj for pdo in node.tpdos for obj in pdo.objects}
    if node.role == "drive":
        target = _od.OBJECT_NAMES["target_velocity" if mode == "csv" else "target_position"]
        needed_rx = {_od.OBJECT_NAMES["controlword"], target}
        needed_tx = {_od.OBJECT_NAMES["statusword"], _od.OBJECT_NAMES["position_actual_value"]}
    else:
        if node.rpdos:
            raise ConfigError(
                f"{source}: nodes.{node.name}.rpdo: a sensor has no write path; remove its RPDOs"
            )
        needed_rx = set()
        needed_tx = set(_od.WRENCH_OBJECTS)
    for needed, mapped, key in ((needed_rx, mapped_rx, "rpdo"), (needed_tx, mapped_tx, "tpdo")):
        missing = sorted(needed - mapped)
        if missing:
            labels = ", ".join(_od.object_label(*obj) for obj in missing)
            raise ConfigError(
                f"{source}: nodes.{node.name}.{key}: mode {mode} needs {labels} mapped; "
                f"add {'them' if len(missing) > 1 else 'it'} to a {key.upper()}"
            )


def _parse_sim(section: _Section) -> SimConfig:
    base = SimConfig()
    sim = SimConfig(
        seed=section.get("seed", base.seed, int),
        handle_mass_kg=section.number("handle_mass_kg", base.handle_mass_kg, low=1e-3, high=1e3),
        handle_inertia_kg_m2=section.number(
            "handle_inertia_kg_m2", base.handle_inertia_kg_m2, low=1e-7, high=1e3
        ),
        velocity_loop_gain_per_s=section.number(
            "velocity_loop_gain_per_s", base.velocity_loop_gain_per_s, low=1.0, high=1e5
        ),
        force_noise_n=section.number("force_noise_n", base.force_noise_n, low=0.0, high=1e3),
        torque_noise_nm=section.number("torque_noise_nm", base.torque_noise_nm, low=0.0, high=1e3),
    )
    section.done()
    return sim
