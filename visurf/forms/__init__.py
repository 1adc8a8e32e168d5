"""Non-uniform B-spline curves and surfaces: the pure geometry core of ViSurf.

No asyncio, CAN or vispy here. Forms are immutable values; every operation
returns a new form: knot insertion and refinement (exact), knot removal and
compaction within a tolerance (:func:`remove_knot`, :func:`remove_knots`).
"""

from visurf.forms._curve import BSplineCurve
from visurf.forms._factories import (
    curve_through_points,
    curve_through_polyline,
    flat_patch,
    surface_from_grid,
    uniform_clamped_knots,
)
from visurf.forms._intersect import (
    Crossing,
    intersect_curve_ray,
    intersect_curve_segment,
    intersect_surface_ray,
    intersect_surface_segment,
)
from visurf.forms._projection import Projection, project_curve, project_surface
from visurf.forms._removal import Compaction, default_tolerance_m, remove_knot, remove_knots
from visurf.forms._serialize import (
    FORM_FORMAT,
    FORM_VERSION,
    as_form,
    form_from_dict,
    form_json,
    load_form,
    save_form,
)
from visurf.forms._surface import BSplineSurface

Form = BSplineCurve | BSplineSurface

__all__ = [
    "FORM_FORMAT",
    "FORM_VERSION",
    "BSplineCurve",
    "BSplineSurface",
    "Compaction",
    "Crossing",
    "Form",
    "Projection",
    "as_form",
    "curve_through_points",
    "curve_through_polyline",
    "default_tolerance_m",
    "flat_patch",
    "form_from_dict",
    "form_json",
    "intersect_curve_ray",
    "intersect_curve_segment",
    "intersect_surface_ray",
    "intersect_surface_segment",
    "load_form",
    "project_curve",
    "project_surface",
    "remove_knot",
    "remove_knots",
    "save_form",
    "surface_from_grid",
    "uniform_clamped_knots",
]
