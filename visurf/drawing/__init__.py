"""What to draw, built from messages only: the view model, meshes and the shared palette.

No graphics library here (numpy only): :mod:`visurf.viz` draws it with vispy,
:mod:`visurf.foxglove` encodes it for Foxglove, so both views show the same.

* :class:`ViewModel`: the latest state of every stream a view shows (forms,
  pose, contact, force, tool, device status), fed by messages, with
  :class:`Changes` since the last look and the :class:`HudInfo` numbers;
  :class:`ToolSelections` restores tool switches from deform requests.
* Forms for display, sampled per knot span within a bound
  (:func:`surface_mesh`, :func:`curve_points`, :func:`axis_samples`,
  :func:`net_segments`, :func:`grid_faces`; :meth:`SurfaceMesh.region_outline`).
* Tool and arrow meshes (:func:`tool_mesh`, :func:`tool_glyph`,
  :func:`arrow_glyph`, :func:`place`, :func:`rotation_matrix`) and the
  colours and arrow proportions (:func:`arrow_length_m`).
"""

from visurf.drawing._glyphs import (
    Glyph,
    arrow_glyph,
    place,
    rotation_matrix,
    tool_glyph,
    tool_mesh,
)
from visurf.drawing._mesh import (
    DEFAULT_MAX_SAMPLES,
    DEFAULT_PER_SPAN,
    SurfaceMesh,
    as_3d,
    axis_samples,
    clip_interval,
    curve_points,
    grid_faces,
    net_segments,
    span_breaks,
    span_samples,
    surface_mesh,
)
from visurf.drawing._model import Changes, HudInfo, ToolSelections, ViewModel, tool_data
from visurf.drawing._palette import (
    ARROW_COLOR,
    ARROW_RADIUS_REL,
    BACKGROUND,
    CURVE_COLOR,
    NET_COLOR,
    OUTLINE_LIFT_REL,
    REGION_COLOR,
    SURFACE_COLOR,
    TOOL_COLOR,
    Rgba,
    arrow_length_m,
)

__all__ = [
    "ARROW_COLOR",
    "ARROW_RADIUS_REL",
    "BACKGROUND",
    "CURVE_COLOR",
    "DEFAULT_MAX_SAMPLES",
    "DEFAULT_PER_SPAN",
    "NET_COLOR",
    "OUTLINE_LIFT_REL",
    "REGION_COLOR",
    "SURFACE_COLOR",
    "TOOL_COLOR",
    "Changes",
    "Glyph",
    "HudInfo",
    "Rgba",
    "SurfaceMesh",
    "ToolSelections",
    "ViewModel",
    "arrow_glyph",
    "arrow_length_m",
    "as_3d",
    "axis_samples",
    "clip_interval",
    "curve_points",
    "grid_faces",
    "net_segments",
    "place",
    "rotation_matrix",
    "span_breaks",
    "span_samples",
    "surface_mesh",
    "tool_data",
    "tool_glyph",
    "tool_mesh",
]
