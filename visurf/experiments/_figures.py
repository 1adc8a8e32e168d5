"""An experiment's pictures: ``summary.png`` (matplotlib) and the contact sheet (headless vispy).

The summary draws each metric (rows) against each axis (columns), one dot per
finished variant; an axis whose values are not numbers is drawn by category.
The contact sheet tiles every finished variant's final form, rendered
through one offscreen canvas (:class:`visurf.viz.OffscreenRenderer`), each
tile captioned with its index and parameters.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from visurf._atomic import write_atomically
from visurf.errors import ExportError
from visurf.forms import BSplineCurve, BSplineSurface
from visurf.messages import FormState

#: The contact sheet's tile size, pixels.
TILE_SIZE = (320, 240)
#: Most variants a contact sheet shows (evenly thinned beyond).
SHEET_MAX_TILES = 64
_CAPTION_PX = 16


def _numeric(values: Sequence[Any]) -> bool:
    return all(isinstance(v, int | float) and not isinstance(v, bool) for v in values)


def summary_png(
    rows: Sequence[Mapping[str, Any]], axes: Sequence[str], metrics: Sequence[str], path: Path
) -> Path:
    """Each metric against each axis, finished variants only.

    Args:
        rows: the results rows.
        axes: the axis columns.
        metrics: the metric columns (and ``compute_s`` if wanted).
        path: the PNG to write.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    ok = [r for r in rows if r.get("status") == "ok"]
    shown = [
        m
        for m in metrics
        if any(isinstance(r.get(m), int | float) and not math.isnan(float(r[m])) for r in ok)
    ]
    n_rows, n_cols = max(1, len(shown)), max(1, len(axes))
    fig = Figure(figsize=(3.2 * n_cols, 2.1 * n_rows + 0.6), layout="constrained")
    FigureCanvasAgg(fig)
    grid = fig.subplots(n_rows, n_cols, squeeze=False)
    failed = len(rows) - len(ok)
    fig.suptitle(f"{len(ok)} variants" + (f" ({failed} failed, not shown)" if failed else ""))
    for j, axis in enumerate(axes):
        raw = [r.get(axis) for r in ok]
        if _numeric(raw):
            xs = np.asarray(raw, dtype=float)
            ticks = None
        else:
            labels = sorted({str(v) for v in raw})
            xs = np.asarray([labels.index(str(v)) for v in raw], dtype=float)
            ticks = labels
        for i, metric in enumerate(shown):
            ax = grid[i][j]
            ys = np.asarray(
                [float(r[metric]) if r.get(metric) is not None else math.nan for r in ok]
            )
            ax.plot(xs, ys, "o", markersize=3, alpha=0.7)
            if ticks is not None:
                ax.set_xticks(range(len(ticks)), ticks, fontsize=6, rotation=30)
            ax.tick_params(labelsize=7)
            if j == 0:
                ax.set_ylabel(metric, fontsize=7)
            if i == len(shown) - 1:
                ax.set_xlabel(axis, fontsize=8)
    if not shown:
        grid[0][0].text(0.5, 0.5, "no finished variant", ha="center", va="center")
    return write_atomically(
        path, lambda tmp: fig.savefig(tmp, format="png", dpi=90), what="PNG", error=ExportError
    )


def _thin(items: Sequence[Any], most: int) -> list[Any]:
    if len(items) <= most:
        return list(items)
    step = (len(items) - 1) / (most - 1)
    return [items[round(k * step)] for k in range(most)]


def contact_sheet(
    tiles: Sequence[tuple[str, BSplineCurve | BSplineSurface]],
    path: Path,
    *,
    tile_size: tuple[int, int] = TILE_SIZE,
    hardness_n: float | None = None,
) -> Path:
    """Render each ``(caption, form)`` headless and tile them in rows on one PNG.

    Raises:
        DisplayError: headless rendering is not available (no EGL).
        ValueError: no tiles.
    """
    from PIL import Image, ImageDraw

    from visurf.drawing import ViewModel
    from visurf.viz import OffscreenRenderer

    shown = _thin(tiles, SHEET_MAX_TILES)
    if not shown:
        raise ValueError("no finished variant to draw")
    cols = math.ceil(math.sqrt(len(shown)))
    rows = math.ceil(len(shown) / cols)
    w, h = tile_size
    sheet = Image.new("RGB", (cols * w, rows * (h + _CAPTION_PX)), "white")
    draw = ImageDraw.Draw(sheet)
    renderer = OffscreenRenderer(tile_size)  # one canvas for every tile: EGL never frees one
    try:
        for k, (caption, form) in enumerate(shown):
            model = ViewModel(hardness_n=hardness_n)
            model.consume(FormState(0.0, "form", 1, form))
            image = Image.fromarray(np.ascontiguousarray(renderer.render(model)[..., :3]))
            x, y = (k % cols) * w, (k // cols) * (h + _CAPTION_PX)
            sheet.paste(image.resize(tile_size), (x, y + _CAPTION_PX))
            draw.text((x + 4, y + 2), caption[:60], fill="black")
    finally:
        renderer.close()
    return write_atomically(
        path, lambda tmp: sheet.save(tmp, format="PNG"), what="PNG", error=ExportError
    )
