"""The one atomic file writer of ViSurf (forms, processes, exports, images, benchmarks).

A file is written to a temporary file in the target's folder and renamed onto
the target, so a reader sees the old file or the complete new one, never a
torn one; on any failure the temporary file is removed and an existing target
is left untouched.

Writers that report their own error class (the exporters' and the renderer's
:class:`~visurf.errors.ExportError`) pass it as ``error``: a folder that is
missing or read-only, or a target that is a folder, then becomes that error
with a message naming the file and what to do, the ``OSError`` as its cause.
"""

from __future__ import annotations

import contextlib
import errno
import json
import logging
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

from visurf.errors import OutputError

logger = logging.getLogger(__name__)

#: OSErrors that mean the disk (not the path) failed the write.
DISK_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EIO})

#: Permissions of a written file. ``mkstemp`` makes its file private (0600);
#: models, processes and pictures are meant to be shared, so they get 0644.
FILE_MODE = 0o644


def write_atomically(
    path: str | os.PathLike[str],
    write: Callable[[Path], None],
    *,
    what: str = "",
    error: type[Exception] | None = None,
) -> Path:
    """Write a file through ``write(temp_path)`` and rename it onto ``path``.

    Args:
        path: the file to create or replace.
        write: writes the whole file to the path it is given.
        what: the file's kind for messages (``"IGES"``, ``"PNG"``).
        error: raise this class (with a hint, the ``OSError`` as its cause)
            instead of the bare ``OSError``.

    Returns:
        ``path`` as a :class:`~pathlib.Path`.

    Raises:
        OutputError: the disk filled up or failed during the write (nothing written).
        OSError: if the folder cannot be written or the write fails and no
            ``error`` class is given.
        Exception: ``error``, when given, for the same failures and for a
            target that is a folder.
    """
    target = Path(path)
    label = f"{what} file" if what else "file"
    if error is not None and target.is_dir():
        raise error(f"cannot write {label} {target}: it is a folder; give a file name")
    if target.exists() and not target.is_file():
        # a rename onto /dev/full or a FIFO would replace the device node itself
        raise (error or IsADirectoryError)(
            f"cannot write {label} {target}: it is not a regular file; give a file name"
        )
    try:
        _replace(target, write)
    except OSError as err:
        if err.errno in DISK_ERRNOS:
            raise OutputError(
                f"cannot write {label} {target}: {err.strerror or err} (the disk is full or "
                "failing); nothing was written"
            ) from err
        if error is None:
            raise
        folder = target.parent
        if not folder.is_dir() or not os.access(folder, os.W_OK):
            raise error(
                f"cannot write {label} {target}: folder {folder} is not writable "
                f"({err.strerror or err}); choose a path in a folder that exists and you may write to"
            ) from err
        raise error(
            f"cannot write {label} {target}: {err.strerror or err}; check the path and free space"
        ) from err
    if what:
        logger.info("wrote %s %s", label, target)
    return target


def _replace(target: Path, write: Callable[[Path], None]) -> None:
    fd, tmp_name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".part", dir=target.parent)
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        write(tmp)
        with open(tmp, "rb") as fh:
            os.fsync(fh.fileno())
        os.chmod(tmp, FILE_MODE)
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        raise


def write_json_atomically(
    path: str | os.PathLike[str],
    payload: Any,
    *,
    indent: int | None = None,
    allow_nan: bool = False,
) -> Path:
    """Write ``payload`` as JSON atomically; see :func:`write_atomically`.

    Args:
        path: the file to create or replace.
        payload: JSON-safe data.
        indent: pretty-print with this indent (None: compact).
        allow_nan: write NaN / infinity as JavaScript literals (benchmark
            figures may hold them); model files never do.

    Raises:
        ValueError: if ``payload`` holds NaN or infinity and ``allow_nan`` is
            False (nothing is written).
        OSError: as :func:`write_atomically`.
    """

    def write(tmp: Path) -> None:
        with open(tmp, "w", encoding="utf-8") as fh:
            json.dump(payload, fh, allow_nan=allow_nan, indent=indent)
            fh.write("\n")

    return write_atomically(path, write)
