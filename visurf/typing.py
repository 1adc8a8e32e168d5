"""Types shared by every layer of ViSurf: numpy aliases and the protocols messages hold.

* numpy aliases: ``FloatArray`` (``float64`` arrays), ``IntArray`` (index
  arrays), ``ArrayLike``; geometry, tools and exports annotate with these.
* :class:`FormLike`: what a message holds as a form. The forms
  (:class:`visurf.forms.BSplineCurve`, :class:`visurf.forms.BSplineSurface`)
  are immutable values with a lossless ``to_dict`` (the ``visurf.form``
  layout), which is all a message needs of them.
* :class:`ToolSpecLike`: what a message holds as a tool: a frozen, typed,
  hashable spec naming its ``kind`` (:class:`visurf.tools.ToolSpec`).

Messages sit below forms and tools in the layers, so they name these
protocols rather than the classes; the codec (:mod:`visurf.recording`) knows
how to rebuild the values.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]
ArrayLike = npt.ArrayLike


@runtime_checkable
class FormLike(Protocol):
    """A B-spline form as messages carry it: an immutable value with a lossless dict."""

    @property
    def dim(self) -> int:
        """Dimension of the control points (2 or 3)."""
        ...

    def to_dict(self) -> dict[str, Any]:
        """The form as a ``visurf.form`` mapping (exactly, floats round-trip)."""
        ...


@runtime_checkable
class ToolSpecLike(Protocol):
    """A tool's parameters as messages carry them: frozen, typed, hashable, naming its kind."""

    @property
    def kind(self) -> str:
        """The tool kind (``"trowel"``, ...), the registry's name for it."""
        ...


__all__ = ["ArrayLike", "FloatArray", "FormLike", "IntArray", "ToolSpecLike"]
