"""Recording topics to MCAP (JSON messages, a JSON schema per message type) and reading back.

Recordings are plain MCAP files (profile ``""``, message encoding ``json``,
schema encoding ``jsonschema``) so Foxglove and the ``mcap`` CLI open them.
Each topic is one channel; the schema is named after the message class,
which is how a reader knows what to rebuild. Reading parses data only.
Channels of another encoding (the Foxglove scene the recorder may write
beside, ``protobuf``) are counted and listed, never decoded. The system's
parameters, whenever they change, are MCAP metadata records named
:data:`PARAMETERS_METADATA` (``t_s`` and each parameter's JSON value).

Crash safety: the writer closes a chunk at least every ``flush_interval_s``
(and whenever it grows past ``chunk_size``), so a crash loses at most the
last interval. A recording is written in place, not to a temporary file:
that is what lets a crash leave a readable prefix. :class:`RecordingReader`
reads a file cut short up to its last complete chunk and says so.
"""

from __future__ import annotations

import contextlib
import json
import logging
import math
import os
import struct
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO, TypeVar

from mcap.exceptions import McapError
from mcap.records import Channel, Chunk, Footer, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.writer import CompressionType, Writer

from visurf._load import RECORDING, check_file
from visurf.errors import OutputError, RecordingError
from visurf.names import Topic, as_topic
from visurf.recording._codec import MessageCodec

logger = logging.getLogger(__name__)

M = TypeVar("M")

MESSAGE_ENCODING = "json"
SCHEMA_ENCODING = "jsonschema"
PROFILE = ""
#: Name of the metadata records that hold the parameters' values.
PARAMETERS_METADATA = "visurf.parameters"
_NS = 1_000_000_000


def _compression() -> CompressionType:
    try:
        import zstandard  # noqa: F401
    except ImportError:  # pragma: no cover - mcap normally brings it
        return CompressionType.NONE
    return CompressionType.ZSTD


class RecordingWriter:
    """Writes messages of known types to an MCAP file.

    Args:
        path: the file to write (created or truncated).
        codec: message codec (default: every :mod:`visurf.messages` class).
        chunk_size: bytes per chunk before it is closed.
        flush_interval_s: close the open chunk when its first message is this
            much older (log time) than the newest one, so a crash loses little.

    Raises:
        RecordingError: if the file cannot be created.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        codec: MessageCodec | None = None,
        chunk_size: int = 256 * 1024,
        flush_interval_s: float = 0.1,
    ) -> None:
        self.path = Path(path)
        self.codec = codec or MessageCodec()
        self.flush_interval_s = flush_interval_s
        self.messages_written = 0
        self.skipped = 0
        try:
            self._fh: BinaryIO | None = open(self.path, "wb")  # noqa: SIM115 - closed in close()
        except OSError as err:
            raise RecordingError(f"cannot create recording {self.path}: {err}") from err
        self._writer = Writer(self._fh, chunk_size=chunk_size, compression=_compression())
        self._guarded(lambda: self._writer.start(profile=PROFILE, library="visurf"))
        #: Bytes of the file up to its last complete chunk: what stays if a write fails.
        self.complete_bytes = self._pushed()
        self._schemas: dict[type, int] = {}
        self._channels: dict[str, int] = {}
        self._chunk_start_ns: int | None = None
        self._unknown_topics: set[str] = set()
        self._foreign_schemas: dict[tuple[str, str], int] = {}
        self._foreign_channels: dict[str, tuple[int, str]] = {}

    def _channel(self, topic: str, cls: type) -> int:
        cid = self._channels.get(topic)
        if cid is not None:
            return cid
        sid = self._schemas.get(cls)
        if sid is None:
            schema = json.dumps(self.codec.schema(cls)).encode()
            sid = self._writer.register_schema(cls.__name__, SCHEMA_ENCODING, schema)
            self._schemas[cls] = sid
        cid = self._writer.register_channel(topic, MESSAGE_ENCODING, sid)
        self._channels[topic] = cid
        return cid

    def write_encoded(
        self,
        topic: str,
        schema_name: str,
        schema_encoding: str,
        schema_data: bytes,
        message_encoding: str,
        data: bytes,
        log_time_ns: int,
    ) -> None:
        """Append an already-encoded message of another schema family (e.g. Foxglove's protobuf).

        Raises:
            RecordingError: if the recording is closed, or ``topic`` is a channel
                of another schema or encoding already.
        """
        if self._fh is None:
            raise RecordingError(f"recording {self.path} is closed")
        key = (schema_name, schema_encoding)
        known = self._foreign_schemas.get(key)
        if topic in self._channels and self._foreign_channels.get(topic) != (
            known,
            message_encoding,
        ):
            raise RecordingError(
                f"recording {self.path}: topic {topic!r} already carries another schema"
            )
        t_ns = max(0, int(log_time_ns))

        def add() -> None:
            sid = self._foreign_schemas.get(key)
            if sid is None:
                sid = self._writer.register_schema(schema_name, schema_encoding, schema_data)
                self._foreign_schemas[key] = sid
            cid = self._channels.get(topic)
            if cid is None:
                cid = self._writer.register_channel(topic, message_encoding, sid)
                self._channels[topic] = cid
                self._foreign_channels[topic] = (sid, message_encoding)
            self._writer.add_message(
                cid, log_time=t_ns, data=data, publish_time=t_ns, sequence=self.messages_written
            )

        self._guarded(add)
        self.messages_written += 1

    def write_parameters(self, t_s: float, values: dict[str, Any]) -> None:
        """Record the parameters' values as of ``t_s`` (a metadata record; values as JSON).

        Raises:
            RecordingError: if the recording is closed.
        """
        if self._fh is None:
            raise RecordingError(f"recording {self.path} is closed")
        data = {"t_s": repr(float(t_s))}
        data.update({name: json.dumps(value) for name, value in values.items()})
        self._guarded(lambda: self._writer.add_metadata(PARAMETERS_METADATA, data))
        self._chunk_start_ns = None

    def write(self, topic: Topic[M], message: M, log_time_s: float) -> None:
        """Append ``message`` published on ``topic`` at ``log_time_s``.

        A message JSON cannot carry (e.g. a NaN), or of a class the codec does
        not know, is skipped, logged and counted in ``skipped``, rather than
        ending the recording.

        Raises:
            RecordingError: if the recording is closed.
            TypeError: if ``topic`` is not a :class:`~visurf.names.Topic` or
                ``message`` not of its class.
        """
        if self._fh is None:
            raise RecordingError(f"recording {self.path} is closed")
        as_topic(topic).check(message)
        name = topic.name
        if not self.codec.knows(type(message)):
            # a reader could not rebuild it: say so once per topic instead of writing it
            self.skipped += 1
            if name not in self._unknown_topics:
                self._unknown_topics.add(name)
                logger.warning(
                    "recording %s: topic %s carries %s, not a visurf.messages type; not recorded",
                    self.path,
                    name,
                    type(message).__name__,
                )
            return
        try:
            data = self.codec.encode(message)
        except RecordingError as err:
            self.skipped += 1
            logger.warning("recording %s: skipped a message on %s: %s", self.path, name, err)
            return
        t_ns = max(0, round(log_time_s * _NS))

        def add() -> None:
            cid = self._channel(name, type(message))
            self._writer.add_message(
                cid, log_time=t_ns, data=data, publish_time=t_ns, sequence=self.messages_written
            )

        self._guarded(add)
        self.messages_written += 1
        if self._chunk_start_ns is None:
            self._chunk_start_ns = t_ns
        elif t_ns - self._chunk_start_ns >= self.flush_interval_s * _NS:
            self.flush()

    def flush(self) -> None:
        """Close the open chunk and push it to the OS (what a crash would keep).

        Raises:
            OutputError: the disk refused it (see :meth:`_guarded`).
        """
        if self._fh is not None:
            self._guarded(self._writer.flush)
            self.complete_bytes = self._pushed()
            self._chunk_start_ns = None

    def close(self) -> None:
        """Write the summary and footer and close the file. Idempotent.

        Raises:
            OutputError: the disk refused the summary (the chunks stay readable).
        """
        if self._fh is None:
            return
        self._guarded(self._writer.finish)
        self._pushed()
        self._fh.close()
        self._fh = None
        logger.info("recording %s closed: %d messages", self.path, self.messages_written)

    def _pushed(self) -> int:
        """Push Python's buffer to the OS (so a full disk says so now); the file's size."""
        fh = self._fh
        if fh is None:
            return self.complete_bytes
        self._guarded(fh.flush)
        return fh.tell()

    def _guarded(self, write: Callable[[], None]) -> None:
        """Run a write; if the OS refuses it (disk full, I/O error), cut the file back to
        its last complete chunk, which readers can read, close it and raise.

        Raises:
            OutputError: naming the file, the reason and what was kept.
        """
        try:
            write()
        except OSError as err:
            fh, self._fh = self._fh, None
            kept = getattr(self, "complete_bytes", 0)
            if fh is not None:
                with contextlib.suppress(OSError):
                    fh.truncate(kept)  # frees the space of the torn chunk
                with contextlib.suppress(OSError):
                    fh.close()
            raise OutputError(
                f"recording {self.path}: {err.strerror or err} after {self.messages_written} "
                f"messages; the file keeps its complete chunks ({kept} bytes), readable up to "
                "there"
            ) from err

    def __enter__(self) -> RecordingWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


@dataclass(frozen=True, slots=True)
class RecordedMessage:
    """One message read back from a recording.

    Attributes:
        topic: the topic it was published on.
        log_time_s: when it was recorded, seconds on the recording system's clock.
        message: the decoded message.
    """

    topic: str
    log_time_s: float
    message: Any

    @property
    def channel(self) -> Topic[Any]:
        """The typed topic: the recorded name with the class of its message."""
        return Topic(self.topic, type(self.message))


@dataclass(frozen=True, slots=True)
class ParameterValues:
    """The parameters' values from some time on.

    Attributes:
        t_s: since when, seconds on the recording system's clock.
        values: each parameter's value, by name.
    """

    t_s: float
    values: dict[str, Any]


@dataclass(slots=True)
class TopicSummary:
    """Per-topic figures of a recording."""

    topic: str
    type_name: str
    count: int = 0
    first_s: float = 0.0
    last_s: float = 0.0
    encoding: str = MESSAGE_ENCODING

    def add(self, t_s: float) -> None:
        """Count one more message at ``t_s``."""
        if self.count == 0:
            self.first_s = t_s
        self.count += 1
        self.last_s = t_s

    @property
    def rate_hz(self) -> float:
        """Average rate, hertz (0 for fewer than two messages)."""
        span = self.last_s - self.first_s
        return (self.count - 1) / span if self.count > 1 and span > 0 else 0.0


@dataclass(slots=True)
class RecordingInfo:
    """What :func:`recording_info` reports."""

    path: str
    topics: list[TopicSummary] = field(default_factory=list)
    messages: int = 0
    duration_s: float = 0.0
    truncated: bool = False
    note: str = ""


class RecordingReader:
    """Reads a recording message by message, in file order.

    Iterate it to get :class:`RecordedMessage` items. A file cut short (no
    footer, a torn chunk) yields everything up to its last complete chunk;
    afterwards ``truncated`` is True and ``note`` says what was lost.
    Messages of channels in another encoding than ViSurf's JSON (Foxglove's
    protobuf scene) are not yielded: ``other_topics`` counts them.

    Args:
        path: the MCAP file.
        codec: message codec (default: every :mod:`visurf.messages` class).

    Raises:
        RecordingError: (when iterating) if the file is not an MCAP recording
            at all, or a message does not decode.
    """

    def __init__(self, path: str | os.PathLike[str], codec: MessageCodec | None = None) -> None:
        # a regular file within the cap (a FIFO or /dev/zero would be read forever)
        self.path = check_file(path, RECORDING, RecordingError)
        self.codec = codec or MessageCodec()
        self.truncated = False
        self.note = ""
        self.complete_chunks = 0
        self.other_topics: dict[str, TopicSummary] = {}
        self.parameters: list[ParameterValues] = []
        if not self.path.is_file():
            raise RecordingError(f"no recording at {self.path}")

    def __iter__(self) -> Iterator[RecordedMessage]:
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        count = 0
        header_seen = False
        with open(self.path, "rb") as fh:
            reader = StreamReader(fh, emit_chunks=True, validate_crcs=True)
            records = reader.records
            while True:
                try:
                    record = next(records)
                    inner = (
                        breakup_chunk(record, validate_crc=True)
                        if isinstance(record, Chunk)
                        else [record]
                    )
                except StopIteration:
                    break
                except (McapError, struct.error, ValueError, EOFError, OSError) as err:
                    if not header_seen:
                        raise RecordingError(
                            f"{self.path} is not a readable MCAP recording: {err or type(err).__name__}"
                        ) from err
                    self._truncated(count, err)
                    return
                except Exception as err:  # zstandard errors have no common base
                    if not header_seen:
                        raise RecordingError(
                            f"{self.path} is not a readable MCAP recording: {err}"
                        ) from err
                    self._truncated(count, err)
                    return
                if isinstance(record, Header):
                    header_seen = True
                elif isinstance(record, Metadata) and record.name == PARAMETERS_METADATA:
                    self._parameters(record)
                if isinstance(record, Chunk):
                    self.complete_chunks += 1
                for rec in inner:
                    if isinstance(rec, Schema):
                        schemas[rec.id] = rec
                    elif isinstance(rec, Channel):
                        channels[rec.id] = rec
                    elif isinstance(rec, Message):
                        if self._other(rec, schemas, channels):
                            continue
                        yield self._decode(rec, schemas, channels)
                        count += 1
                if isinstance(record, Footer):
                    return
        self._truncated(count, EOFError("no footer"))

    def _truncated(self, count: int, err: BaseException) -> None:
        self.truncated = True
        self.note = (
            f"recording {self.path} is truncated (it was not closed, e.g. after a crash): "
            f"read {count} messages in {self.complete_chunks} complete chunks; anything "
            f"after the last complete chunk is lost ({type(err).__name__}: {err})"
        )
        logger.warning("%s", self.note)

    def _parameters(self, record: Metadata) -> None:
        data = dict(record.metadata)
        try:
            t_s = float(data.pop("t_s"))
            values = {name: json.loads(text) for name, text in data.items()}
        except (KeyError, ValueError) as err:
            logger.warning("%s: a malformed parameters record was skipped: %s", self.path, err)
            return
        if math.isfinite(t_s):
            self.parameters.append(ParameterValues(t_s, values))

    def _other(
        self, rec: Message, schemas: dict[int, Schema], channels: dict[int, Channel]
    ) -> bool:
        """Count ``rec`` if its channel is of another encoding; whether it was."""
        channel = channels.get(rec.channel_id)
        if channel is None or channel.message_encoding == MESSAGE_ENCODING:
            return False
        summary = self.other_topics.get(channel.topic)
        if summary is None:
            schema = schemas.get(channel.schema_id)
            summary = self.other_topics[channel.topic] = TopicSummary(
                channel.topic,
                schema.name if schema is not None else "?",
                encoding=channel.message_encoding,
            )
        summary.add(rec.log_time / _NS)
        return True

    def _decode(
        self, rec: Message, schemas: dict[int, Schema], channels: dict[int, Channel]
    ) -> RecordedMessage:
        channel = channels.get(rec.channel_id)
        if channel is None:
            raise RecordingError(f"{self.path}: message on unknown channel {rec.channel_id}")
        schema = schemas.get(channel.schema_id)
        if schema is None:
            raise RecordingError(f"{self.path}: topic {channel.topic!r} has no schema")
        message = self.codec.decode(schema.name, rec.data)
        return RecordedMessage(channel.topic, rec.log_time / _NS, message)


def read_recording(
    path: str | os.PathLike[str], codec: MessageCodec | None = None
) -> tuple[list[RecordedMessage], RecordingReader]:
    """Read a whole recording; returns the messages and the reader (for ``truncated``/``note``)."""
    reader = RecordingReader(path, codec)
    return list(reader), reader


def recording_info(
    path: str | os.PathLike[str], codec: MessageCodec | None = None
) -> RecordingInfo:
    """Summarise a recording: topics, types, counts, rates, duration, truncation."""
    reader = RecordingReader(path, codec)
    info = RecordingInfo(path=str(path))
    by_topic: dict[str, TopicSummary] = {}
    first = last = None
    for item in reader:
        s = by_topic.get(item.topic)
        if s is None:
            s = by_topic[item.topic] = TopicSummary(item.topic, type(item.message).__name__)
        s.add(item.log_time_s)
        info.messages += 1
        first = item.log_time_s if first is None else min(first, item.log_time_s)
        last = item.log_time_s if last is None else max(last, item.log_time_s)
    for other in reader.other_topics.values():
        by_topic[other.topic] = other
        info.messages += other.count
        first = other.first_s if first is None else min(first, other.first_s)
        last = other.last_s if last is None else max(last, other.last_s)
    info.topics = [by_topic[k] for k in sorted(by_topic)]
    info.duration_s = (last - first) if first is not None and last is not None else 0.0
    info.truncated = reader.truncated
    info.note = reader.note
    return info


def format_recording_info(info: RecordingInfo) -> str:
    """Render :class:`RecordingInfo` as a table, like ``ros2 bag info``."""
    lines = [
        f"recording: {info.path}",
        f"messages:  {info.messages}",
        f"duration:  {info.duration_s:.6g} s",
    ]
    if info.truncated:
        lines.append(f"WARNING:   {info.note}")
    lines.append(f"{'topic':<36} {'type':<26} {'count':>8} {'rate_hz':>10}  encoding")
    for t in info.topics:
        lines.append(
            f"{t.topic:<36} {t.type_name:<26} {t.count:>8} {t.rate_hz:>10.4g}  {t.encoding}"
        )
    return "\n".join(lines)
