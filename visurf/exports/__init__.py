"""Export forms to the tools designers use: Rhino, IGES, STEP and triangle meshes.

``export_form(form, path)`` picks the format from the extension (or
``format=``) and writes atomically. The NURBS formats (``.3dm``, ``.igs``,
``.step``) are exact; the meshes (``.obj``, ``.stl``, ``.ply``) sample the
surface at ``resolution`` points per direction with B-spline normals.
"""

from visurf.exports._export import EXPORT_FORMATS, ExportFormat, export_form, find_format
from visurf.exports._iges import iges_text
from visurf.exports._mesh import tessellation
from visurf.exports._rhino import to_rhino

__all__ = [
    "EXPORT_FORMATS",
    "ExportFormat",
    "export_form",
    "find_format",
    "iges_text",
    "tessellation",
    "to_rhino",
]
