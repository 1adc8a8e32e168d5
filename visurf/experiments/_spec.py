"""Experiment specs: a base, axes over its parameters, metrics (TOML, checked with msgspec).

A spec file (``configs/experiments/*.toml``)::

    name = "tool-size"                        # default: the file's stem
    base = { process = "demo.process.json" }  # or { launch = "sculpt_sim.toml" }
    metrics = ["max_deviation_m", "groove_depth_m"]   # default: every built-in metric
    batch_min_s = 0.1                         # least work per Dask task, s

    [sweep]
    mode = "grid"                             # every combination; "sample": `samples` draws
    seed = 0                                  # the draws' seed, and each variant's seed

    [[axes]]
    path = "steps[kind=trowel].tool.width_m"  # see visurf.experiments._paths
    values = [0.03, 0.05, 0.07]

    [[axes]]
    path = "steps[kind=curving].tool.radius_m"
    range = { start = 0.02, stop = 0.04, num = 3 }   # evenly spaced, both ends included

In ``sample`` mode an axis may also draw ``uniform = [low, high]`` or
``log_uniform = [low, high]``; ``values`` and ``range`` are then drawn from
with equal chances. The path ``seed`` sets the variant's seed (whole numbers).

The file is converted with :func:`visurf._schema.convert`, so a mistake is
one :class:`~visurf.errors.ConfigError` line naming the file, the key's path
and the reason; each axis value is also checked against the base's own schema
before anything runs (:meth:`visurf.experiments.Base.check_edit`)::

    tool_size.toml: $.axes[0].values[1]: steps[*].tool.radius_m = -0.01: ...
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import os
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

import msgspec
import numpy as np
from msgspec import Meta

import visurf
from visurf import _schema
from visurf.errors import ConfigError
from visurf.experiments._paths import Key, Token, parse_path

#: The path that sets a variant's seed.
SEED_PATH = "seed"

Positive = Annotated[float, Meta(gt=0)]
PathText = Annotated[
    str,
    Meta(min_length=1, description="a parameter path like 'steps[*].tool.radius_m'"),
]


class _Table(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """A table of a spec file: unknown keys are refused."""


class BaseSpec(_Table, frozen=True, kw_only=True):
    """What every variant starts from: a process file or a launch file (exactly one).

    Attributes:
        process: a ``visurf.process`` file, replayed with the variant's edits.
        launch: a launch file, run closed loop in simulated time.
        stiffness_n_per_m: a process base's tool stiffness for the contact
            force, N/m (default 1000, the tool node's); a launch file has its own.
        hardness_n: a process base's form hardness, N (default 2, the form node's).
    """

    process: str | None = None
    launch: str | None = None
    stiffness_n_per_m: Annotated[float, Meta(ge=0)] | None = None
    hardness_n: Annotated[float, Meta(ge=0)] | None = None

    def __post_init__(self) -> None:
        if (self.process is None) == (self.launch is None):
            raise ValueError('give exactly one of process = "FILE.json" or launch = "FILE.toml"')
        if self.launch is not None and (self.stiffness_n_per_m, self.hardness_n) != (None, None):
            raise ValueError(
                "stiffness_n_per_m and hardness_n are a process base's; a launch file sets "
                "its tools' stiffness and forms' hardness itself"
            )


class RangeSpec(_Table, frozen=True, kw_only=True):
    """``num`` evenly spaced values from ``start`` to ``stop``, both included."""

    start: float
    stop: float
    num: Annotated[int, Meta(ge=1, le=100_000)]


class AxisSpec(_Table, frozen=True, kw_only=True):
    """One axis: a parameter path and the values it takes (one way of giving them).

    Attributes:
        path: where the value goes in the base.
        name: the column name in the results (default: the path's last key).
        values: the values, as written.
        range: evenly spaced numbers.
        uniform: draws in ``[low, high)`` (sample mode).
        log_uniform: draws evenly in log between ``low`` and ``high`` (sample mode).
    """

    path: PathText
    name: Annotated[str, Meta(min_length=1)] | None = None
    values: (
        Annotated[tuple[Any, ...], Meta(min_length=1, description="a non-empty array of values")]
        | None
    ) = None
    range: RangeSpec | None = None
    uniform: tuple[float, float] | None = None
    log_uniform: tuple[Positive, Positive] | None = None

    def __post_init__(self) -> None:
        given = [k for k in ("values", "range", "uniform", "log_uniform") if getattr(self, k)]
        if len(given) != 1:
            raise ValueError(
                "give exactly one of values = [...], range = {start, stop, num}, "
                f"uniform = [low, high] or log_uniform = [low, high] (got {', '.join(given) or 'none'})"
            )
        for key in ("uniform", "log_uniform"):
            bounds = getattr(self, key)
            if bounds is not None and not bounds[0] < bounds[1]:
                raise ValueError(f"{key} = [low, high] needs low < high, got {list(bounds)}")

    def listed(self) -> tuple[Any, ...] | None:
        """The axis's values when it lists them (``values`` or ``range``), else None."""
        if self.values is not None:
            return self.values
        if self.range is not None:
            r = self.range
            whole = float(r.start).is_integer() and float(r.stop).is_integer()
            out = [float(x) for x in np.linspace(r.start, r.stop, r.num)]
            if whole and all(x.is_integer() for x in out):
                return tuple(int(x) for x in out)
            return tuple(out)
        return None


class SweepSpec(_Table, frozen=True, kw_only=True):
    """How the axes combine.

    Attributes:
        mode: ``"grid"`` (every combination) or ``"sample"`` (``samples`` draws).
        samples: how many variants sample mode draws.
        seed: the draws' seed; also each variant's seed unless an axis sets it.
    """

    mode: Literal["grid", "sample"] = "grid"
    samples: Annotated[int, Meta(ge=1, le=1_000_000)] | None = None
    seed: Annotated[int, Meta(ge=0)] = 0

    def __post_init__(self) -> None:
        if self.mode == "sample" and self.samples is None:
            raise ValueError('mode = "sample" needs samples = N, how many variants to draw')
        if self.mode == "grid" and self.samples is not None:
            raise ValueError('samples is for mode = "sample"; a grid takes every combination')


class ExperimentSpec(_Table, frozen=True, kw_only=True):
    """A validated spec file (see the module docstring).

    Attributes:
        base: what every variant starts from.
        axes: the parameters swept.
        name: the experiment's name.
        sweep: how the axes combine.
        metrics: metric names (default: every built-in one).
        batch_min_s: the least work one Dask task should do, s (Dask's per-task
            overhead is ~10x a process pool's: small variants are batched).
        contact_sheet: render every variant's final form onto one picture.
    """

    base: BaseSpec
    axes: Annotated[tuple[AxisSpec, ...], Meta(min_length=1)]
    name: Annotated[str, Meta(min_length=1)] | None = None
    sweep: SweepSpec = SweepSpec()
    metrics: tuple[Annotated[str, Meta(min_length=1)], ...] = ()
    batch_min_s: Annotated[float, Meta(ge=0, le=3600)] = 0.1
    contact_sheet: bool = True
    _source: str = ""
    _folder: str = ""

    @property
    def source(self) -> str:
        """The file it was read from (for messages)."""
        return self._source

    def resolve(self, relative: str) -> Path:
        """A path of the spec, relative to the spec file's folder."""
        return (Path(self._folder) / relative).resolve()


@dataclass(frozen=True, slots=True)
class Variant:
    """One point of the sweep, resolved.

    Attributes:
        index: its place in the sweep (grid order, or draw order).
        params: ``(path, value)`` per axis, in axis order (the seed axis too).
        seed: the variant's seed (jitter, sensor noise).
        key: content hash of the resolved parameters, the base and the ViSurf
            version: a finished variant with this key need not run again.
    """

    index: int
    params: tuple[tuple[str, Any], ...]
    seed: int
    key: str


def load_spec(path: str | os.PathLike[str]) -> ExperimentSpec:
    """Read and validate a spec file (TOML).

    Raises:
        ConfigError: a missing file, a syntax error, or a key that does not fit
            (one line naming the file, the key's path and the reason).
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as err:
        raise ConfigError(f"{p}: cannot read experiment spec: {err.strerror or err}") from err
    if p.suffix != ".toml":
        raise ConfigError(f"{p}: experiment specs are .toml files, not {p.suffix or 'no suffix'!r}")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"{p}: syntax error: {err}") from err
    return parse_spec(data, str(p), folder=str(p.parent))


def parse_spec(data: Any, source: str = "<spec>", *, folder: str = ".") -> ExperimentSpec:
    """Validate an already-parsed spec mapping (paths relative to ``folder``).

    Raises:
        ConfigError: one line naming ``source``, the key's path and the reason.
    """
    if isinstance(data, dict) and any(k in data for k in ("_source", "_folder")):
        _schema.fail(ConfigError, source, "$", "unknown key _source / _folder")
    spec: ExperimentSpec = _schema.convert(data, ExperimentSpec, source=source, error=ConfigError)
    for i, axis in enumerate(spec.axes):
        where = f"$.axes[{i}]"
        try:
            parse_path(axis.path)
        except ValueError as err:
            _schema.fail(ConfigError, source, f"{where}.path", str(err))
        if spec.sweep.mode == "grid" and axis.listed() is None:
            _schema.fail(
                ConfigError,
                source,
                where,
                'uniform and log_uniform draw at random: use them with [sweep] mode = "sample"',
            )
        if axis.path == SEED_PATH:
            for k, value in enumerate(axis.listed() or ()):
                if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                    _schema.fail(
                        ConfigError,
                        source,
                        f"{where}.values[{k}]",
                        f"a seed is a whole number >= 0, got {_schema.show(value)}",
                    )
            if axis.uniform is not None or axis.log_uniform is not None:
                _schema.fail(ConfigError, source, where, "seeds are listed, not drawn")
    paths = [a.path for a in spec.axes]
    for i, p in enumerate(paths):
        if p in paths[:i]:
            _schema.fail(ConfigError, source, f"$.axes[{i}].path", f"{p!r} is swept twice")
    names = column_names(spec)
    if len(set(names)) != len(names):
        _schema.fail(
            ConfigError, source, "$.axes", f"column names repeat: {names}; give name = ..."
        )
    name = spec.name or Path(source).stem
    return msgspec.structs.replace(spec, name=name, _source=source, _folder=folder)


def column_names(spec: ExperimentSpec) -> list[str]:
    """The results column of every axis: its ``name``, else its path's last key (else the path)."""
    last = []
    for axis in spec.axes:
        tokens: tuple[Token, ...] = parse_path(axis.path)
        keys = [t.name for t in tokens if isinstance(t, Key)]
        last.append(keys[-1] if keys else axis.path)
    out = []
    for axis, short in zip(spec.axes, last, strict=True):
        if axis.name is not None:
            out.append(axis.name)
        else:
            out.append(short if last.count(short) == 1 else axis.path)
    return out


def _canonical(value: Any) -> str:
    return json.dumps(value, sort_keys=True, separators=(",", ":"), allow_nan=False)


def variant_key(
    base_digest: str, params: tuple[tuple[str, Any], ...], seed: int, metrics: tuple[str, ...]
) -> str:
    """The content hash of a variant: base, resolved parameters, seed, metrics, ViSurf version."""
    text = _canonical(
        {
            "visurf": visurf.__version__,
            "base": base_digest,
            "params": [[p, v] for p, v in params],
            "seed": seed,
            "metrics": list(metrics),
        }
    )
    return hashlib.sha256(text.encode()).hexdigest()


def expand(spec: ExperimentSpec, base_digest: str, metrics: tuple[str, ...]) -> list[Variant]:
    """Every variant of the sweep, in order (the same spec always gives the same list).

    Grid: every combination, the first axis varying slowest. Sample: ``samples``
    draws from a PCG64 generator seeded by ``sweep.seed``, axis by axis.
    """
    axes = spec.axes
    if spec.sweep.mode == "grid":
        rows = list(itertools.product(*(a.listed() or () for a in axes)))
    else:
        rng = np.random.Generator(np.random.PCG64(spec.sweep.seed))
        rows = [tuple(_draw(a, rng) for a in axes) for _ in range(spec.sweep.samples or 0)]
    out = []
    for i, row in enumerate(rows):
        params = tuple((a.path, v) for a, v in zip(axes, row, strict=True))
        seed = next((int(v) for p, v in params if p == SEED_PATH), spec.sweep.seed)
        out.append(Variant(i, params, seed, variant_key(base_digest, params, seed, metrics)))
    return out


def _draw(axis: AxisSpec, rng: np.random.Generator) -> Any:
    listed = axis.listed()
    if listed is not None:
        return listed[int(rng.integers(len(listed)))]
    if axis.uniform is not None:
        lo, hi = axis.uniform
        return float(rng.uniform(lo, hi))
    lo, hi = axis.log_uniform or (1.0, 1.0)  # __post_init__: exactly one way is given
    return float(math.exp(rng.uniform(math.log(lo), math.log(hi))))
