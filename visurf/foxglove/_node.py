"""The Foxglove view node: the live 3D scene over Foxglove's WebSocket protocol.

It subscribes to the streams a viewer shows (form states, deform requests,
pose, contact, force, device status), keeps the latest of each in a
:class:`~visurf.drawing.ViewModel` and, at most ``rate_hz`` times a second,
encodes what changed (:class:`~visurf.foxglove.SceneEncoder`) and logs it to
its channels of the SDK's server. A viewer that subscribes to a channel late
gets that channel's latest message again at once, so it sees the scene
without waiting for the next change.

The server binds ``127.0.0.1`` unless told otherwise; another address serves
every machine that can reach it, so it is never the default and is logged.
The node belongs in the modeller's process, never the device's: encoding a
surface is CPU work the haptic cycle must not share a GIL with.
"""

from __future__ import annotations

import asyncio
import ipaddress
import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from visurf import names
from visurf.actors import Actor, OverflowPolicy, QoS
from visurf.errors import ConfigError
from visurf.foxglove._scene import FoxgloveMessage, SceneEncoder, schema_of, sdk
from visurf.foxglove._stream import MAX_RATE_HZ, SceneStream
from visurf.typing import ToolSpecLike

logger = logging.getLogger(__name__)

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8765


def parse_endpoint(text: str) -> tuple[str, int]:
    """``HOST:PORT``, ``HOST`` or ``:PORT`` as ``(host, port)`` (defaults 127.0.0.1, 8765).

    Raises:
        ConfigError: for a port that is not a number in 0..65535 (0: any free port).
    """
    host, sep, port_text = text.strip().rpartition(":")
    if not sep:
        host, port_text = port_text, ""
    host = host.strip("[]") or DEFAULT_HOST
    if not port_text:
        return host, DEFAULT_PORT
    try:
        port = int(port_text)
    except ValueError:
        port = -1
    if not 0 <= port <= 65535:
        raise ConfigError(
            f"foxglove endpoint {text!r}: the port must be a number in 0..65535 (0: any free port)"
        )
    return host, port


def is_loopback(host: str) -> bool:
    """Whether ``host`` names this machine only (127.0.0.0/8, ::1, localhost)."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


@dataclass(frozen=True, slots=True)
class _Flush:
    """Time to send the changes held back by the rate limit."""


@dataclass(frozen=True, slots=True)
class _Resend:
    """A viewer subscribed to ``topic``: send its latest message again."""

    topic: str


class FoxgloveViewNode(Actor):
    """Serves the scene live to Foxglove (see the module doc).

    Args:
        name: node name.
        form_ids: the forms to show.
        host: address to serve on (127.0.0.1 unless asked).
        port: TCP port (0: any free one; :attr:`port` tells which).
        rate_hz: most frames a second, <= 30.
        hardness_n: the hardness shown in the HUD, newtons.
        tool_spec: the tool shown before the first deformation names one.

    Raises:
        ValueError: for a rate outside (0, 30] or no form.
        ConfigError: (on start) without the SDK, or when the server cannot bind.
    """

    def __init__(
        self,
        name: str = "foxglove",
        *,
        form_ids: Sequence[str],
        host: str = DEFAULT_HOST,
        port: int = DEFAULT_PORT,
        rate_hz: float = MAX_RATE_HZ,
        hardness_n: float | None = None,
        tool_spec: ToolSpecLike | None = None,
        encoder: Callable[[], SceneEncoder] = SceneEncoder,
    ) -> None:
        super().__init__(name, mailbox_capacity=64, overflow=OverflowPolicy.DROP_OLDEST)
        if isinstance(rate_hz, bool) or not 0.0 < rate_hz <= MAX_RATE_HZ:
            raise ValueError(f"rate_hz must be in (0, {MAX_RATE_HZ:g}], got {rate_hz!r}")
        if not form_ids:
            raise ValueError("a Foxglove view needs at least one form to show")
        self.form_ids = tuple(form_ids)
        self.host = host
        self.requested_port = port
        self.rate_hz = float(rate_hz)
        self.stream: SceneStream | None = None
        self._hardness_n = hardness_n
        self._tool_spec = tool_spec
        self._make_encoder = encoder
        self._server: Any = None
        self._context: Any = None
        self._channels: dict[str, Any] = {}
        self._latest: dict[str, FoxgloveMessage] = {}
        self._flush_due = False
        self._loop: asyncio.AbstractEventLoop | None = None
        self.messages = 0

    # --- lifecycle --------------------------------------------------------------------------
    @property
    def port(self) -> int:
        """The port the server listens on (after start)."""
        return int(self._server.port) if self._server is not None else self.requested_port

    @property
    def url(self) -> str:
        """``ws://host:port`` of the running server."""
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"ws://{host}:{self.port}"

    @property
    def working(self) -> bool:
        """True while a frame held back by the rate limit is still to go out."""
        return self._flush_due

    def serve(self) -> str:
        """Start the server now (before the node is spawned, so a bad address fails at once).

        Returns:
            The server's URL.

        Raises:
            ConfigError: without the SDK, or when the address cannot be bound
                (one line naming it and the reason).
        """
        if self._server is not None:
            return self.url
        foxglove, _ = sdk()
        self.stream = SceneStream(
            self.rate_hz,
            hardness_n=self._hardness_n,
            tool_spec=self._tool_spec,
            encoder=self._make_encoder(),
        )
        self._context = foxglove.Context()
        if not is_loopback(self.host):
            logger.warning(
                "%s: serving Foxglove on %s, reachable from other machines", self.name, self.host
            )
        try:
            self._server = foxglove.start_server(
                name="visurf",
                host=self.host,
                port=self.requested_port,
                context=self._context,
                server_listener=self,
            )
        except Exception as err:  # the SDK raises RuntimeError and friends
            raise ConfigError(
                f"cannot serve Foxglove on {self.host}:{self.requested_port}: {err}"
            ) from err
        logger.info("%s: Foxglove view at %s", self.name, self.url)
        return self.url

    async def on_start(self) -> None:
        """Start the server (unless :meth:`serve` did) and subscribe.

        If the server cannot start this raises ConfigError, which supervision handles.
        """
        self._loop = asyncio.get_running_loop()
        self.serve()
        latest = QoS.latest(last_on_subscribe=True)
        for fid in self.form_ids:
            self.subscribe(names.form_state(fid), self._take, latest)
            self.subscribe(names.form_deform_requests(fid), self._take, QoS.keep_last(4))
        self.subscribe(names.POSE, self._take, QoS.latest())
        self.subscribe(names.CONTACT, self._take, QoS.latest())
        self.subscribe(names.FORCE, self._take, QoS.latest())
        self.subscribe(names.STATUS, self._take, QoS.latest())

    async def on_stop(self) -> None:
        """Stop the server (viewers see it close)."""
        if self._server is not None:
            self._server.stop()
            self._server = None
        for channel in self._channels.values():
            channel.close()
        self._channels.clear()

    # --- the SDK's listener (its own threads) ----------------------------------------------
    def on_subscribe(self, client: Any, channel: Any) -> None:
        """A viewer subscribed: resend that channel's latest message (on the loop's thread)."""
        loop = self._loop
        if loop is not None and not loop.is_closed():
            loop.call_soon_threadsafe(self.tell_nowait, _Resend(str(channel.topic)))

    # --- messages ---------------------------------------------------------------------------
    def _take(self, msg: Any) -> None:
        stream = self.stream
        if stream is None:
            return
        self._log_all(stream.take(msg, self.clock.now_s()))
        if stream.pending and not self._flush_due:
            self._flush_due = True
            delay = stream.due_s - self.clock.now_s()
            self.system.add_task(self._flush_at(delay), f"{self.name}:flush", daemon=True)

    async def _flush_at(self, delay_s: float) -> None:
        await self.clock.sleep(delay_s)
        if self.alive:
            self.tell_nowait(_Flush())

    async def receive(self, message: Any) -> Any:
        """Handle the rate limit's flush and a late viewer's resend."""
        if isinstance(message, _Flush):
            self._flush_due = False
            if self.stream is not None:
                self._log_all(self.stream.flush(self.clock.now_s()))
        elif isinstance(message, _Resend):
            latest = self._latest.get(message.topic)
            if latest is not None:
                self._log(latest)
        else:
            raise TypeError(f"{self.name} takes no {type(message).__name__} messages")

    def _log_all(self, out: list[FoxgloveMessage]) -> None:
        for msg in out:
            self._latest[msg.topic] = msg
            self._log(msg)

    def _log(self, msg: FoxgloveMessage) -> None:
        channel = self._channels.get(msg.topic)
        if channel is None:
            foxglove, _ = sdk()
            channel = foxglove.Channel(
                msg.topic,
                schema=schema_of(msg.schema_name),
                message_encoding="protobuf",
                context=self._context,
            )
            self._channels[msg.topic] = channel
        channel.log(msg.payload, log_time=msg.log_time_ns)
        self.messages += 1
