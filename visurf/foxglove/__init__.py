"""Foxglove: the 3D scene in Foxglove's well-known schemas, live and in recordings.

* :class:`SceneEncoder`: what changed in a :class:`~visurf.drawing.ViewModel`
  as ``foxglove.SceneUpdate`` (forms as GLB models, control nets and region
  outlines as lines, the tool, the force arrow, the HUD),
  ``foxglove.FrameTransforms`` (``world`` -> ``device`` -> ``tool``) and
  ``foxglove.Log`` (the device's status) messages, protobuf-encoded
  (:class:`FoxgloveMessage`); the channel table is in :mod:`visurf.foxglove._scene`.
* :class:`SceneStream`: a view model fed by messages, encoded at most 30
  times a second of message time (latest state wins): what the live view
  and the recorder share.
* :class:`FoxgloveViewNode`: serves them live over Foxglove's WebSocket
  protocol (127.0.0.1 unless asked), at most 30 frames a second.
* :func:`glb_mesh`: a GLB model of one mesh (shared vertices, parts with their colours).

The SDK is the optional extra ``visurf[foxglove]`` (``foxglove-sdk``); this
package imports without it and says how to install it when it is needed.
"""

from visurf.foxglove._glb import MEDIA_TYPE, Part, glb_mesh, to_y_up
from visurf.foxglove._node import (
    DEFAULT_HOST,
    DEFAULT_PORT,
    FoxgloveViewNode,
    is_loopback,
    parse_endpoint,
)
from visurf.foxglove._scene import (
    FRAME_DEVICE,
    FRAME_TOOL,
    FRAME_TRANSFORMS,
    FRAME_WORLD,
    LOG,
    SCENE_UPDATE,
    TOPIC_DEVICE,
    TOPIC_FORCE,
    TOPIC_HUD,
    TOPIC_PREFIX,
    TOPIC_TF,
    TOPIC_TOOL,
    FoxgloveMessage,
    SceneEncoder,
    form_topic,
    net_topic,
    schema_of,
)
from visurf.foxglove._stream import MAX_RATE_HZ, SceneStream

__all__ = [
    "DEFAULT_HOST",
    "DEFAULT_PORT",
    "FRAME_DEVICE",
    "FRAME_TOOL",
    "FRAME_TRANSFORMS",
    "FRAME_WORLD",
    "LOG",
    "MAX_RATE_HZ",
    "MEDIA_TYPE",
    "SCENE_UPDATE",
    "TOPIC_DEVICE",
    "TOPIC_FORCE",
    "TOPIC_HUD",
    "TOPIC_PREFIX",
    "TOPIC_TF",
    "TOPIC_TOOL",
    "FoxgloveMessage",
    "FoxgloveViewNode",
    "Part",
    "SceneEncoder",
    "SceneStream",
    "form_topic",
    "glb_mesh",
    "is_loopback",
    "net_topic",
    "parse_endpoint",
    "schema_of",
    "to_y_up",
]
