"""Helpers shared by the exporters: atomic writes and 3D control data."""

from __future__ import annotations

import logging
import os
from collections.abc import Callable
from pathlib import Path

import numpy as np

from visurf import _atomic
from visurf.errors import ExportError
from visurf.forms import BSplineCurve, BSplineSurface
from visurf.forms._types import FloatArray

logger = logging.getLogger(__name__)


def write_atomically(
    path: str | os.PathLike[str], write: Callable[[Path], None], *, what: str
) -> Path:
    """Write a file through ``write(temp_path)`` and rename it onto ``path``.

    The temporary file lives in the target's folder, so the final
    ``os.replace`` is atomic: a reader sees the old file or the complete new
    one, never a torn one. On any failure the temporary file is removed and an
    existing file at ``path`` is left untouched.

    Args:
        path: the file to create or replace.
        write: writes the whole file to the path it is given.
        what: the format's name, for messages (``"IGES"``).

    Returns:
        ``path`` as a :class:`~pathlib.Path`.

    Raises:
        ExportError: if ``path`` is a folder or its folder cannot be written
            (the ``OSError`` is the ``__cause__``).
    """
    target = Path(path)
    folder = target.parent
    if target.is_dir():
        raise ExportError(f"cannot write {what} file {target}: it is a folder; give a file name")
    try:
        _atomic.write_atomically(target, write)
    except OSError as err:
        if not folder.is_dir() or not os.access(folder, os.W_OK):
            raise ExportError(
                f"cannot write {what} file {target}: folder {folder} is not writable "
                f"({err.strerror or err}); choose a path in a folder that exists and you may write to"
            ) from err
        raise ExportError(
            f"cannot write {what} file {target}: {err.strerror or err}; check the path and free space"
        ) from err
    logger.info("wrote %s file %s", what, target)
    return target


def points_3d(points: FloatArray, *, what: str) -> FloatArray:
    """Control points padded with zeros to 3 coordinates (a plane curve gets z = 0).

    Args:
        points: shape (..., dim) with dim <= 3.
        what: the format's name, for messages.

    Raises:
        ExportError: if dim > 3, which no CAD exchange format holds.
    """
    dim = points.shape[-1]
    if dim > 3:
        raise ExportError(
            f"{what} holds forms in 3D space only, but this form's control points have "
            f"{dim} coordinates; project it to 3 coordinates first"
        )
    if dim == 3:
        return np.asarray(points, dtype=np.float64)
    pad = np.zeros((*points.shape[:-1], 3 - dim))
    return np.concatenate((points, pad), axis=-1)


def check_form(form: object, *, what: str) -> BSplineCurve | BSplineSurface:
    """Return ``form`` if it is a curve or a surface.

    Raises:
        TypeError: for anything else.
    """
    if not isinstance(form, BSplineCurve | BSplineSurface):
        raise TypeError(
            f"{what} export needs a BSplineCurve or BSplineSurface, got {type(form).__name__}"
        )
    return form


def active_range(degree: int, knots: FloatArray, n_control: int) -> tuple[int, int]:
    """The control points ``[start, stop)`` that shape the domain ``[t_p, t_n]``.

    With unclamped knots the domain may begin (or end) on an empty span,
    ``t_p == t_(p+1)``: control point 0 is then supported on ``[t_0, t_(p+1)]``,
    which touches the domain only at its first point, where its basis function
    is 0. It does not shape the form, and openNURBS and OpenCASCADE reject
    such a knot vector, so writers drop it, with knot ``t_0``; likewise at
    the end. The form is unchanged on its domain.
    """
    p = degree
    start, stop = 0, n_control
    while stop - start > p + 1 and knots[start + p] == knots[start + p + 1]:
        start += 1
    while stop - start > p + 1 and knots[stop - 1] == knots[stop]:
        stop -= 1
    return start, stop
