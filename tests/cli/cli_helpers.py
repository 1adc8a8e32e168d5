"""Helpers of the command-line tests: run ``visurf`` in-process, look at images."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from visurf.cli import main
from visurf.forms import BSplineSurface


def run_cli(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    """Run ``visurf ARGV``; returns (exit code, stdout, stderr), argparse exits included."""
    try:
        code = main(list(argv))
    except SystemExit as stop:  # argparse: --help (0) and usage errors (2)
        code = int(stop.code or 0)
    out, err = capsys.readouterr()
    return code, out, err


def assert_one_line_error(err: str, *words: str) -> str:
    """The error output ends in one clear ``error:`` line naming ``words``, no traceback."""
    assert "Traceback" not in err
    last = err.strip().splitlines()[-1]
    assert "error:" in last, err
    for w in words:
        assert w in last, f"{w!r} not in {last!r}"
    return last


def image(path: Path) -> np.ndarray:
    """An image file as (H, W, 3) uint8."""
    with Image.open(path) as im:
        return np.asarray(im.convert("RGB"))


def surface_mask(img: np.ndarray, tol: int = 12) -> np.ndarray:
    """Pixels that are not the background colour, (H, W) bool."""
    from visurf.drawing import BACKGROUND

    bg = np.array(BACKGROUND[:3]) * 255.0
    return (np.abs(img.astype(float) - bg) > tol).any(axis=2)


def highlight_mask(img: np.ndarray) -> np.ndarray:
    """Pixels in the warm colour of the last deformed region (red well above blue)."""
    rgb = img.astype(int)
    return (rgb[..., 0] - rgb[..., 2] > 60) & (rgb[..., 0] > 90)


def even_share(img: np.ndarray, tol: float = 6.0) -> float:
    """Share of the surface pixels within ``tol`` of their median brightness.

    Near 1 for a flat plate (one shade, bar its edges and the HUD text); well
    below for a sculpted one.
    """
    mask = surface_mask(img) & ~highlight_mask(img)
    brightness = img[mask].astype(float).mean(axis=1)
    return float((np.abs(brightness - np.median(brightness)) <= tol).mean())


@dataclass(frozen=True)
class Sculpted:
    """The outputs of one sculpting run."""

    recording: Path
    initial_path: Path
    final_path: Path
    initial: BSplineSurface
    final: BSplineSurface
    versions: int
