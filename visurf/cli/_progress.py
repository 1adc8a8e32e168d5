"""Progress bars for long command-line work (tqdm, on standard error).

Bars show only when standard error is a terminal, so logs, pipes and tests
get the summary lines alone.
"""

from __future__ import annotations

import sys
from collections.abc import Iterable, Iterator
from typing import Any, TypeVar

from tqdm import tqdm

T = TypeVar("T")


def bar(total: float | None, desc: str, unit: str = "it", **kwargs: Any) -> tqdm[Any]:
    """A progress bar of ``total`` units (None when the total is unknown).

    Args:
        total: how many units make the whole job, or None.
        desc: what is being done, a few words.
        unit: the unit counted (``"s"``, ``"frame"``, ``"file"``).
        **kwargs: passed to :class:`tqdm.tqdm`.
    """
    kwargs.setdefault("disable", not _is_tty())
    kwargs.setdefault("leave", False)
    return tqdm(total=total, desc=desc, unit=unit, file=sys.stderr, dynamic_ncols=True, **kwargs)


def track(items: Iterable[T], desc: str, total: int | None = None, unit: str = "it") -> Iterator[T]:
    """Iterate over ``items`` with a progress bar."""
    with bar(total, desc, unit) as b:
        for item in items:
            yield item
            b.update(1)


def _is_tty() -> bool:
    try:
        return sys.stderr.isatty()
    except (AttributeError, ValueError):  # a closed or replaced stream
        return False
