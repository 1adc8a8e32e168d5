"""Bounded undo/redo over immutable forms, kept as deltas.

The history holds the current form whole and, for every other state, the
bit-exact difference that rebuilds it from its neighbour
(:func:`visurf.forms.lowlevel.form_delta`): a regional deformation changes a few
knots and a block of control points, so a step costs a small fraction of a
form. Undo rebuilds the previous form from the current one and keeps the
delta back to where it came from for redo; a new form pushed after an undo
drops the redo branch. The oldest steps fall off once ``limit`` states are
kept or the history holds more than ``limit_mb`` megabytes (1 MB = 10^6
bytes), so memory stays bounded during a long haptic session.

Undo and redo give forms equal bit for bit to those pushed (``==``, the same
knots, control points and weights, the same homogeneous net), as new values:
not the very objects pushed, except the current one.
"""

from __future__ import annotations

from collections import deque
from typing import Any

from visurf.errors import DeformationError
from visurf.forms.lowlevel import FormDelta, form_delta, form_nbytes


class History:
    """Undo/redo of form values, keeping at most ``limit`` states and ``limit_mb`` megabytes.

    Not thread-safe: owned by one actor (the form actor).

    Args:
        limit: how many states to keep (the current one included), >= 1.
        initial: optional first form.
        limit_mb: most megabytes the history may hold (the current form
            counts, so at least it is kept); None for no memory bound.

    Raises:
        ValueError: if ``limit`` is not an int >= 1 or ``limit_mb`` not > 0.
    """

    __slots__ = ("_current", "_future", "_limit", "_limit_bytes", "_nbytes", "_past")

    def __init__(
        self, limit: int = 100, initial: Any = None, limit_mb: float | None = None
    ) -> None:
        if isinstance(limit, bool) or not isinstance(limit, int) or limit < 1:
            raise ValueError(f"history limit must be an int >= 1, got {limit!r}")
        if limit_mb is not None and (
            isinstance(limit_mb, bool) or not isinstance(limit_mb, int | float) or not limit_mb > 0
        ):
            raise ValueError(
                f"history limit_mb must be a number of megabytes > 0, got {limit_mb!r}"
            )
        self._limit = limit
        self._limit_bytes = None if limit_mb is None else float(limit_mb) * 1e6
        self._current: Any = None
        self._past: deque[FormDelta] = deque()  # [-1] rebuilds the state before the current one
        self._future: list[FormDelta] = []  # [-1] rebuilds the state after the current one
        self._nbytes = 0  # of the deltas
        if initial is not None:
            self.push(initial)

    @property
    def limit(self) -> int:
        """Most states kept."""
        return self._limit

    @property
    def limit_mb(self) -> float | None:
        """Most megabytes kept, or None."""
        return None if self._limit_bytes is None else self._limit_bytes / 1e6

    @property
    def current(self) -> Any:
        """The current form, or None before the first push."""
        return self._current

    @property
    def can_undo(self) -> bool:
        """Whether an older form is kept."""
        return bool(self._past)

    @property
    def can_redo(self) -> bool:
        """Whether an undone form can be restored."""
        return bool(self._future)

    @property
    def nbytes(self) -> int:
        """Bytes of array data held: every delta and the current form."""
        return self._nbytes + form_nbytes(self._current)

    def __len__(self) -> int:
        return 0 if self._current is None else len(self._past) + 1 + len(self._future)

    def push(self, form: Any) -> None:
        """Make ``form`` current; drops the redo branch and, past the limits, the oldest states.

        Raises:
            ValueError: if ``form`` is None.
        """
        if form is None:
            raise ValueError("cannot push None onto the history; push a form")
        for delta in self._future:
            self._nbytes -= delta.nbytes
        self._future.clear()
        if self._current is not None:
            self._keep(self._past, form_delta(form, self._current))
        self._current = form
        self._trim()

    def _keep(self, side: deque[FormDelta] | list[FormDelta], delta: FormDelta) -> None:
        side.append(delta)
        self._nbytes += delta.nbytes

    def _trim(self) -> None:
        while self._past and (
            len(self) > self._limit
            or (self._limit_bytes is not None and self.nbytes > self._limit_bytes)
        ):
            self._nbytes -= self._past.popleft().nbytes

    def undo(self) -> Any:
        """Step back and return the now current form.

        Raises:
            DeformationError: if there is nothing to undo (check :attr:`can_undo`).
        """
        if not self._past:
            raise DeformationError("nothing to undo")
        return self._step(self._past, self._future)

    def redo(self) -> Any:
        """Step forward and return the now current form.

        Raises:
            DeformationError: if there is nothing to redo (check :attr:`can_redo`).
        """
        if not self._future:
            raise DeformationError("nothing to redo")
        return self._step(self._future, self._past)

    def _step(
        self, ahead: deque[FormDelta] | list[FormDelta], behind: deque[FormDelta] | list[FormDelta]
    ) -> Any:
        """Rebuild the state ``ahead[-1]`` leads to; keep the way back on ``behind``."""
        delta = ahead.pop()
        self._nbytes -= delta.nbytes
        state = delta.apply(self._current)
        self._keep(behind, form_delta(state, self._current))
        self._current = state
        self._trim()
        return state

    def clear(self, form: Any = None) -> None:
        """Forget everything; start again from ``form`` if given."""
        self._current = None
        self._past.clear()
        self._future.clear()
        self._nbytes = 0
        if form is not None:
            self.push(form)
