"""The colours and proportions every view of ViSurf shares (the vispy window, Foxglove).

RGBA in [0, 1]. The force arrow grows with the force and saturates: an
infinitely strong force reaches :data:`ARROW_MAX_REL` of the scene's size,
the form's hardness (or :data:`ARROW_HALF_FORCE_N`) half of that.
"""

from __future__ import annotations

import math

Rgba = tuple[float, float, float, float]

BACKGROUND: Rgba = (0.08, 0.09, 0.11, 1.0)
SURFACE_COLOR: Rgba = (0.55, 0.66, 0.82, 1.0)
REGION_COLOR: Rgba = (0.96, 0.78, 0.32, 1.0)
NET_COLOR: Rgba = (0.35, 0.85, 0.45, 1.0)
CURVE_COLOR: Rgba = (0.55, 0.80, 1.00, 1.0)
TOOL_COLOR: Rgba = (0.80, 0.55, 0.20, 1.0)
ARROW_COLOR: Rgba = (0.90, 0.15, 0.15, 1.0)

#: Fraction of the scene size an infinitely strong force's arrow would reach.
ARROW_MAX_REL = 0.35
#: Force at which the arrow reaches half its maximum length, when no hardness is set.
ARROW_HALF_FORCE_N = 5.0
#: Shaft radius of the force arrow, relative to the scene size.
ARROW_RADIUS_REL = 0.008
#: How far above a surface its region's outline is drawn, relative to the scene size.
OUTLINE_LIFT_REL = 2e-3


def arrow_length_m(force_n: float, scene_size_m: float, hardness_n: float | None) -> float:
    """The force arrow's length for a force of ``force_n`` newtons, metres.

    Raises:
        ValueError: for a negative or non-finite force.
    """
    if not (math.isfinite(force_n) and force_n >= 0.0):
        raise ValueError(f"force_n must be finite and >= 0, got {force_n!r}")
    half = hardness_n or ARROW_HALF_FORCE_N
    return ARROW_MAX_REL * scene_size_m * force_n / (force_n + half)
