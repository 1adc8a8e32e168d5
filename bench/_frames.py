"""What the view benchmarks share: a sequence of sculpted nets, and the median time of a frame."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from visurf.forms import BSplineSurface, flat_patch


def bumped_nets(n: int, size: int = 32) -> list[BSplineSurface]:
    """``n`` states of a bicubic ``size`` x ``size`` 0.2 m plate, its middle raised a little more each."""
    base = flat_patch(size, size, size_m=(0.2, 0.2))
    out = []
    for k in range(n):
        ctrl = np.array(base.control_points)
        ctrl[12:20, 12:20, 2] += 0.002 * (k % 10)
        out.append(base.with_control_points(ctrl))
    return out


def median_s(frame: Callable[[int], Any], n: int) -> float:
    """The median of ``n`` timed calls ``frame(0)``, ..., ``frame(n - 1)``, seconds."""
    times = []
    for k in range(n):
        t0 = time.perf_counter()
        frame(k)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)
