"""Deformation processes: record, edit and replay tools and their loci (paper, merit 2).

A :class:`DeformationProcess` is an initial form plus steps; each
:class:`ProcessStep` is a tool spec (``{"kind": ..., **params}``, what
:meth:`Tool.spec` returns) and the tool's timestamped locus samples. Replay
builds each step's tool from a :class:`~visurf.tools.ToolRegistry` and feeds
it the loci in order: ``form = tool.deform(form, locus).form``, each changed
form compacted as the form node does (:func:`visurf.tools._compact.compact_deformed`
with the process's ``compaction_tol_m``). Replay is deterministic (same
process, same registry: bit-identical final form), so an edited process
(another tool, another size, moved loci) replays to the edited result.

File format ``visurf.process`` version 1 (JSON, UTF-8)::

    {
      "format": "visurf.process",
      "version": 1,
      "initial_form": { ... a "visurf.form" v1 mapping (see visurf.forms) ... },
      "steps": [
        {
          "tool": {"kind": "push", "size_m": 0.05, ...},        # the tool's spec()
          "loci": [
            {"time_s": 0.0,                                      # seconds, non-decreasing in a step
             "position_m": [x, y, z],                            # metres, world frame
             "orientation_xyzw": [x, y, z, w]},                  # unit quaternion, world from tool
            ...
          ]
        },
        ...
      ]
    }

Version 2 adds one top-level field, ``"compaction_tol_m"``: the form node's
knot-removal tolerance after each deformation, metres (a number >= 0). A
process with no compaction is written as version 1, as before.

Every field is required; unknown fields are rejected. Numbers must be finite
(NaN and infinity are rejected); floats are written with Python's shortest
round-trip ``repr`` so a saved process reads back bit-identically. A reader
rejects another ``format``, a ``version`` newer than it knows, and any
missing, extra or ill-typed field with a :class:`~visurf.errors.FormatError`
naming it (``steps[2].loci[0].position_m``). The file is data: it is parsed
with :mod:`json`, never executed or unpickled; a tool kind in it is only
looked up in the registry the caller passes.
"""

from __future__ import annotations

import json
import logging
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from visurf._atomic import write_json_atomically
from visurf._load import PROCESS, load_data
from visurf.errors import DeformationError, FormatError, InvalidFormError
from visurf.forms import BSplineCurve, BSplineSurface, form_from_dict
from visurf.tools._compact import compact_deformed
from visurf.tools._protocol import Locus
from visurf.tools._registry import ToolRegistry

logger = logging.getLogger(__name__)

PROCESS_FORMAT = "visurf.process"
PROCESS_VERSION = 2
_TOP_FIELDS = ("format", "version", "initial_form", "steps")
_TOP_FIELDS_V2 = (*_TOP_FIELDS, "compaction_tol_m")
_STEP_FIELDS = ("tool", "loci")
_LOCUS_FIELDS = ("time_s", "position_m", "orientation_xyzw")


@dataclass(frozen=True, slots=True)
class ProcessStep:
    """One tool applied along a locus.

    Attributes:
        tool: the tool spec, ``{"kind": ..., **params}`` (JSON-safe; a copy
            is kept, treat it as read-only).
        loci: the tool's locus samples in time order.
    """

    tool: dict[str, Any]
    loci: tuple[Locus, ...] = field(default=())

    def __post_init__(self) -> None:
        if not isinstance(self.tool, Mapping) or not isinstance(self.tool.get("kind"), str):
            raise TypeError(
                f"ProcessStep.tool must be a mapping with a 'kind' string, got {self.tool!r}"
            )
        loci = tuple(self.loci)
        for i, locus in enumerate(loci):
            if not isinstance(locus, Locus):
                raise TypeError(
                    f"ProcessStep.loci[{i}] must be a Locus, got {type(locus).__name__}"
                )
        object.__setattr__(self, "tool", dict(self.tool))
        object.__setattr__(self, "loci", loci)


@dataclass(frozen=True, slots=True)
class DeformationProcess:
    """An initial form and the steps that deform it.

    Attributes:
        initial_form: the form before the first step.
        steps: the steps, applied in order.
        compaction_tol_m: knot-removal tolerance after each changed
            deformation, metres (0: none), as the form node that recorded it.
    """

    initial_form: BSplineCurve | BSplineSurface
    steps: tuple[ProcessStep, ...] = ()
    compaction_tol_m: float = 0.0

    def __post_init__(self) -> None:
        if not isinstance(self.initial_form, BSplineCurve | BSplineSurface):
            raise TypeError(
                f"initial_form must be a BSplineCurve or BSplineSurface, got "
                f"{type(self.initial_form).__name__}"
            )
        steps = tuple(self.steps)
        for i, step in enumerate(steps):
            if not isinstance(step, ProcessStep):
                raise TypeError(f"steps[{i}] must be a ProcessStep, got {type(step).__name__}")
        object.__setattr__(self, "steps", steps)

    def with_step(self, step: ProcessStep) -> DeformationProcess:
        """A new process with ``step`` appended (recording)."""
        return DeformationProcess(self.initial_form, (*self.steps, step), self.compaction_tol_m)

    def edit_step(
        self,
        index: int,
        *,
        tool: Mapping[str, Any] | None = None,
        loci: Sequence[Locus] | None = None,
    ) -> DeformationProcess:
        """A new process whose step ``index`` has another tool spec and/or loci.

        Raises:
            IndexError: if there is no step ``index``.
        """
        old = self.steps[index]
        new = ProcessStep(
            dict(old.tool) if tool is None else dict(tool),
            old.loci if loci is None else tuple(loci),
        )
        steps = list(self.steps)
        steps[index] = new
        return DeformationProcess(self.initial_form, tuple(steps), self.compaction_tol_m)


# --- replay ---------------------------------------------------------------------------


def apply_step(
    form: BSplineCurve | BSplineSurface,
    step: ProcessStep,
    registry: ToolRegistry,
    *,
    index: int = 0,
    compaction_tol_m: float = 0.0,
) -> BSplineCurve | BSplineSurface:
    """Apply one step: build its tool, then deform along every locus sample.

    Each changed form is compacted with ``compaction_tol_m`` (0: not), as the
    form node does. All or nothing: the input form is a value and is never
    changed; on any failure no form is returned.

    Raises:
        DeformationError: naming the step ``index`` (and the locus) when the
            tool cannot be built or a deformation fails.
    """
    kind = step.tool.get("kind")
    try:
        tool = registry.make(step.tool)
    except DeformationError as err:
        raise DeformationError(f"step {index} (tool {kind!r}): {err}") from err
    current = form
    for j, locus in enumerate(step.loci):
        try:
            result = tool.deform(current, locus)
            current = result.form
            if result.changed and compaction_tol_m > 0.0:
                current = compact_deformed(current, result.region, compaction_tol_m).form
        except Exception as err:  # a user tool may fail any way; keep the step atomic
            raise DeformationError(
                f"step {index} (tool {kind!r}), locus {j} at t={locus.time_s!r} s: {err}"
            ) from err
        if not isinstance(current, BSplineCurve | BSplineSurface):
            raise DeformationError(
                f"step {index} (tool {kind!r}), locus {j}: deform returned "
                f"{type(current).__name__}, not a form"
            )
    return current


def replay_process(
    process: DeformationProcess, registry: ToolRegistry
) -> BSplineCurve | BSplineSurface:
    """Replay every step from the initial form and return the final form.

    Deterministic: the same process and registry give a bit-identical form.

    Raises:
        DeformationError: naming the first failing step (no final form then).
    """
    form = process.initial_form
    for i, step in enumerate(process.steps):
        form = apply_step(form, step, registry, index=i, compaction_tol_m=process.compaction_tol_m)
    logger.debug("replayed %d steps", len(process.steps))
    return form


# --- file format ------------------------------------------------------------------------


def process_to_dict(process: DeformationProcess) -> dict[str, Any]:
    """The JSON mapping of a process (layout in the module docstring).

    Raises:
        FormatError: if a tool spec is not JSON-safe (names the step).
    """
    steps = []
    for i, step in enumerate(process.steps):
        try:
            json.dumps(step.tool, allow_nan=False)
        except (TypeError, ValueError) as err:
            raise FormatError(f"steps[{i}].tool is not JSON-safe: {err}") from err
        loci = [
            {
                "time_s": float(locus.time_s),
                "position_m": [float(x) for x in locus.position_m],
                "orientation_xyzw": [float(x) for x in locus.orientation_xyzw],
            }
            for locus in step.loci
        ]
        steps.append({"tool": dict(step.tool), "loci": loci})
    out: dict[str, Any] = {
        "format": PROCESS_FORMAT,
        "version": 1,
        "initial_form": process.initial_form.to_dict(),
        "steps": steps,
    }
    if process.compaction_tol_m != 0.0:
        out["version"] = 2
        out["compaction_tol_m"] = float(process.compaction_tol_m)
    return out


def _fields(data: Any, names: Sequence[str], where: str) -> None:
    if not isinstance(data, dict):
        raise FormatError(f"{where} must be a JSON object, got {type(data).__name__}")
    for name in names:
        if name not in data:
            raise FormatError(f"{where} has no field {name!r}")
    extra = sorted(set(data) - set(names))
    if extra:
        raise FormatError(f"{where} has unknown field {extra[0]!r}")


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise FormatError(f"field {where!r} must be a finite number, got {value!r}")
    return float(value)


def _vector(value: Any, size: int, where: str) -> tuple[float, ...]:
    if not isinstance(value, list) or len(value) != size:
        raise FormatError(f"field {where!r} must be a list of {size} numbers, got {value!r}")
    return tuple(_number(x, f"{where}[{k}]") for k, x in enumerate(value))


def _locus(data: Any, where: str) -> Locus:
    _fields(data, _LOCUS_FIELDS, where)
    quat = _vector(data["orientation_xyzw"], 4, f"{where}.orientation_xyzw")
    if math.fsum(q * q for q in quat) == 0.0:
        raise FormatError(f"field '{where}.orientation_xyzw' is a zero quaternion")
    return Locus(
        position_m=_vector(data["position_m"], 3, f"{where}.position_m"),  # type: ignore[arg-type]
        orientation_xyzw=quat,  # type: ignore[arg-type]
        time_s=_number(data["time_s"], f"{where}.time_s"),
    )


def process_from_dict(data: Any) -> DeformationProcess:
    """Rebuild and validate a process from :func:`process_to_dict` output.

    Raises:
        FormatError: for another format, a future version, or a missing,
            extra or ill-typed field (the message names it).
    """
    if not isinstance(data, dict):
        raise FormatError(f"a process must be a JSON object, got {type(data).__name__}")
    if data.get("format") != PROCESS_FORMAT:
        raise FormatError(f"field 'format' must be {PROCESS_FORMAT!r}, got {data.get('format')!r}")
    version = data.get("version")
    if isinstance(version, bool) or not isinstance(version, int) or version < 1:
        raise FormatError(f"field 'version' must be a positive integer, got {version!r}")
    if version > PROCESS_VERSION:
        raise FormatError(
            f"field 'version' is {version}, newer than this ViSurf reads ({PROCESS_VERSION}); "
            "upgrade ViSurf"
        )
    _fields(data, _TOP_FIELDS if version == 1 else _TOP_FIELDS_V2, "process")
    tol = 0.0
    if version >= 2:
        tol = _number(data["compaction_tol_m"], "compaction_tol_m")
        if tol < 0.0:
            raise FormatError(f"field 'compaction_tol_m' must be >= 0 metres, got {tol!r}")
    try:
        form = form_from_dict(data["initial_form"])
    except (FormatError, InvalidFormError) as err:
        raise FormatError(f"field 'initial_form': {err}") from err
    if not isinstance(data["steps"], list):
        raise FormatError(f"field 'steps' must be a list, got {type(data['steps']).__name__}")
    steps = []
    for i, raw in enumerate(data["steps"]):
        where = f"steps[{i}]"
        _fields(raw, _STEP_FIELDS, where)
        tool = raw["tool"]
        if not isinstance(tool, dict) or not isinstance(tool.get("kind"), str):
            raise FormatError(f"field '{where}.tool' must be an object with a 'kind' string")
        if not isinstance(raw["loci"], list):
            raise FormatError(f"field '{where}.loci' must be a list")
        loci = tuple(_locus(x, f"{where}.loci[{j}]") for j, x in enumerate(raw["loci"]))
        for j in range(1, len(loci)):
            if loci[j].time_s < loci[j - 1].time_s:
                raise FormatError(
                    f"field '{where}.loci[{j}].time_s' ({loci[j].time_s!r}) is earlier than "
                    f"the sample before it ({loci[j - 1].time_s!r}); loci must be in time order"
                )
        steps.append(ProcessStep(tool, loci))
    return DeformationProcess(form, tuple(steps), tol)


def save_process(path: str | os.PathLike[str], process: DeformationProcess) -> None:
    """Write ``process`` to ``path`` atomically (temporary file in the same folder, then rename).

    Raises:
        FormatError: if a tool spec is not JSON-safe (no file is written).
        OSError: if the folder cannot be written.
    """
    write_json_atomically(path, process_to_dict(process))


def load_process(path: str | os.PathLike[str]) -> DeformationProcess:
    """Read a process file (see the module docstring for the format).

    Raises:
        FormatError: for a file that is not a regular, UTF-8, size-capped JSON
            file (see :mod:`visurf._load`), NaN/infinity, another format, a
            future version, or a bad field (named in the message).
    """
    data = load_data(path, PROCESS, FormatError, syntax="json")
    try:
        return process_from_dict(data)
    except FormatError as err:
        raise FormatError(f"{os.fspath(path)}: {err}") from err
