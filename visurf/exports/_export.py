"""Export dispatch: choose a writer by format name or file extension.

Formats live on ViSurf's one plugin registry (:class:`visurf._plugins.Registry`,
entry-point group ``visurf.exports``, whose entries are :class:`ExportFormat`
values). A format's writer is a lazy import path, so a missing optional package
(STEP's OpenCASCADE) only matters when its format is asked for.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from visurf._plugins import Registry, import_path
from visurf.errors import ExportError
from visurf.exports._common import check_form
from visurf.exports._mesh import DEFAULT_RESOLUTION

logger = logging.getLogger(__name__)

#: Entry-point group of third-party export formats (each an :class:`ExportFormat`).
EXPORT_ENTRY_POINT_GROUP = "visurf.exports"


@dataclass(frozen=True, slots=True)
class ExportFormat:
    """One file format a form can be exported to.

    Attributes:
        name: the format's name as ``format=`` takes it (lower case).
        suffixes: file extensions that select it (lower case, with the dot).
        writer: the writer's import path ``"module:function"``: ``(form, path) -> Path``
            or, when ``tessellated``, ``(form, path, fmt, *, resolution) -> Path``.
        tessellated: True for triangle meshes (approximate), False for exact NURBS.
        summary: one line for ``--help`` and error messages.
    """

    name: str
    suffixes: tuple[str, ...]
    writer: str
    tessellated: bool
    summary: str

    def load_writer(self) -> Callable[..., Path]:
        """The writer function, imported on first use.

        Raises:
            ExportError: if its module cannot be imported.
        """
        try:
            writer: Callable[..., Path] = import_path(self.writer)
        except (ImportError, AttributeError) as err:
            raise ExportError(
                f"export format {self.name!r}: cannot import {self.writer!r}: {err}"
            ) from err
        return writer


EXPORT_FORMATS: tuple[ExportFormat, ...] = (
    ExportFormat(
        "3dm", (".3dm",), "visurf.exports._rhino:write_3dm", False, "Rhino model, exact NURBS"
    ),
    ExportFormat(
        "iges",
        (".igs", ".iges"),
        "visurf.exports._iges:write_iges",
        False,
        "IGES 5.3, exact NURBS (entity 128 / 126)",
    ),
    ExportFormat(
        "step",
        (".step", ".stp"),
        "visurf.exports._step:write_step",
        False,
        "STEP AP214, exact NURBS (optional extra 'step')",
    ),
    ExportFormat(
        "obj", (".obj",), "visurf.exports._mesh:write_mesh", True, "Wavefront OBJ triangle mesh"
    ),
    ExportFormat(
        "stl", (".stl",), "visurf.exports._mesh:write_mesh", True, "ASCII STL triangle mesh"
    ),
    ExportFormat(
        "ply", (".ply",), "visurf.exports._mesh:write_mesh", True, "binary PLY triangle mesh"
    ),
)


def _is_format(obj: object) -> str:
    return "" if isinstance(obj, ExportFormat) else f"{obj!r} is not an ExportFormat"


def default_formats(*, entry_points: bool = True) -> Registry[ExportFormat]:
    """A new registry of the built-in formats and (by default) the installed entry points."""
    registry: Registry[ExportFormat] = Registry(
        "export format",
        ExportError,
        group=EXPORT_ENTRY_POINT_GROUP,
        builtins={f.name: f for f in EXPORT_FORMATS},
        check=_is_format,
        hint="choose one of",
    )
    if entry_points:
        registry.add_entry_points()
    return registry


def find_format(
    path: str | os.PathLike[str],
    format: str | None = None,
    formats: Registry[ExportFormat] | None = None,
) -> ExportFormat:
    """The format named by ``format``, else the one ``path``'s extension selects.

    Args:
        path: the file to write.
        format: a format name (case-insensitive; a suffix like ``"igs"`` too).
        formats: the registry to look in (default :func:`default_formats`).

    Raises:
        ExportError: for an unknown format name or extension (the message lists
            the known ones).
    """
    registry = formats or default_formats()
    known = [registry.load(name) for name in registry.names()]
    if format is not None:
        if not isinstance(format, str):
            raise TypeError(f"format must be a str, got {type(format).__name__}")
        wanted = format.strip().lower().lstrip(".")
        for fmt in known:
            if wanted == fmt.name or f".{wanted}" in fmt.suffixes:
                return fmt
        return registry.load(wanted)  # raises, naming the known formats
    suffix = Path(path).suffix.lower()
    for fmt in known:
        if suffix in fmt.suffixes:
            return fmt
    suffixes = ", ".join(s for f in known for s in f.suffixes)
    shown = repr(suffix) if suffix else "no extension"
    raise ExportError(
        f"cannot tell the export format of {os.fspath(path)!r} ({shown}); "
        f"use one of the extensions {suffixes} or pass format= ({', '.join(registry.names())})"
    )


def export_form(
    form: object,
    path: str | os.PathLike[str],
    format: str | None = None,
    *,
    resolution: int | tuple[int, int] = DEFAULT_RESOLUTION,
    formats: Registry[ExportFormat] | None = None,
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
        formats: the registry of formats (default :func:`default_formats`).

    Returns:
        The path written.

    Raises:
        ExportError: unknown format, a form the format cannot hold (a curve as
            a mesh), a missing optional package (STEP), or an unwritable path.
        TypeError: if ``form`` is not a curve or a surface.
    """
    fmt = find_format(path, format, formats)
    check_form(form, what=fmt.name)
    writer = fmt.load_writer()
    logger.debug("exporting %r as %s to %s", form, fmt.name, path)
    if fmt.tessellated:
        written: Path = writer(form, path, fmt.name, resolution=resolution)
    else:
        written = writer(form, path)
    return written
