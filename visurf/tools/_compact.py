"""Compaction after a deformation: what the form node does after each applied change.

Every regional deformation inserts knots at its region's bounds; without
removing the ones the new shape does not need, a long session's knot vectors
grow with every push, and so does the cost of each. After each applied
deformation the form node removes, within its tolerance, the knots of the
deformed region's support that can go (:func:`visurf.forms.remove_knots` with
``within``): outside that support the form is left exactly as it was, inside
it moves by no more than the tolerance. Replaying a process or a recording
runs the same function with the same tolerance, so the replay is bit for bit.
"""

from __future__ import annotations

import logging
from typing import Any

from visurf.errors import InvalidFormError
from visurf.forms import BSplineSurface, Compaction, remove_knots
from visurf.forms.lowlevel import inherit_samples

logger = logging.getLogger(__name__)


def reuse_samples(form: Any, before: Any, region: Any) -> None:
    """Let ``form`` (``before`` deformed over ``region``) reuse ``before``'s closest-point samples.

    Outside the region's reach they are the same, so a tool's next collision
    query on ``form`` costs what the region costs, not the whole net.
    """
    if isinstance(form, BSplineSurface) and isinstance(before, BSplineSurface) and region:
        inherit_samples(form, before, tuple((float(lo), float(hi)) for lo, hi in region))


def compact_deformed(form: Any, region: Any, tol_m: float) -> Compaction:
    """Remove the knots of ``region``'s support that ``form`` does not need within ``tol_m``.

    Args:
        form: the form a deformation returned.
        region: the region it reported (``DeformResult.region``); empty or
            degenerate regions compact nothing.
        tol_m: the tolerance, metres; 0 compacts nothing.

    Returns:
        The :class:`~visurf.forms.Compaction` (its form is ``form`` itself
        when nothing was removed).
    """
    axes = 2 if isinstance(form, BSplineSurface) else 1
    nothing = Compaction(form, (0,) * axes, 0.0, ())
    if not tol_m > 0.0 or not region or len(region) != axes:
        return nothing
    box = tuple((float(lo), float(hi)) for lo, hi in region)
    if any(not lo < hi for lo, hi in box):
        return nothing
    try:
        return remove_knots(form, tol_m, within=box)
    except InvalidFormError as err:  # a region the form cannot read: keep the form as it is
        logger.warning("compaction skipped for region %s: %s", box, err)
        return nothing
