"""The recorder node: a running system's topics into an MCAP file, with Foxglove's scene beside them.

With ``foxglove=True`` the recorder also feeds every message it records to a
:class:`~visurf.foxglove.SceneStream` and writes the scene in Foxglove's
well-known schemas (``/foxglove/...`` channels, protobuf; see
:mod:`visurf.foxglove`) at most ``foxglove_rate_hz`` times a second of the
recording's time, so Foxglove's 3D panel shows the recording. Readers of
ViSurf skip those channels (:class:`~visurf.recording.RecordingReader` lists
them); replay ignores them. The parameters' values (a form's hardness, a
tool's stiffness) are recorded whenever they change, checked every flush
interval, as metadata records.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from visurf import names
from visurf.actors import Actor, OverflowPolicy, QoS, Subscription
from visurf.errors import OutputError
from visurf.foxglove import FoxgloveMessage, SceneStream, schema_of
from visurf.recording._codec import MessageCodec
from visurf.recording._mcap import RecordingWriter
from visurf.typing import ToolSpecLike

logger = logging.getLogger(__name__)

#: The message encoding of Foxglove's schemas in a recording.
FOXGLOVE_ENCODING = "protobuf"


class RecorderActor(Actor):
    """Records topics to an MCAP file (``visurf record`` and the launch ``[record]`` table).

    Messages are taken from the bus synchronously (a tap: none is missed
    however fast the publisher) into a bounded queue of ``depth`` messages
    and written in this actor's task; an overflow is counted in ``dropped``
    and logged, never silent. The file is closed in :meth:`on_stop`. A write the
    disk refuses ends the recording (the file keeps its complete chunks) with an
    :class:`~visurf.errors.OutputError`; spawn it with a ``stop`` supervision
    policy, as the launch runner does: restarting it could not mend the disk.

    Args:
        path: the MCAP file to write.
        topics: the topics to record; empty records every topic.
        name: node name.
        depth: queue length between the bus and the file.
        flush_interval_s: chunk flush interval (bounds what a crash loses).
        codec: the message codec (default: every :mod:`visurf.messages` class).
        foxglove: also write the scene in Foxglove's schemas.
        foxglove_rate_hz: most scene frames per second of recording time.
        hardness_n: the hardness the scene's HUD shows, newtons.
        tool_spec: the tool the scene shows before a deform request names one.

    Raises:
        ConfigError: for ``foxglove=True`` without the ``foxglove`` extra.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        topics: Iterable[names.Topic[Any]] = (),
        name: str = "recorder",
        depth: int = 100_000,
        flush_interval_s: float = 0.1,
        codec: MessageCodec | None = None,
        *,
        foxglove: bool = False,
        foxglove_rate_hz: float = 30.0,
        hardness_n: float | None = None,
        tool_spec: ToolSpecLike | None = None,
    ) -> None:
        super().__init__(name, mailbox_capacity=8, overflow=OverflowPolicy.REJECT)
        self.path = Path(path)
        self.topics = frozenset(t.name for t in topics)
        self.flush_interval_s = flush_interval_s
        self.codec = codec or MessageCodec()
        self.writer: RecordingWriter | None = None
        self.scene = (
            SceneStream(foxglove_rate_hz, hardness_n=hardness_n, tool_spec=tool_spec)
            if foxglove
            else None
        )
        self._last_s = 0.0
        self._params_checked_s = -float("inf")
        self._params: dict[str, Any] = {}
        self._queue: Subscription[tuple[names.Topic[Any], float, Any]] = Subscription(
            "/*", QoS(depth), notify=self._on_sub_ready
        )
        self._queue.handler = self._write
        self._queue.owner = name
        self._remove_tap: Any = None
        #: A write failed: the file holds its complete chunks and is closed.
        self.failed = False

    @property
    def dropped_messages(self) -> int:
        """Messages lost because the queue to the file overflowed."""
        return self._queue.dropped

    async def on_start(self) -> None:
        """Open the file (once) and start tapping the bus.

        Raises:
            RecordingError: if the file cannot be created (supervision decides).
        """
        if self.writer is None:
            self.writer = RecordingWriter(
                self.path, self.codec, flush_interval_s=self.flush_interval_s
            )
        if self._remove_tap is None:
            self._remove_tap = self.system.bus.add_tap(self._tap)

    def _tap(self, topic: names.Topic[Any], message: Any) -> None:
        if self.topics and topic.name not in self.topics:
            return
        before = self._queue.dropped
        self._queue._push((topic, self.system.clock.now_s(), message))
        if self._queue.dropped != before and self._queue.dropped % 1000 == 1:
            logger.error("%s: recording queue full, %d messages dropped", self.name, before + 1)

    def _write(self, item: tuple[names.Topic[Any], float, Any]) -> None:
        """Write one message; a disk that fails ends the recording (``OutputError``:
        the file keeps its complete chunks) and the failure stops the run."""
        if self.writer is None or self.failed:
            return
        topic, t_s, message = item
        try:
            self.writer.write(topic, message, t_s)
            self._last_s = t_s
            if t_s >= self._params_checked_s + self.flush_interval_s:
                self._record_parameters(t_s)
            if self.scene is not None:
                self._write_scene(self.scene.take(message, t_s))
        except OutputError:
            self.failed = True
            raise

    def _record_parameters(self, t_s: float) -> None:
        """Write the parameters' values when they changed (checked every flush interval)."""
        self._params_checked_s = t_s
        values = {p.name: p.value for p in self.system.params.items()}
        if values != self._params and self.writer is not None:
            self.writer.write_parameters(t_s, values)
            self._params = values

    def _write_scene(self, frame: list[FoxgloveMessage]) -> None:
        writer = self.writer
        if writer is None:
            return
        for msg in frame:
            schema = schema_of(msg.schema_name)
            writer.write_encoded(
                msg.topic,
                schema.name,
                schema.encoding,
                bytes(schema.data),
                FOXGLOVE_ENCODING,
                msg.payload,
                msg.log_time_ns,
            )

    async def on_stop(self) -> None:
        """Write what is still queued (and the scene's last frame) and close the file."""
        if self._remove_tap is not None:
            self._remove_tap()
            self._remove_tap = None
        if self.failed:
            return  # the file was cut back to its complete chunks already
        for item in self._queue.drain():
            self._write(item)
        if self.scene is not None:
            self._write_scene(self.scene.flush(self._last_s))
        if self.writer is not None:
            self._record_parameters(self._last_s)
            self.writer.close()
            logger.info(
                "%s: wrote %s (%d messages, %d dropped)",
                self.name,
                self.path,
                self.writer.messages_written,
                self._queue.dropped,
            )
