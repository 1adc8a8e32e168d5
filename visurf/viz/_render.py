"""Headless rendering: PNG snapshots and short animated GIFs of a deformation.

Rendering goes through vispy's ``egl`` backend (see :mod:`visurf.viz._backend`),
with no display. An :class:`OffscreenRenderer` owns one canvas and re-uses it
for every image: vispy's headless canvases are never freed, so a process that
renders many images must not make a canvas per image.

Files are written to a temporary file beside the target, then renamed (the
project's one writer, ``visurf._atomic.write_atomically``), so a reader never
sees half an image.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image

from visurf._atomic import write_atomically
from visurf.drawing import ViewModel
from visurf.errors import ExportError
from visurf.messages import FormState
from visurf.viz._backend import use_backend

logger = logging.getLogger(__name__)

Image8 = np.ndarray[Any, np.dtype[np.uint8]]


def _check_target(path: str | os.PathLike[str], suffix: str) -> Path:
    target = Path(path)
    if target.suffix.lower() != suffix:
        raise ValueError(f"output file {str(target)!r} must end in {suffix}")
    parent = target.parent if str(target.parent) else Path(".")
    if not parent.is_dir():
        raise ValueError(f"output folder {str(parent)!r} does not exist; create it first")
    return target


def _as_image(frame: Any) -> Image.Image:
    arr = np.asarray(frame)
    if arr.dtype != np.uint8 or arr.ndim != 3 or arr.shape[2] not in (3, 4):
        raise ValueError(
            f"an image must be uint8 of shape (height, width, 3 or 4), got {arr.dtype} {arr.shape}"
        )
    return Image.fromarray(np.ascontiguousarray(arr[..., :3]), mode="RGB")


def save_png(image: Any, path: str | os.PathLike[str]) -> Path:
    """Write an RGB(A) uint8 image (H, W, 3|4) to a PNG file, atomically.

    Raises:
        ValueError: for a path not ending in .png, a missing folder, or a bad image.
        ExportError: if the folder cannot be written.
    """
    target = _check_target(path, ".png")
    picture = _as_image(image)
    return write_atomically(
        target, lambda tmp: picture.save(tmp, format="PNG"), what="PNG", error=ExportError
    )


def save_gif(frames: Sequence[Any], path: str | os.PathLike[str], fps: float = 10.0) -> Path:
    """Write frames (each uint8 (H, W, 3|4), all one size) as a looping GIF, atomically.

    Args:
        frames: the images, in order (at least one).
        path: target file, ending in .gif.
        fps: frames per second, 0 < fps <= 50 (GIF delays are in 1/100 s).

    Raises:
        ValueError: for no frames, frames of different sizes, a bad fps or path.
    """
    target = _check_target(path, ".gif")
    if isinstance(fps, bool) or not isinstance(fps, int | float) or not 0 < fps <= 50:
        raise ValueError(f"fps must be a number in (0, 50], got {fps!r}")
    images = [_as_image(f) for f in frames]
    if not images:
        raise ValueError("no frames to write: give at least one image")
    sizes = {im.size for im in images}
    if len(sizes) > 1:
        raise ValueError(f"all frames must have one size, got {sorted(sizes)}")
    delay_ms = max(20, round(1000.0 / fps))

    def write(tmp: Path) -> None:
        images[0].save(
            tmp, format="GIF", save_all=True, append_images=images[1:], duration=delay_ms, loop=0
        )

    return write_atomically(target, write, what="GIF", error=ExportError)


class OffscreenRenderer:
    """Renders view models to images through one headless canvas.

    Args:
        size: image size in pixels (width, height).
        samples: exactly this many samples per direction; None samples
            every knot span (see :class:`FormView`).
        control_net: whether control nets are drawn.

    Raises:
        DisplayError: if headless rendering is unavailable (no EGL / Mesa).
    """

    def __init__(
        self,
        size: tuple[int, int] = (800, 600),
        *,
        samples: int | None = None,
        control_net: bool = False,
    ) -> None:
        use_backend(headless=True)
        from visurf.viz._scene import FormView  # vispy only once the backend is chosen

        self.view = FormView(size, show=False, samples=samples, control_net=control_net)

    @property
    def size(self) -> tuple[int, int]:
        """Image size (width, height), pixels."""
        w, h = self.view.canvas.size
        return int(w), int(h)

    def render(
        self,
        model: ViewModel,
        *,
        fresh: bool = True,
        angles_deg: tuple[float, float] | None = None,
    ) -> Image8:
        """Draw ``model`` and return the image (height, width, 3) uint8.

        Args:
            model: what to draw.
            fresh: forget whatever the canvas showed before and frame the
                camera on ``model``'s forms; False keeps the camera and draws
                only what changed (for frames of one animation).
            angles_deg: camera ``(elevation, azimuth)``, degrees; None keeps
                the default oblique view (a top view for planar curves).
        """
        if fresh:
            self.view.clear()
        self.view.update(model, full=fresh)
        if angles_deg is not None:
            self.view.set_view(elevation=angles_deg[0], azimuth=angles_deg[1])
        return self.view.render()

    def render_png(
        self,
        model: ViewModel,
        path: str | os.PathLike[str],
        *,
        angles_deg: tuple[float, float] | None = None,
    ) -> Path:
        """Render ``model`` to a PNG file (see :meth:`render`, and :func:`save_png` for errors)."""
        target = _check_target(path, ".png")
        return save_png(self.render(model, angles_deg=angles_deg), target)

    def render_states(
        self, messages: Iterable[object], model: ViewModel | None = None
    ) -> list[Image8]:
        """One frame per form state taken, the camera framed on the first and then kept.

        Args:
            messages: messages in order: form states (a deformation's successive
                versions), optionally with the poses, contacts, forces and tool
                selections between them (e.g. a recording's messages); each
                frame shows everything consumed up to its form state.
            model: the view model to feed them into; a new empty one when None.
                It is updated in place.

        Raises:
            ValueError: if the messages hold no new form state.
        """
        model = ViewModel() if model is None else model
        frames: list[Image8] = []
        for msg in messages:
            taken = model.consume(msg)
            if taken and isinstance(msg, FormState):
                frames.append(self.render(model, fresh=not frames))
        if not frames:
            raise ValueError("no form states to render: give at least one FormState")
        return frames

    def render_gif(
        self,
        messages: Iterable[object],
        path: str | os.PathLike[str],
        *,
        fps: float = 10.0,
        model: ViewModel | None = None,
    ) -> Path:
        """Render a deformation to an animated GIF, a frame per form state.

        See :meth:`render_states` for ``messages`` and :func:`save_gif` for errors.
        """
        target = _check_target(path, ".gif")
        return save_gif(self.render_states(messages, model), target, fps=fps)

    def close(self) -> None:
        """Close the canvas. The process keeps vispy's EGL state (it cannot be freed)."""
        self.view.close()


def render_png(
    messages: Iterable[object],
    path: str | os.PathLike[str],
    *,
    renderer: OffscreenRenderer | None = None,
    hardness_n: float | None = None,
    size: tuple[int, int] = (800, 600),
    angles_deg: tuple[float, float] | None = None,
) -> Path:
    """Render the latest state of a message stream (e.g. a recording) to a PNG.

    Args:
        messages: messages of :mod:`visurf.messages`, in order; others are ignored.
        path: target .png file.
        renderer: a renderer to re-use; a one-off one of ``size`` when None.
        hardness_n: hardness shown in the HUD.
        size: image size for a one-off renderer.
        angles_deg: camera ``(elevation, azimuth)``, degrees; None for the default view.

    Raises:
        ValueError: if the messages hold no form, or for a bad path.
    """
    target = _check_target(path, ".png")
    model = ViewModel(hardness_n=hardness_n)
    model.consume_all(messages)
    if not model.forms:
        raise ValueError("nothing to render: the messages hold no FormState")
    own = renderer is None
    rnd = OffscreenRenderer(size) if renderer is None else renderer
    try:
        return rnd.render_png(model, target, angles_deg=angles_deg)
    finally:
        if own:
            rnd.close()
