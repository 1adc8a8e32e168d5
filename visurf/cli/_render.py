"""``visurf render FORM|RECORDING --out OUT.png``: draw a form file or a recording, headless.

A form file (``visurf.form`` JSON) is drawn as it is. A recording (``.mcap``)
is drawn as it ended: the last state of each form, the tool (of the last
deform request) at the last pose, and the last contact force. ``--out`` ending
in ``.gif`` animates a recording instead: one frame per recorded form state,
thinned evenly to ``--frames``. Rendering goes through vispy's EGL backend, so
no display is needed (``visurf.viz._backend`` says why and what it needs).
"""

from __future__ import annotations

import argparse
import os
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from typing import Any

from visurf.cli._args import add_command, image_size, int_at_least, number_in, output_file
from visurf.cli._progress import bar
from visurf.drawing import ToolSelections
from visurf.errors import RecordingError, UsageError
from visurf.messages import FormState

#: Default image size, pixels.
DEFAULT_SIZE = (800, 600)

#: Default most frames of an animation.
#: The most frames a GIF may have.
MAX_FRAMES = 1000
DEFAULT_FRAMES = 40


def with_tool_selections(messages: Iterable[object]) -> Iterator[object]:
    """Yield ``messages``, with a SelectTool before each DeformRequest that uses a new tool."""
    selections = ToolSelections()
    for msg in messages:
        select = selections.before(msg)
        if select is not None:
            yield select
        yield msg


def thin_states(messages: Sequence[object], max_frames: int) -> list[object]:
    """Drop form states so at most ``max_frames`` remain, evenly spread, the last kept.

    Other messages are kept, so each remaining frame still shows the tool and
    force as they were at its state.
    """
    states = [i for i, m in enumerate(messages) if isinstance(m, FormState)]
    if len(states) <= max_frames:
        return list(messages)
    step = (len(states) - 1) / (max_frames - 1) if max_frames > 1 else 0.0
    keep = {states[round(k * step)] for k in range(max_frames)} | {states[-1]}
    return [m for i, m in enumerate(messages) if i in keep or not isinstance(m, FormState)]


def load_view_messages(path: Path, form_id: str | None = None) -> list[object]:
    """The messages to draw from a form file or a recording.

    Args:
        path: a ``visurf.form`` JSON file or an ``.mcap`` recording.
        form_id: keep only this form's states (recordings); None keeps all.

    Raises:
        FormatError / RecordingError: for a file that cannot be read.
        RecordingError: if ``form_id`` names no recorded form.
    """
    if path.suffix.lower() != ".mcap":
        from visurf.forms import load_form

        return [FormState(0.0, form_id or path.stem, 0, load_form(path))]
    from visurf.recording import read_recording

    records, _reader = read_recording(path)
    messages = list(with_tool_selections(r.message for r in records))
    ids = {m.form_id for m in messages if isinstance(m, FormState)}
    if form_id is not None:
        if form_id not in ids:
            raise RecordingError(
                f"{path}: no form {form_id!r} recorded; recorded forms: {', '.join(sorted(ids)) or 'none'}"
            )
        messages = [m for m in messages if not isinstance(m, FormState) or m.form_id == form_id]
    return messages


def render_messages(
    renderer: Any,
    messages: Sequence[object],
    out: Path,
    *,
    hardness_n: float | None = None,
    angles_deg: tuple[float, float] | None = None,
    max_frames: int = DEFAULT_FRAMES,
    fps: float = 10.0,
) -> Path:
    """Render ``messages`` to ``out``: the end state (.png) or an animation (.gif).

    Args:
        renderer: a :class:`visurf.viz.OffscreenRenderer` (one per process).
        messages: messages in order (see :func:`load_view_messages`).
        out: the image to write; its extension picks PNG or GIF.
        hardness_n: hardness shown in the HUD.
        angles_deg: camera (elevation, azimuth), degrees; None for the default view.
        max_frames: most frames of a GIF.
        fps: GIF frame rate.

    Raises:
        UsageError: for an extension other than .png / .gif.
        RecordingError: for messages with no form state.
    """
    from visurf.drawing import ViewModel

    model = ViewModel(hardness_n=hardness_n)
    suffix = out.suffix.lower()
    if suffix == ".png":
        model.consume_all(messages)
        if not model.forms:
            raise RecordingError("nothing to render: the recording holds no form state")
        written: Path = renderer.render_png(model, out, angles_deg=angles_deg)
        return written
    if suffix != ".gif":
        raise UsageError(f"--out {str(out)!r}: the image must end in .png or .gif")
    thinned = thin_states(messages, max_frames)
    n_frames = sum(1 for m in thinned if isinstance(m, FormState))
    with bar(n_frames, "rendering frames", "frame") as progress:

        def counted() -> Iterator[object]:
            for m in thinned:
                yield m
                if isinstance(m, FormState):
                    progress.update(1)

        frames = renderer.render_states(counted(), model)
    from visurf.viz import save_gif

    return save_gif(frames, out, fps=fps)


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = add_command(
        subparsers,
        "render",
        "draw a form file or a recording to a PNG (or an animated GIF), headless",
        __doc__ or "",
    )
    parser.add_argument("input", type=Path, help="form file (.json) or recording (.mcap)")
    parser.add_argument(
        "-o",
        "--out",
        type=Path,
        required=True,
        metavar="OUT.png",
        help="image to write (.png/.gif)",
    )
    parser.add_argument("--form", help="only this form of a recording")
    parser.add_argument(
        "--size", type=image_size, default=DEFAULT_SIZE, metavar="WxH", help="image size (800x600)"
    )
    parser.add_argument(
        "--elevation", type=number_in(-90.0, 90.0, "elevation"), help="camera elevation, degrees"
    )
    parser.add_argument(
        "--azimuth", type=number_in(-360.0, 360.0, "azimuth"), help="camera azimuth, degrees"
    )
    parser.add_argument(
        "--hardness",
        type=number_in(0.0, 1e6, "hardness"),
        metavar="N",
        help="hardness to show in the HUD",
    )
    parser.add_argument("--control-net", action="store_true", help="draw the control net")
    parser.add_argument(
        "--frames",
        type=int_at_least(1, "frames", MAX_FRAMES),
        default=DEFAULT_FRAMES,
        help="most frames of a GIF (40)",
    )
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    out: Path = args.out
    if out.suffix.lower() not in (".png", ".gif"):
        raise UsageError(f"--out {os.fspath(out)!r}: the image must end in .png or .gif")
    if (args.elevation is None) != (args.azimuth is None):
        raise UsageError("give both --elevation and --azimuth, or neither")
    if out.suffix.lower() == ".gif" and args.input.suffix.lower() != ".mcap":
        raise UsageError("an animation (.gif) needs a recording (.mcap) as input")
    output_file(out, "the image")
    messages = load_view_messages(args.input, args.form)
    from visurf.viz import OffscreenRenderer

    renderer = OffscreenRenderer(args.size, control_net=args.control_net)
    angles = None if args.elevation is None else (args.elevation, args.azimuth)
    try:
        written = render_messages(
            renderer,
            messages,
            out,
            hardness_n=args.hardness,
            angles_deg=angles,
            max_frames=args.frames,
        )
    finally:
        renderer.close()
    print(f"wrote {written}")
    return 0
