"""Direct deformation (DDM, RDDM) and the tool library: pure functions over forms.

``new_form = f_TOOL(old_form, locus)`` (paper, sections 2.1-2.2). No asyncio,
CAN or vispy here; the actors wrap these functions.

* DDM point push: :func:`push_nearest` (figure 2-a), :func:`push_weighted` (figure 2-b).
* RDDM regional push: :func:`regional_push`, and :class:`RegionPush` for
  repeated pushes in one region (the haptic fast path), with
  :class:`GridTessellator` for incremental re-tessellation.
* Variations: :func:`swell` (figure 4-b), :func:`make_angle` (figure 2-c).
* Tools: the :class:`Tool` protocol, :class:`PushTool`, :class:`SwellTool`,
  :class:`TrowelTool`, :class:`CurvingTool`, :class:`TwistTool`, their
  parameters as frozen typed values (:class:`ToolSpec`: :class:`PushSpec`,
  :class:`SwellSpec`, :class:`TrowelSpec`, :class:`CurvingSpec`,
  :class:`TwistSpec`), and a :class:`ToolRegistry` (:func:`default_registry`)
  for user-defined tools.
* :func:`compact_deformed` (knot removal after a deformation, within a
  tolerance) and :func:`reuse_samples`.
* :class:`History` (undo/redo) and deformation processes
  (:class:`DeformationProcess`, :func:`save_process`, :func:`load_process`,
  :func:`replay_process`; format in :mod:`visurf.tools._process`).
"""

from visurf.tools._compact import compact_deformed, reuse_samples
from visurf.tools._curving import CurvingTool
from visurf.tools._ddm import nearest_control_point, push_nearest, push_weighted
from visurf.tools._history import History
from visurf.tools._process import (
    PROCESS_FORMAT,
    PROCESS_VERSION,
    DeformationProcess,
    ProcessStep,
    apply_step,
    load_process,
    process_from_dict,
    process_to_dict,
    replay_process,
    save_process,
)
from visurf.tools._protocol import ContactInfo, DeformResult, Locus, Tool
from visurf.tools._push import PushTool, SwellTool
from visurf.tools._rddm import RegionPush, regional_push
from visurf.tools._region import DEFAULT_MIN_MOVABLE
from visurf.tools._registry import ENTRY_POINT_GROUP, ToolRegistry, default_registry
from visurf.tools._specs import CurvingSpec, PushSpec, SwellSpec, ToolSpec, TrowelSpec, TwistSpec
from visurf.tools._tessellate import GridTessellator
from visurf.tools._trowel import TrowelTool
from visurf.tools._twist import TwistTool
from visurf.tools._variations import make_angle, swell

__all__ = [
    "DEFAULT_MIN_MOVABLE",
    "ENTRY_POINT_GROUP",
    "PROCESS_FORMAT",
    "PROCESS_VERSION",
    "ContactInfo",
    "CurvingSpec",
    "CurvingTool",
    "DeformResult",
    "DeformationProcess",
    "GridTessellator",
    "History",
    "Locus",
    "ProcessStep",
    "PushSpec",
    "PushTool",
    "RegionPush",
    "SwellSpec",
    "SwellTool",
    "Tool",
    "ToolRegistry",
    "ToolSpec",
    "TrowelSpec",
    "TrowelTool",
    "TwistSpec",
    "TwistTool",
    "apply_step",
    "compact_deformed",
    "default_registry",
    "load_process",
    "make_angle",
    "nearest_control_point",
    "process_from_dict",
    "process_to_dict",
    "push_nearest",
    "push_weighted",
    "regional_push",
    "replay_process",
    "reuse_samples",
    "save_process",
    "swell",
]
