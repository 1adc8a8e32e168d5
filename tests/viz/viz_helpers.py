"""Shared helpers of the viz tests: test forms and image comparisons."""

from __future__ import annotations

import numpy as np

from visurf.forms import BSplineSurface, flat_patch

#: Size of the shared headless canvas, pixels.
WIDTH, HEIGHT = 320, 240


def patch(n: int = 16) -> BSplineSurface:
    """A flat 0.2 m x 0.2 m bicubic patch centred on the origin in z = 0."""
    return flat_patch(n, n, size_m=(0.2, 0.2))


def bumped(n: int = 16, lo: int = 7, hi: int = 9, height_m: float = 0.03) -> BSplineSurface:
    """``patch(n)`` with control points [lo:hi, lo:hi] raised by ``height_m``."""
    base = patch(n)
    ctrl = np.array(base.control_points)
    ctrl[lo:hi, lo:hi, 2] += height_m
    return base.with_control_points(ctrl)


def changed(a: np.ndarray, b: np.ndarray, tol: int = 12) -> np.ndarray:
    """Pixels where two renders differ by more than ``tol`` in any channel, (H, W) bool."""
    return (np.abs(a.astype(int) - b.astype(int)) > tol).any(axis=2)


def background_mask(img: np.ndarray, tol: int = 12) -> np.ndarray:
    """Pixels that show the background colour, (H, W) bool."""
    from visurf.drawing import BACKGROUND

    bg = np.array(BACKGROUND[:3]) * 255.0
    return (np.abs(img[..., :3].astype(float) - bg) <= tol).all(axis=2)


def bbox(mask: np.ndarray) -> tuple[int, int, int, int]:
    """(x0, y0, x1, y1) of the True pixels."""
    ys, xs = np.nonzero(mask)
    return int(xs.min()), int(ys.min()), int(xs.max()), int(ys.max())
