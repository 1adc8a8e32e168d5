"""``visurf plot REC.mcap [--out DIR]``: a session's numbers as pictures (matplotlib PNGs).

Writes into ``DIR`` (default: the recording's folder):

* ``force.png``: the force on the hand (the rendered force command, else the
  contact's resisting force) and each form's hardness (the force at which it
  yields), over time;
* ``penetration.png``: how deep the tool was in the form, millimetres;
* ``loop.png``: the haptic loop's rate (the device's own measure, else the
  rate of poses) and the cycles it skipped;
* ``deformations.png``: deformations applied per form (and requests refused);
* ``session.png``: the four together, one above the other.

Time is seconds from the first message of the recording.
"""

from __future__ import annotations

import argparse
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from visurf import names
from visurf.cli._args import add_command
from visurf.errors import UsageError
from visurf.messages import Contact, DeformRejected, DeviceStatus, ForceCommand, FormState, Pose

#: Window over which the pose rate is counted when no device reports its rate, seconds.
RATE_WINDOW_S = 0.25
#: The plots' size, inches, and resolution.
PANEL_IN = (8.0, 2.6)
DPI = 100
PLOTS = ("force", "penetration", "loop", "deformations")

FORCE_COLOR = "#d62728"
CONTACT_COLOR = "#ff7f0e"
HARDNESS_COLOR = "#1f77b4"
PENETRATION_COLOR = "#9467bd"
RATE_COLOR = "#2ca02c"
SKIPPED_COLOR = "#7f7f7f"
DEFORM_COLOR = "#8c564b"


def _norm(v: Sequence[float]) -> float:
    return math.sqrt(sum(c * c for c in v))


@dataclass(slots=True)
class Series:
    """One curve: times (s from the start) and values."""

    t_s: list[float] = field(default_factory=list)
    values: list[float] = field(default_factory=list)

    def add(self, t_s: float, value: float) -> None:
        self.t_s.append(t_s)
        self.values.append(value)

    def __bool__(self) -> bool:
        return bool(self.t_s)


@dataclass(slots=True)
class Session:
    """What a recording says about a session, as curves (all times from its first message).

    Attributes:
        force: the force rendered on the hand, N (ForceCommand), at each command.
        contact: the contact's resisting force, N, at each contact.
        hardness: per form, its hardness, N, as a step curve (from the recorded
            parameters; empty when the recording holds none).
        penetration: the tool's penetration, mm, at each contact (0 out of contact).
        loop_hz: the device's cycle rate, Hz, or the pose rate without a device.
        skipped: cycles skipped so far (the device's count).
        deformations: per form, deformations applied so far (its state's version).
        rejected: per form, deform requests refused so far.
        duration_s: from the first message to the last.
        loop_source: ``"device"`` or ``"poses"``.
    """

    force: Series = field(default_factory=Series)
    contact: Series = field(default_factory=Series)
    hardness: dict[str, Series] = field(default_factory=dict)
    penetration: Series = field(default_factory=Series)
    loop_hz: Series = field(default_factory=Series)
    skipped: Series = field(default_factory=Series)
    deformations: dict[str, Series] = field(default_factory=dict)
    rejected: dict[str, Series] = field(default_factory=dict)
    duration_s: float = 0.0
    loop_source: str = "device"


def session_from_recording(path: str | os.PathLike[str]) -> Session:
    """Read a recording into a :class:`Session`.

    Raises:
        RecordingError: for a file that is no readable recording.
    """
    from visurf.recording import read_recording

    records, reader = read_recording(path)
    session = Session()
    if not records:
        return session
    t0 = records[0].log_time_s
    poses: list[float] = []
    for r in records:
        t, msg = r.log_time_s - t0, r.message
        if isinstance(msg, ForceCommand):
            session.force.add(t, _norm(msg.force_n))
        elif isinstance(msg, Contact):
            session.contact.add(t, _norm(msg.resisting_force_n) if msg.in_contact else 0.0)
            session.penetration.add(t, 1e3 * msg.penetration_m if msg.in_contact else 0.0)
        elif isinstance(msg, DeviceStatus):
            if msg.cycle_hz > 0:
                session.loop_hz.add(t, float(msg.cycle_hz))
            session.skipped.add(t, float(msg.skipped_cycles))
        elif isinstance(msg, FormState):
            session.deformations.setdefault(msg.form_id, Series()).add(t, float(msg.version))
        elif isinstance(msg, DeformRejected):
            done = session.rejected.setdefault(msg.form_id, Series())
            done.add(t, float(len(done.t_s) + 1))
        elif isinstance(msg, Pose) and r.topic == names.POSE.name:
            poses.append(t)
    session.duration_s = records[-1].log_time_s - t0
    if not session.loop_hz and len(poses) > 1:
        session.loop_source = "poses"
        session.loop_hz = _pose_rate(np.asarray(poses))
    for snapshot in reader.parameters:
        for name, value in snapshot.values.items():
            if name.startswith("/forms/") and name.endswith("/hardness_n"):
                form_id = name[len("/forms/") : -len("/hardness_n")]
                session.hardness.setdefault(form_id, Series()).add(
                    max(0.0, snapshot.t_s - t0), float(value)
                )
    for series in session.hardness.values():  # a step curve reaches the end
        series.add(session.duration_s, series.values[-1])
    return session


def _pose_rate(t: np.ndarray[Any, Any]) -> Series:
    """Poses per second over the last :data:`RATE_WINDOW_S` at each pose."""
    out = Series()
    start = np.searchsorted(t, t - RATE_WINDOW_S, side="left")
    for k in range(1, t.size):
        span = t[k] - t[start[k]]
        if span > 0 and k > start[k]:
            out.add(float(t[k]), (k - start[k]) / span)
    return out


def _draw_force(ax: Any, s: Session) -> None:
    if s.force:
        ax.plot(s.force.t_s, s.force.values, color=FORCE_COLOR, lw=1.0, label="force on the hand")
    if s.contact:
        ax.plot(s.contact.t_s, s.contact.values, color=CONTACT_COLOR, lw=0.8, label="contact force")
    for form_id, series in sorted(s.hardness.items()):
        ax.step(series.t_s, series.values, where="post", color=HARDNESS_COLOR, ls="--", lw=1.2,
                label=f"hardness ({form_id})")  # fmt: skip
    ax.set_title("Force and hardness")
    ax.set_ylabel("force (N)")


def _draw_penetration(ax: Any, s: Session) -> None:
    if s.penetration:
        ax.plot(s.penetration.t_s, s.penetration.values, color=PENETRATION_COLOR, lw=1.0,
                label="penetration")  # fmt: skip
    ax.set_title("Penetration")
    ax.set_ylabel("depth (mm)")


def _draw_loop(ax: Any, s: Session) -> None:
    label = "loop rate (device)" if s.loop_source == "device" else "pose rate"
    if s.loop_hz:
        ax.plot(s.loop_hz.t_s, s.loop_hz.values, color=RATE_COLOR, lw=1.0, label=label)
    ax.set_title("Loop rate and skipped cycles")
    ax.set_ylabel("rate (Hz)")
    if s.skipped:
        twin = ax.twinx()
        twin.step(s.skipped.t_s, s.skipped.values, where="post", color=SKIPPED_COLOR, lw=1.0,
                  label="skipped cycles")  # fmt: skip
        twin.set_ylabel("skipped cycles")
        twin.set_ylim(bottom=0)
        twin.legend(loc="lower left", fontsize="small")


def _draw_deformations(ax: Any, s: Session) -> None:
    for form_id, series in sorted(s.deformations.items()):
        ax.step(series.t_s, series.values, where="post", color=DEFORM_COLOR, lw=1.2,
                label=f"applied ({form_id})")  # fmt: skip
    for form_id, series in sorted(s.rejected.items()):
        ax.step(series.t_s, series.values, where="post", color=SKIPPED_COLOR, lw=1.0, ls=":",
                label=f"refused ({form_id})")  # fmt: skip
    ax.set_title("Deformations")
    ax.set_ylabel("count")


_DRAW = {
    "force": _draw_force,
    "penetration": _draw_penetration,
    "loop": _draw_loop,
    "deformations": _draw_deformations,
}


def _finish(ax: Any, s: Session) -> None:
    ax.set_xlabel("time (s)")
    ax.set_xlim(0.0, max(s.duration_s, 1e-3))
    ax.grid(True, alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="upper right", fontsize="small")
    else:
        ax.text(0.5, 0.5, "not in this recording", transform=ax.transAxes, ha="center",
                va="center", color="0.5")  # fmt: skip


def figure(session: Session, plots: Sequence[str] = PLOTS) -> Any:
    """A matplotlib Figure of ``plots`` (names of :data:`PLOTS`) one above the other.

    No pyplot: the figure has its own Agg canvas, nothing global changes.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(PANEL_IN[0], PANEL_IN[1] * len(plots)), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(len(plots), 1, squeeze=False)[:, 0]
    for ax, name in zip(axes, plots, strict=True):
        _DRAW[name](ax, session)
        _finish(ax, session)
    return fig


def write_plots(
    session: Session, out: Path, plots: Sequence[str] = PLOTS, *, each: bool = True
) -> list[Path]:
    """Write ``session.png`` (all ``plots``) and, with ``each``, one PNG per plot into ``out``.

    Returns:
        The files written (atomically: a reader never sees half a picture).
    """
    from visurf._atomic import write_atomically

    out.mkdir(parents=True, exist_ok=True)
    jobs = [("session.png", tuple(plots))]
    if each:
        jobs += [(f"{name}.png", (name,)) for name in plots]
    written = []
    for filename, which in jobs:
        fig = figure(session, which)

        def save(tmp: Path, fig: Any = fig) -> None:
            fig.savefig(tmp, format="png", dpi=DPI)

        written.append(write_atomically(out / filename, save, what="PNG", error=UsageError))
    return written


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = add_command(
        subparsers,
        "plot",
        "plot a recording: force, hardness, penetration, loop rate",
        __doc__ or "",
    )
    parser.add_argument("recording", type=Path, help="an MCAP recording")
    parser.add_argument("--out", type=Path, help="output folder (default: the recording's)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.out is not None and args.out.exists() and not args.out.is_dir():
        raise UsageError(f"--out {os.fspath(args.out)!r} is a file; give a folder")
    session = session_from_recording(args.recording)
    files = write_plots(session, args.out if args.out is not None else args.recording.parent)
    print(
        f"visurf plot: {session.duration_s:.1f} s of session; wrote " + ", ".join(map(str, files))
    )
    return 0
