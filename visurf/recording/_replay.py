"""Replay into a running system, and deformation-process export/import.

Replaying a recording feeds every deform request, in the order the form
actor applied it (``/forms/<id>/deform_requests``), to the form actors of
the replay system, which reproduces the recorded final form bit for bit:
forms are rebuilt from JSON exactly (shortest round-trip floats), the
deforming functions are deterministic, and each replaying form actor
compacts with the tolerance its first recorded state names. Other topics (pose, contact, ...)
are published again for viewers; form states are not (the replaying form
actors publish their own).
"""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass, field
from typing import Any

import msgspec

from visurf import names
from visurf.actors import ActorSystem, SimClock, WallClock
from visurf.errors import RecordingError
from visurf.forms import as_form
from visurf.messages import DeformRejected, DeformRequest, FormState
from visurf.nodes import FormActor
from visurf.recording._mcap import RecordedMessage, RecordingReader
from visurf.tools import (
    DeformationProcess,
    Locus,
    ProcessStep,
    ToolRegistry,
    default_registry,
    load_process,
)
from visurf.typing import ToolSpecLike

logger = logging.getLogger(__name__)

#: The longest wait between two messages of a timed replay, s: a recording whose
#: stamps jump by hours (or a corrupt one) still replays in bounded time.
MAX_REPLAY_GAP_S = 10.0


@dataclass(slots=True)
class ReplayReport:
    """What a replay did.

    Attributes:
        messages: messages read.
        republished: messages published again on the bus.
        applied: deform requests the form actors applied (or found no-ops).
        rejected: deform requests the form actors refused.
        truncated: whether the recording was cut short.
        note: the truncation note.
        initial: first recorded state per form.
        recorded_final: last recorded state per form.
    """

    messages: int = 0
    republished: int = 0
    applied: int = 0
    rejected: int = 0
    truncated: bool = False
    note: str = ""
    initial: dict[str, FormState] = field(default_factory=dict)
    recorded_final: dict[str, FormState] = field(default_factory=dict)


def recorded_form_states(
    path: str | os.PathLike[str],
) -> tuple[dict[str, FormState], dict[str, FormState], RecordingReader]:
    """First and last recorded :class:`FormState` per form, and the reader used."""
    reader = RecordingReader(path)
    first: dict[str, FormState] = {}
    last: dict[str, FormState] = {}
    for item in reader:
        if isinstance(item.message, FormState):
            first.setdefault(item.message.form_id, item.message)
            last[item.message.form_id] = item.message
    return first, last, reader


async def replay_recording(
    system: ActorSystem,
    path: str | os.PathLike[str],
    speed: float | None = None,
    republish: bool = True,
    timeout_s: float = 30.0,
) -> ReplayReport:
    """Replay a recording into ``system`` (which must run the form actors).

    Args:
        system: the running system.
        path: the MCAP recording.
        speed: 1.0 for original speed, 2.0 twice as fast, ``None`` for as fast
            as possible. Timing follows the system clock.
        republish: publish the non-form topics (pose, contact, ...) again.
        timeout_s: how long one deform request may take, seconds.

    Raises:
        RecordingError: if the file is unreadable, or a deform request names a
            form with no form actor in ``system``.
    """
    if speed is not None and not speed > 0:
        raise ValueError(f"speed must be > 0 or None (maximum), got {speed}")
    report = ReplayReport()
    reader = RecordingReader(path)
    t0_log: float | None = None
    t0_clock = system.clock.now_s()
    for item in reader:
        report.messages += 1
        msg = item.message
        if t0_log is None:
            t0_log = item.log_time_s
        if speed is not None:
            delay = t0_clock + (item.log_time_s - t0_log) / speed - system.clock.now_s()
            if delay > MAX_REPLAY_GAP_S:  # a pause in the session, or a corrupt stamp
                logger.warning(
                    "%s: a gap of %.3g s before message %d; replayed as %g s",
                    path, delay, report.messages, MAX_REPLAY_GAP_S,
                )  # fmt: skip
                t0_clock -= delay - MAX_REPLAY_GAP_S
                delay = MAX_REPLAY_GAP_S
            if delay > 0:
                await system.clock.sleep(delay)
        if isinstance(msg, FormState):
            report.initial.setdefault(msg.form_id, msg)
            report.recorded_final[msg.form_id] = msg
            continue
        if isinstance(msg, DeformRejected):
            continue
        if isinstance(msg, DeformRequest):
            if not item.topic.endswith("/deform_requests"):
                continue  # only the form actors' echo is in applied order
            await _apply(system, msg, timeout_s, report)
            continue
        if republish:
            system.bus.publish(item.channel, msg)
            report.republished += 1
    report.truncated, report.note = reader.truncated, reader.note
    return report


async def _apply(
    system: ActorSystem, req: DeformRequest, timeout_s: float, report: ReplayReport
) -> None:
    try:
        actor = system.actor(names.form_node(req.form_id))
    except KeyError as err:
        raise RecordingError(
            f"the recording deforms form {req.form_id!r} but the system has no such form actor"
        ) from err
    out = await actor.ask(req, timeout_s=timeout_s)
    if isinstance(out, DeformRejected):
        report.rejected += 1
    else:
        report.applied += 1


def _applied_requests(items: list[RecordedMessage], form_id: str) -> list[DeformRequest]:
    """Deform requests the form actor applied, in order (refused ones removed)."""
    out: list[DeformRequest] = []
    for item in items:
        msg = item.message
        if (
            isinstance(msg, DeformRequest)
            and msg.form_id == form_id
            and item.topic.endswith("/deform_requests")
        ):
            out.append(msg)
        elif (
            isinstance(msg, DeformRejected)
            and msg.form_id == form_id
            and out
            and out[-1].seq == msg.seq
        ):
            # the form actor publishes the refusal right after the request's echo
            out.pop()
    return out


def export_process(path: str | os.PathLike[str], form_id: str | None = None) -> Any:
    """Turn a recording's applied tool loci into a :class:`visurf.tools.DeformationProcess`.

    Consecutive requests with the same tool spec become one ``ProcessStep``.

    Args:
        path: the recording.
        form_id: which form; may be omitted when the recording has one form.

    Raises:
        RecordingError: if the recording has no state for the form, or several
            forms and ``form_id`` is not given.
    """
    reader = RecordingReader(path)
    items = list(reader)
    initial: dict[str, FormState] = {}
    for item in items:
        if isinstance(item.message, FormState):
            initial.setdefault(item.message.form_id, item.message)
    if form_id is None:
        if len(initial) != 1:
            raise RecordingError(
                f"{path}: give the form to export; the recording has forms "
                f"{sorted(initial) or 'none'}"
            )
        form_id = next(iter(initial))
    if form_id not in initial:
        raise RecordingError(
            f"{path}: no state of form {form_id!r} recorded; forms: {sorted(initial) or 'none'}"
        )
    steps: list[ProcessStep] = []
    current_spec: ToolSpecLike | None = None
    loci: list[Locus] = []

    def close_step() -> None:
        # a process file holds the spec as data: {"kind": ..., **params}
        steps.append(ProcessStep(tool=msgspec.to_builtins(current_spec), loci=tuple(loci)))

    for req in _applied_requests(items, form_id):
        if current_spec is not None and req.tool != current_spec:
            close_step()
            loci = []
        current_spec = req.tool
        loci.append(Locus(req.position_m, req.orientation_xyzw, req.stamp_s))
    if current_spec is not None:
        close_step()
    first = initial[form_id]
    return DeformationProcess(as_form(first.form), tuple(steps), first.compaction_tol_m)


def process_to_requests(
    process: DeformationProcess, form_id: str, registry: ToolRegistry | None = None
) -> list[DeformRequest]:
    """Flatten a deformation process into deform requests for form ``form_id``, in order.

    Raises:
        ToolSpecError: for a step whose tool the registry (default
            :func:`~visurf.tools.default_registry`) does not know or refuses.
    """
    registry = registry if registry is not None else default_registry()
    out: list[DeformRequest] = []
    for i, step in enumerate(process.steps):
        spec = registry.spec(step.tool, source="process", path=f"$.steps[{i}].tool")
        for locus in step.loci:
            out.append(
                DeformRequest(
                    stamp_s=float(locus.time_s),
                    form_id=form_id,
                    tool=spec,
                    position_m=tuple(locus.position_m),  # type: ignore[arg-type]
                    orientation_xyzw=tuple(locus.orientation_xyzw),  # type: ignore[arg-type]
                    seq=len(out) + 1,
                )
            )
    return out


async def replay_file(
    path: str | os.PathLike[str],
    speed: float | None = None,
    clock: Any = None,
    registry: ToolRegistry | None = None,
) -> tuple[ReplayReport, dict[str, FormState]]:
    """Replay a recording into a fresh system of form actors built from its first states.

    Args:
        path: the recording.
        speed: as :func:`replay_recording` (``None``: as fast as possible).
        clock: the clock (default: simulated at maximum speed, wall otherwise).
        registry: tool registry (default ``visurf.tools.default_registry()``).

    Returns:
        the report (with the recorded final states) and the replayed final states.

    Raises:
        RecordingError: if the recording is unreadable or has no form state.
    """
    first, _last, _reader = recorded_form_states(path)
    if not first:
        raise RecordingError(f"{path}: no form state recorded; nothing to replay onto")
    if clock is None:
        clock = SimClock() if speed is None else WallClock()
    async with ActorSystem(clock=clock, auto_advance=isinstance(clock, SimClock)) as system:
        actors = [
            FormActor(fid, st.form, registry=registry, compaction_tol_m=st.compaction_tol_m)
            for fid, st in first.items()
        ]
        for actor in actors:
            system.spawn(actor)
        report = await replay_recording(system, path, speed=speed)
        await system.wait_idle()
        finals = {a.form_id: a.snapshot() for a in actors}
    return report, finals


async def replay_process_file(
    path: str | os.PathLike[str], form_id: str = "form", registry: ToolRegistry | None = None
) -> FormState:
    """Import a deformation process file and run it through a form actor.

    Returns:
        the form actor's final state.

    Raises:
        FormatError: if the file is not a valid process file (``load_process``).
        RecordingError: if the form actor refused one of its steps.
    """
    process = load_process(path)
    async with ActorSystem(clock=SimClock(), auto_advance=True) as system:
        registry = registry if registry is not None else default_registry()
        actor = FormActor(
            form_id,
            process.initial_form,
            registry=registry,
            compaction_tol_m=process.compaction_tol_m,
        )
        system.spawn(actor)
        for req in process_to_requests(process, form_id, registry):
            out = await actor.ask(req, timeout_s=60.0)
            if isinstance(out, DeformRejected):
                raise RecordingError(f"{path}: step with seq {req.seq} was refused: {out.reason}")
        final = actor.snapshot()
    return final
