"""Export dispatch: choose a writer by format name or file extension.

Writers are imported lazily by module name, so a missing optional package
(STEP's OpenCASCADE) only matters when its format is asked for.
"""

from __future__ import annotations

import importlib
import logging
import os
from dataclasses import dataclass
from pathlib import Path

from visurf.errors import ExportError
from visurf.exports._common import check_form
from visurf.exports._mesh import DEFAULT_RESOLUTION

logger = logging.getLogger(__name__)


@dataclass(frozen=True, slots=True)
class ExportFormat:
    """One file format a form can be exported to.

    Attributes:
        name: the format's name as ``format=`` takes it (lower case).
        suffixes: file extensions that select it (lower case, with the dot).
        module: the module holding the writer.
        function: the writer, ``(form, path) -> Path`` or, when
            ``tessellated``, ``(form, path, fmt, *, resolution) -> Path``.
        tessellated: True for triangle meshes (approximate), False for exact NURBS.
        summary: one line for ``--help`` and error messages.
    """

    name: str
    suffixes: tuple[str, ...]
    module: str
    function: str
    tessellated: bool
    summary: str


EXPORT_FORMATS: tuple[ExportFormat, ...] = (
    ExportFormat(
        "3dm", (".3dm",), "visurf.exports._rhino", "write_3dm", False, "Rhino model, exact NURBS"
    ),
    ExportFormat(
        "iges",
        (".igs", ".iges"),
        "visurf.exports._iges",
        "write_iges",
        False,
        "IGES 5.3, exact NURBS (entity 128 / 126)",
    ),
    ExportFormat(
        "step",
        (".step", ".stp"),
        "visurf.exports._step",
        "write_step",
        False,
        "STEP AP214, exact NURBS (optional extra 'step')",
    ),
    ExportFormat(
        "obj", (".obj",), "visurf.exports._mesh", "write_mesh", True, "Wavefront OBJ triangle mesh"
    ),
    ExportFormat(
        "stl", (".stl",), "visurf.exports._mesh", "write_mesh", True, "ASCII STL triangle mesh"
    ),
    ExportFormat(
        "ply", (".ply",), "visurf.exports._mesh", "write_mesh", True, "binary PLY triangle mesh"
    ),
)


def _choices() -> str:
    return ", ".join(f.name for f in EXPORT_FORMATS)


def find_format(path: str | os.PathLike[str], format: str | None = None) -> ExportFormat:
    """The format named by ``format``, else the one ``path``'s extension selects.

    Raises:
        ExportError: for an unknown format name or extension (the message lists
            the known ones).
    """
    if format is not None:
        if not isinstance(format, str):
            raise TypeError(f"format must be a str, got {type(format).__name__}")
        wanted = format.strip().lower().lstrip(".")
        for fmt in EXPORT_FORMATS:
            if wanted == fmt.name or f".{wanted}" in fmt.suffixes:
                return fmt
        raise ExportError(f"unknown export format {format!r}; choose one of {_choices()}")
    suffix = Path(path).suffix.lower()
    for fmt in EXPORT_FORMATS:
        if suffix in fmt.suffixes:
            return fmt
    known = ", ".join(s for f in EXPORT_FORMATS for s in f.suffixes)
    shown = repr(suffix) if suffix else "no extension"
    raise ExportError(
        f"cannot tell the export format of {os.fspath(path)!r} ({shown}); "
        f"use one of the extensions {known} or pass format= ({_choices()})"
    )


def export_form(
    form: object,
    path: str | os.PathLike[str],
    format: str | None = None,
    *,
    resolution: int | tuple[int, int] = DEFAULT_RESOLUTION,
) -> Path:
    """Write ``form`` to ``path`` in a CAD or mesh format.

    The file is written to a temporary file in the same folder and renamed
    onto ``path``, so an existing file is replaced whole or not at all.

    Args:
        form: a :class:`~visurf.forms.BSplineSurface` or :class:`~visurf.forms.BSplineCurve`.
        path: the file to write; its extension chooses the format unless ``format`` is given.
        format: one of ``3dm``, ``iges``, ``step``, ``obj``, ``stl``, ``ply`` (case-insensitive).
        resolution: samples per parameter direction for mesh formats (int or
            ``(n_u, n_v)``, each >= 2); ignored by the exact NURBS formats.

    Returns:
        The path written.

    Raises:
        ExportError: unknown format, a form the format cannot hold (a curve as
            a mesh), a missing optional package (STEP), or an unwritable path.
        TypeError: if ``form`` is not a curve or a surface.
    """
    fmt = find_format(path, format)
    check_form(form, what=fmt.name)
    writer = getattr(importlib.import_module(fmt.module), fmt.function)
    logger.debug("exporting %r as %s to %s", form, fmt.name, path)
    if fmt.tessellated:
        written: Path = writer(form, path, fmt.name, resolution=resolution)
    else:
        written = writer(form, path)
    return written
