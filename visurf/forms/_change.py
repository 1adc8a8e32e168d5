"""Where a form changed: the parameter box a local edit (deformation, compaction) can reach.

A regional deformation moves control points whose supports lie in its
region; inserting or removing knots changes the basis functions that hold
those knots. Whatever consumes successive forms (re-tessellation, projection
samples) needs the box outside which the new form has the old one's
geometry; :func:`changed_box` gives it from the two forms' knots and the
region the deformation reported, without looking at the control nets.
"""

from __future__ import annotations

import numpy as np

from visurf.typing import FloatArray

Box = tuple[tuple[float, float], ...]


def support(
    knots: FloatArray, degree: int, lo: float, hi: float, *, closed: bool = True
) -> tuple[float, float]:
    """Union of the supports of the basis functions non-zero on [lo, hi].

    With ``closed=False`` only those non-zero somewhere inside (lo, hi) count
    (a basis function that just touches a bound does not). An interval no
    basis function reaches is returned as it is.
    """
    n = knots.size - degree - 1
    starts, ends = knots[:n], knots[degree + 1 :]
    hit = (starts <= hi) & (ends >= lo) if closed else (starts < hi) & (ends > lo)
    idx = np.flatnonzero(hit)
    return (float(starts[idx[0]]), float(ends[idx[-1]])) if idx.size else (lo, hi)


def knot_change(old: FloatArray, new: FloatArray, degree: int) -> tuple[float, float] | None:
    """Parameter interval over which basis functions hold a knot that differs, or None."""
    n = min(old.size, new.size)
    diff = np.flatnonzero(old[:n] != new[:n])
    if not diff.size and old.size == new.size:
        return None
    head = int(diff[0]) if diff.size else n
    rest = n - head
    back = np.flatnonzero(old[old.size - rest :][::-1] != new[new.size - rest :][::-1])
    tail = int(back[0]) if back.size else rest
    lo, hi = np.inf, -np.inf
    for k in (old, new):
        lo = min(lo, float(k[max(0, head - degree - 1)]))
        hi = max(hi, float(k[min(k.size - 1, k.size - tail + degree)]))
    return lo, hi


def changed_box(
    old_knots: tuple[FloatArray, ...],
    new_knots: tuple[FloatArray, ...],
    degrees: tuple[int, ...],
    region: Box,
) -> Box:
    """The box outside which the new form has the old form's geometry.

    Per direction: the region's support in the old and in the new knots,
    widened over the basis functions that hold knots that differ.
    """
    out = []
    for old, new, d, (lo, hi) in zip(old_knots, new_knots, degrees, region, strict=True):
        a, b = support(new, d, lo, hi)
        c, e = support(old, d, lo, hi)
        lo, hi = min(a, c), max(b, e)
        moved = knot_change(old, new, d) if old is not new else None
        if moved is not None:
            lo, hi = min(lo, moved[0]), max(hi, moved[1])
        out.append((lo, hi))
    return tuple(out)
