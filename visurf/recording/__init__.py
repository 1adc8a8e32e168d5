"""Recording: the message codec, MCAP recordings, the recorder node, replay.

* :class:`MessageCodec`: every :mod:`visurf.messages` type as JSON (with a
  JSON schema per type) for recordings.
* :class:`RecordingWriter` / :class:`RecordingReader` (:func:`read_recording`,
  :func:`recording_info`, :func:`format_recording_info`): MCAP files that
  Foxglove and the ``mcap`` CLI open; a crash leaves a readable prefix;
  channels of other encodings (Foxglove's protobuf scene) are listed, not read.
* :class:`RecorderActor`: records a running system's topics, and with
  ``foxglove=True`` the 3D scene in Foxglove's schemas beside them.
* Replay: :func:`replay_recording` into a running system, :func:`replay_file`
  into fresh form actors, :func:`export_process` / :func:`replay_process_file`
  between recordings and deformation processes.
"""

from visurf.recording._codec import MessageCodec, message_types
from visurf.recording._mcap import (
    PARAMETERS_METADATA,
    ParameterValues,
    RecordedMessage,
    RecordingReader,
    RecordingWriter,
    format_recording_info,
    read_recording,
    recording_info,
)
from visurf.recording._recorder import FOXGLOVE_ENCODING, RecorderActor
from visurf.recording._replay import (
    ReplayReport,
    export_process,
    process_to_requests,
    recorded_form_states,
    replay_file,
    replay_process_file,
    replay_recording,
)

__all__ = [
    "FOXGLOVE_ENCODING",
    "PARAMETERS_METADATA",
    "MessageCodec",
    "ParameterValues",
    "RecordedMessage",
    "RecorderActor",
    "RecordingReader",
    "RecordingWriter",
    "ReplayReport",
    "export_process",
    "format_recording_info",
    "message_types",
    "process_to_requests",
    "read_recording",
    "recorded_form_states",
    "recording_info",
    "replay_file",
    "replay_process_file",
    "replay_recording",
]
