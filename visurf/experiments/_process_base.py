"""A process file as an experiment's base: the recorded process replayed with each variant's edits.

The paths an axis may set (``SEL`` is ``*``, a step index or ``kind=NAME``)::

    steps[SEL].tool              a whole tool spec ({kind = "curving", radius_m = 0.02})
    steps[SEL].tool.PARAM        one parameter of the step's tool (checked by the tool's spec)
    steps[SEL].loci.offset_m     [x, y, z] added to every locus position of the step, m
    steps[SEL].loci.jitter_m     Gaussian noise of this standard deviation added to every
                                 locus position of the step, m (drawn from the variant's seed)
    compaction_tol_m             the form node's knot-removal tolerance, m
    seed                         the variant's seed

The replay is a form node's (:func:`replay_variant`): each locus deforms the
form with the step's tool, a changed form is compacted, and a deformation the
tool refuses (``DeformationError``) leaves the form as it was and is counted
(``deformations_refused``), as a form node does. The variant's process file
holds the loci applied, so it replays bit for bit to the variant's form.
Each locus is also collided before it deforms, for the contact metrics: the
force is what a tool actor would feed back, ``min(stiffness * penetration,
hardness)``, with the base's ``stiffness_n_per_m`` and ``hardness_n``.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any

import msgspec
import numpy as np
from msgspec import Meta

from visurf import _schema
from visurf.errors import ConfigError, DeformationError, FormatError
from visurf.experiments._outcome import ContactTrace
from visurf.experiments._paths import Token, set_in
from visurf.forms import BSplineCurve, BSplineSurface
from visurf.tools import (
    DeformationProcess,
    Locus,
    ProcessStep,
    ToolRegistry,
    compact_deformed,
    load_process,
)

Vec3 = tuple[float, float, float]


class _LociEdit(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    offset_m: Vec3 = (0.0, 0.0, 0.0)
    jitter_m: Annotated[float, Meta(ge=0, le=1.0)] = 0.0


class _StepEdit(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    tool: dict[str, Any]
    loci: _LociEdit = _LociEdit()


class _ProcessEdit(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    steps: tuple[_StepEdit, ...]
    compaction_tol_m: Annotated[float, Meta(ge=0)] = 0.0
    seed: Annotated[int, Meta(ge=0)] = 0


def _sheet(process: DeformationProcess, seed: int) -> dict[str, Any]:
    """The editable parameters of a process, as plain data the paths address."""
    return {
        "steps": [
            {"tool": dict(step.tool), "loci": {"offset_m": [0.0, 0.0, 0.0], "jitter_m": 0.0}}
            for step in process.steps
        ],
        "compaction_tol_m": process.compaction_tol_m,
        "seed": seed,
    }


def edited_process(
    process: DeformationProcess,
    edits: Sequence[tuple[tuple[Token, ...], Any]],
    seed: int,
    registry: ToolRegistry,
    *,
    source: str = "process",
) -> DeformationProcess:
    """``process`` with the edits applied: tools, loci offsets and jitter, tolerance.

    Raises:
        ValueError: a path that selects nothing, or a value its place refuses
            (the message names ``source`` and the path, e.g. ``$.steps[2].tool.radius_m``).
    """
    sheet = _sheet(process, seed)
    for tokens, value in edits:
        set_in(sheet, tokens, value)
    checked: _ProcessEdit = _schema.convert(sheet, _ProcessEdit, source=source, error=ValueError)
    rng = np.random.Generator(np.random.PCG64(checked.seed))
    steps = []
    for i, (step, edit) in enumerate(zip(process.steps, checked.steps, strict=True)):
        tool = dict(edit.tool)
        registry.spec(tool, source=source, path=f"$.steps[{i}].tool")
        registry.make(tool)  # the tool's own checks of its values
        offset = np.asarray(edit.loci.offset_m, dtype=float)
        loci = step.loci
        if edit.loci.offset_m != (0.0, 0.0, 0.0) or edit.loci.jitter_m > 0.0:
            shift = np.broadcast_to(offset, (len(loci), 3))
            if edit.loci.jitter_m > 0.0:
                shift = shift + rng.normal(0.0, edit.loci.jitter_m, (len(loci), 3))
            loci = tuple(
                Locus(
                    tuple(float(c) for c in np.asarray(lo.position_m) + d),  # type: ignore[arg-type]
                    lo.orientation_xyzw,
                    lo.time_s,
                )
                for lo, d in zip(loci, shift, strict=True)
            )
        steps.append(ProcessStep(tool, loci))
    return DeformationProcess(process.initial_form, tuple(steps), checked.compaction_tol_m)


@dataclass(frozen=True, slots=True)
class Replayed:
    """A process replayed as a form node would.

    Attributes:
        form: the final form.
        process: the loci applied (refused ones removed): replays to ``form``.
        contacts: the contact before each locus.
        applied: deformations applied (the form changed).
        refused: deformations refused.
    """

    form: BSplineCurve | BSplineSurface
    process: DeformationProcess
    contacts: ContactTrace
    applied: int
    refused: int


def replay_variant(
    process: DeformationProcess,
    registry: ToolRegistry,
    *,
    stiffness_n_per_m: float,
    hardness_n: float,
) -> Replayed:
    """Replay ``process`` as a form node would: a refused deformation keeps the form.

    Raises:
        ToolSpecError: a step's tool cannot be built.
    """
    form = process.initial_form
    tol = process.compaction_tol_m
    applied = refused = 0
    rows: list[tuple[float, float, float, bool]] = []
    steps = []
    for step in process.steps:
        tool = registry.make(step.tool)
        kept = []
        for j, locus in enumerate(step.loci):
            info = tool.collide(form, locus)
            dt = step.loci[j + 1].time_s - locus.time_s if j + 1 < len(step.loci) else 0.0
            pen = float(info.penetration_m) if info.in_contact else 0.0
            rows.append((dt, pen, min(stiffness_n_per_m * pen, hardness_n), bool(info.in_contact)))
            try:
                result = tool.deform(form, locus)
            except DeformationError:
                refused += 1
                continue
            kept.append(locus)
            if result.changed:
                applied += 1
                form = result.form
                if tol > 0.0:
                    form = compact_deformed(form, result.region, tol).form
        steps.append(ProcessStep(step.tool, tuple(kept)))
    out = DeformationProcess(process.initial_form, tuple(steps), tol)
    return Replayed(form, out, ContactTrace.of(rows), applied, refused)


class ProcessBase:
    """A ``visurf.process`` file as the base of an experiment.

    Args:
        path: the process file.
        stiffness_n_per_m: the tool's stiffness for the contact force, N/m.
        hardness_n: the form's hardness, N (the force caps there).

    Raises:
        ConfigError: the file cannot be read or is no process.
    """

    kind = "process"

    def __init__(self, path: Path, *, stiffness_n_per_m: float, hardness_n: float) -> None:
        try:
            data = path.read_bytes()
            self.process = load_process(path)
        except (OSError, FormatError) as err:
            raise ConfigError(f"{path}: cannot read the base process: {err}") from err
        self.path = path
        self.digest = hashlib.sha256(data).hexdigest()
        self.stiffness_n_per_m = stiffness_n_per_m
        self.hardness_n = hardness_n
        if not math.isfinite(stiffness_n_per_m) or not math.isfinite(hardness_n):
            raise ConfigError(f"{path}: stiffness and hardness must be finite")

    @property
    def initial_form(self) -> BSplineCurve | BSplineSurface:
        """The form before the first step."""
        return self.process.initial_form

    def check(self, edits: Sequence[tuple[tuple[Token, ...], Any]], registry: ToolRegistry) -> None:
        """Refuse edits the process or its tools refuse.

        Raises:
            ValueError: naming the process file, the path and the reason.
        """
        edited_process(self.process, edits, 0, registry, source=self.path.name)
