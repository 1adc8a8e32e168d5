"""Bounded undo/redo over immutable forms.

Forms never change in place, so a history is just a list of form values and
a cursor into it: undo moves the cursor back, redo forward, and a new form
pushed after an undo drops the redo branch. The oldest entries fall off once
``limit`` is reached, so memory stays bounded during a long haptic session.
"""

from __future__ import annotations

from typing import Any

from visurf.errors import DeformationError


class History:
    """Undo/redo of form values, keeping at most ``limit`` of them.

    Not thread-safe: owned by one actor (the form actor).

    Args:
        limit: how many forms to keep (the current one included), >= 1.
        initial: optional first form.

    Raises:
        ValueError: if ``limit`` is not an int >= 1.
    """

    __slots__ = ("_cursor", "_forms", "_limit")

    def __init__(self, limit: int = 100, initial: Any = None) -> None:
        if isinstance(limit, bool) or not isinstance(limit, int) or limit < 1:
            raise ValueError(f"history limit must be an int >= 1, got {limit!r}")
        self._limit = limit
        self._forms: list[Any] = []
        self._cursor = -1
        if initial is not None:
            self.push(initial)

    @property
    def limit(self) -> int:
        """Most forms kept."""
        return self._limit

    @property
    def current(self) -> Any:
        """The current form, or None before the first push."""
        return self._forms[self._cursor] if self._cursor >= 0 else None

    @property
    def can_undo(self) -> bool:
        """Whether an older form is kept."""
        return self._cursor > 0

    @property
    def can_redo(self) -> bool:
        """Whether an undone form can be restored."""
        return 0 <= self._cursor < len(self._forms) - 1

    def __len__(self) -> int:
        return len(self._forms)

    def push(self, form: Any) -> None:
        """Make ``form`` current; drops the redo branch and, past ``limit``, the oldest form.

        Raises:
            ValueError: if ``form`` is None.
        """
        if form is None:
            raise ValueError("cannot push None onto the history; push a form")
        del self._forms[self._cursor + 1 :]
        self._forms.append(form)
        if len(self._forms) > self._limit:
            del self._forms[0 : len(self._forms) - self._limit]
        self._cursor = len(self._forms) - 1

    def undo(self) -> Any:
        """Step back and return the now current form.

        Raises:
            DeformationError: if there is nothing to undo (check :attr:`can_undo`).
        """
        if not self.can_undo:
            raise DeformationError("nothing to undo")
        self._cursor -= 1
        return self._forms[self._cursor]

    def redo(self) -> Any:
        """Step forward and return the now current form.

        Raises:
            DeformationError: if there is nothing to redo (check :attr:`can_redo`).
        """
        if not self.can_redo:
            raise DeformationError("nothing to redo")
        self._cursor += 1
        return self._forms[self._cursor]

    def clear(self, form: Any = None) -> None:
        """Forget everything; start again from ``form`` if given."""
        self._forms.clear()
        self._cursor = -1
        if form is not None:
            self.push(form)
