"""Atomic file writes shared by every writer (forms, processes, exports, images).

A file is written to a temporary file in the target's folder and renamed onto
the target, so a reader sees the old file or the complete new one, never a
torn one; on any failure the temporary file is removed and an existing target
is left untouched.
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

#: Permissions of a written file. ``mkstemp`` makes its file private (0600);
#: models, processes and pictures are meant to be shared, so they get 0644.
FILE_MODE = 0o644


def write_atomically(path: str | os.PathLike[str], write: Callable[[Path], None]) -> Path:
    """Write a file through ``write(temp_path)`` and rename it onto ``path``.

    Args:
        path: the file to create or replace.
        write: writes the whole file to the path it is given.

    Returns:
        ``path`` as a :class:`~pathlib.Path`.

    Raises:
        OSError: if the folder cannot be written or the write fails (callers
            wrap it in their own error with a hint).
    """
    target = Path(path)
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
    return target


def write_json_atomically(path: str | os.PathLike[str], payload: Any) -> Path:
    """Write ``payload`` as JSON (no NaN/inf) atomically; see :func:`write_atomically`."""

    def write(tmp: Path) -> None:
        with open(tmp, "w", encoding="utf-8") as fh:
            json.dump(payload, fh, allow_nan=False)
            fh.write("\n")

    return write_atomically(path, write)
