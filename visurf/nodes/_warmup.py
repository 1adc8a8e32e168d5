"""Warming the nodes up before the device moves: every kernel compiled where it runs.

numba compiles a kernel the first time it runs (or loads it from the on-disk
cache). A tool's first contact, or a form node's first deformation in its
worker process, would otherwise stall for seconds on a fresh clone while the
device already runs: the user feels it, and the requests pile up behind it.
The launch runner sends :class:`WarmUp` to every tool node and every form node
before it spawns the device; each runs the tools once against its forms.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from visurf.tools import Locus
from visurf.typing import ToolSpecLike

#: How far under the middle of a surface the warm-up locus lies, m.
WARM_UP_DEPTH_M = 0.002


@dataclass(frozen=True, slots=True)
class WarmUp:
    """Ask a tool or form node to run each tool once against each form (compiles kernels).

    A tool node collides and deforms with each tool in its own process; a form
    node runs its whole deforming step (deformation, compaction, the state's
    JSON) where it deforms, in its worker process when it has one. Results are
    discarded: no form changes. Reply: the number of tool/form pairs exercised.

    Attributes:
        tools: extra tool specs to prime (a tool node always primes its active tool).
    """

    tools: tuple[ToolSpecLike, ...] = ()


def warm_up_locus(form: Any) -> Locus | None:
    """A locus just under the middle of ``form`` (None for a form without normals)."""
    if not hasattr(form, "normal") or not hasattr(form, "domain"):
        return None
    (u0, u1), (v0, v1) = form.domain
    u, v = 0.5 * (u0 + u1), 0.5 * (v0 + v1)
    point = np.asarray(form.evaluate(np.array(u), np.array(v)), dtype=float)
    normal = np.asarray(form.normal(np.array(u), np.array(v)), dtype=float)
    return Locus(tuple(float(c) for c in point - WARM_UP_DEPTH_M * normal))  # type: ignore[arg-type]
