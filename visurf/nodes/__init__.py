"""The nodes of the domain: the actors a ViSurf system is made of (paper, section 3).

* :class:`FormActor`: owns one form, deforms it on request, undo/redo, save/restore.
* :class:`ToolActor`: collides the active tool with the forms, publishes the
  contact for force feedback, and tells a form how to deform.
* :class:`ScriptedPoseSource`: plays a pose trajectory (:class:`Waypoint`) with
  timed tool switches (:class:`SelectEvent`), in place of the device.
* :class:`DeviceNode`: the haptic rig (CANopen master, haptic loop) as a node.
* :class:`WarmUp`: ask a tool or form node to compile its kernels before the device moves.
* :func:`deform_step` / :class:`DeformWorker`: a form node's deforming step
  (the tool's deformation, then compaction), in process or in a worker process.
"""

from visurf.nodes._device import DeviceNode
from visurf.nodes._form_actor import FormActor
from visurf.nodes._offload import DeformWorker, deform_step
from visurf.nodes._scripted import ScriptedPoseSource, SelectEvent, Waypoint
from visurf.nodes._tool_actor import ToolActor
from visurf.nodes._warmup import WarmUp

__all__ = [
    "DeformWorker",
    "DeviceNode",
    "FormActor",
    "ScriptedPoseSource",
    "SelectEvent",
    "ToolActor",
    "WarmUp",
    "Waypoint",
    "deform_step",
]
