"""The actor runtime: actors, topics, services, parameters, clocks, launch, recording.

Forms and tools run as actors (paper, section 3): a :class:`ToolActor`
collides its tool with the latest snapshot of each form and sends the
:class:`FormActor` a deform request; the form deforms itself and publishes
its new state. See ``configs/launch/`` for launch files and ``visurf launch``,
``record``, ``replay`` and ``info`` for the command line.
"""

from visurf.actors._actor import Actor, ActorState, OverflowPolicy
from visurf.actors._clock import Clock, SimClock, WallClock, wait_with_timeout
from visurf.actors._codec import MessageCodec, message_types
from visurf.actors._form_actor import (
    FormActor,
    form_actor_name,
    form_deform_topic,
    form_rejected_topic,
    form_state_topic,
    form_unchanged_topic,
    hardness_param,
)
from visurf.actors._introspect import NodeInfo, SystemInfo, TopicInfo, format_info, introspect
from visurf.actors._launch import LaunchResult, make_form, run_launch
from visurf.actors._launch_spec import LaunchSpec, load_launch, parse_launch
from visurf.actors._recording import (
    RecordedMessage,
    RecordingInfo,
    RecordingReader,
    RecordingWriter,
    format_recording_info,
    read_recording,
    recording_info,
)
from visurf.actors._replay import (
    RecorderActor,
    ReplayReport,
    export_process,
    process_to_requests,
    recorded_form_states,
    replay_file,
    replay_process_file,
    replay_recording,
)
from visurf.actors._scripted import ScriptedPoseSource, SelectEvent, Waypoint
from visurf.actors._services import Parameter, Parameters, Services
from visurf.actors._system import ActorSystem, Failure, Strategy, SupervisionPolicy
from visurf.actors._tool_actor import ToolActor, stiffness_param
from visurf.actors._topics import (
    CONTACT_TOPIC,
    POSE_TOPIC,
    WRENCH_TOPIC,
    QoS,
    Subscription,
    Topic,
    TopicBus,
)

__all__ = [
    "CONTACT_TOPIC",
    "POSE_TOPIC",
    "WRENCH_TOPIC",
    "Actor",
    "ActorState",
    "ActorSystem",
    "Clock",
    "Failure",
    "FormActor",
    "LaunchResult",
    "LaunchSpec",
    "MessageCodec",
    "NodeInfo",
    "OverflowPolicy",
    "Parameter",
    "Parameters",
    "QoS",
    "RecordedMessage",
    "RecorderActor",
    "RecordingInfo",
    "RecordingReader",
    "RecordingWriter",
    "ReplayReport",
    "ScriptedPoseSource",
    "SelectEvent",
    "Services",
    "SimClock",
    "Strategy",
    "Subscription",
    "SupervisionPolicy",
    "SystemInfo",
    "ToolActor",
    "Topic",
    "TopicBus",
    "TopicInfo",
    "WallClock",
    "Waypoint",
    "export_process",
    "form_actor_name",
    "form_deform_topic",
    "form_rejected_topic",
    "form_state_topic",
    "form_unchanged_topic",
    "format_info",
    "format_recording_info",
    "hardness_param",
    "introspect",
    "load_launch",
    "make_form",
    "message_types",
    "parse_launch",
    "process_to_requests",
    "read_recording",
    "recorded_form_states",
    "recording_info",
    "replay_file",
    "replay_process_file",
    "replay_recording",
    "run_launch",
    "stiffness_param",
    "wait_with_timeout",
]
