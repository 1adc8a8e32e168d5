"""Tool specs: a tool's parameters as one frozen, typed value per tool kind.

A :class:`ToolSpec` is what a deform request, a tool switch, a launch file and
a recording carry for a tool: a ``msgspec.Struct`` tagged with its ``kind``
(``{"kind": "trowel", "length_m": 0.1, ...}`` as data), hashable, so the
registry builds each distinct tool once and the form actor deforms with the
very tool the tool actor collided with. A spec checks types and ranges
(a size in (0, 10] m, a share in [0, 1], ...: a NaN, a negative size or a
tool 1e300 m long is refused with its path) and refuses unknown keys; what
depends on the form is the tool's to check.

Each built-in tool names its spec class (``spec_type``); a user-defined tool
may define its own (subclass :class:`ToolSpec` with ``tag="<kind>"``), or let
the registry derive one from its constructor's signature.
"""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec
from msgspec import Meta

from visurf.tools._region import DEFAULT_MIN_MOVABLE

#: The longest a tool may be, m (a hand tool; forms are at most 100 m).
MAX_TOOL_M = 10.0
Size = Annotated[float, Meta(gt=0, le=MAX_TOOL_M)]
#: A share of a size, 0..1 (blends, margins).
Share = Annotated[float, Meta(ge=0, le=1)]
Resolution = Annotated[float, Meta(gt=0, le=1)]
Continuity = Annotated[int, Meta(ge=0, le=9)]
Movable = Annotated[int, Meta(ge=1, le=64)]


class ToolSpec(
    msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True, tag_field="kind"
):
    """Base of every tool kind's parameters (subclass with ``tag="<kind>"``).

    Attributes:
        kind: the tool kind, the registry's name for it (the class's tag).
    """

    @property
    def kind(self) -> str:
        """The tool kind (``"trowel"``, ...)."""
        tag = type(self).__struct_config__.tag
        return str(tag)


class PushSpec(ToolSpec, frozen=True, tag="push"):
    """:class:`~visurf.tools.PushTool`: an RDDM push with a spherical tip (see the tool)."""

    size_m: Size = 0.05
    tip_radius_m: Size = 0.005
    continuity: Continuity | None = None
    min_movable: Movable = DEFAULT_MIN_MOVABLE
    method: Literal["regional", "weighted", "nearest"] = "regional"


class SwellSpec(PushSpec, frozen=True, tag="swell"):
    """:class:`~visurf.tools.SwellTool`: the swelling variation; the push's parameters."""


class TrowelSpec(ToolSpec, frozen=True, tag="trowel"):
    """:class:`~visurf.tools.TrowelTool`: a flat blade (see the tool)."""

    length_m: Size = 0.1
    width_m: Size = 0.05
    confine: Literal["paper", "strict"] = "paper"
    margin: Share = 0.1


class CurvingSpec(ToolSpec, frozen=True, tag="curving"):
    """:class:`~visurf.tools.CurvingTool`: a spherical or cylindrical face (see the tool)."""

    radius_m: Size = 0.05
    face: Literal["sphere", "cylinder"] = "sphere"
    length_m: Size | None = None
    blend: Share = 0.25
    resolution: Resolution = 0.2
    min_movable: Movable = 4
    continuity: Continuity | None = None


class TwistSpec(ToolSpec, frozen=True, tag="twist"):
    """:class:`~visurf.tools.TwistTool`: a grip that twists the region (see the tool)."""

    length_m: Size = 0.2
    width_m: Size = 0.1
    reach_m: Size | None = None
    blend: Share = 0.5
    resolution: Resolution = 0.2
    min_movable: Movable = 4
    continuity: Continuity | None = None
