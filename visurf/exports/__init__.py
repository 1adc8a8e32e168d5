"""Export forms to the tools designers use: Rhino, IGES, STEP and triangle meshes.

``export_form(form, path)`` picks the format from the extension (or
``format=``) and writes atomically. Formats are plugins
(:func:`default_formats`; entry-point group ``visurf.exports``). The NURBS formats (``.3dm``, ``.igs``,
``.step``) are exact; the meshes (``.obj``, ``.stl``, ``.ply``) sample the
surface at ``resolution`` points per direction with B-spline normals.
"""

from visurf.exports._export import (
    EXPORT_FORMATS,
    ExportFormat,
    default_formats,
    export_form,
    find_format,
)
from visurf.exports._iges import iges_text
from visurf.exports._mesh import DEFAULT_RESOLUTION, tessellation
from visurf.exports._rhino import to_rhino

__all__ = [
    "DEFAULT_RESOLUTION",
    "EXPORT_FORMATS",
    "ExportFormat",
    "default_formats",
    "export_form",
    "find_format",
    "iges_text",
    "tessellation",
    "to_rhino",
]
