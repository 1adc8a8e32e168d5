"""Type aliases shared by every layer of ViSurf: numpy arrays.

The one module for numpy aliases (``FloatArray`` is ``float64`` arrays,
``IntArray`` index arrays); geometry, tools and exports annotate with these.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]
ArrayLike = npt.ArrayLike

__all__ = ["ArrayLike", "FloatArray", "IntArray"]
