"""The bridge between one process's actor system and the other processes, over Zenoh.

Inside a process the topic bus stays what it is (a synchronous publish into
bounded queues: nothing is encoded, nothing crosses a thread). The bridge
adds, per process:

* **topics out**: a tap on the bus encodes every message published here (the
  typed MessagePack envelope of :class:`~visurf.recording.MessageCodec`: type
  name, schema version, fields) and puts it on the topic's Zenoh key
  (``visurf/device/pose``), with the type's :mod:`wire QoS <visurf.transport._qos>`;
  latched types through a publisher that caches the newest sample for late
  subscribers;
* **topics in**: a topic that something here subscribes to (or every topic,
  ``import_all``: a recorder, ``visurf topic echo``) is subscribed on Zenoh.
  Zenoh calls back on its own threads: the callback only copies the bytes into
  the topic's bounded inbox (latest value wins for state streams) and wakes
  the event loop with ``call_soon_threadsafe``; decoding and publishing on the
  local bus happen on the loop, never on a Zenoh thread nor on a device's
  cycle thread. A message of the wrong type or schema version is refused
  (:class:`~visurf.errors.WireError`, logged and counted in :attr:`Bridge.refused`);
* **liveliness**: a token per process and per node
  (``visurf/@node/<process>/<node>``); the tokens of other processes coming
  and going are published here as :class:`~visurf.messages.NodeStatus` on
  ``/system/nodes``, so a node learns at once that a peer is gone;
* **services**: each service served here answers Zenoh queries on
  ``visurf/@srv/<name>``; a service served elsewhere is called through the
  bus's services with a timeout (:meth:`Bridge.call`);
* **parameters**: ``visurf/@param/<name>`` gets or sets a parameter of any
  process that declared it (:meth:`Bridge.get_param`, :meth:`Bridge.set_param`);
* **introspection**: ``visurf/@info/<process>`` answers with the process's
  nodes, topics and rates (``visurf node list``, ``visurf topic list``).

Nothing is ever unpickled: every payload is decoded by msgspec into its
declared type or refused.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import msgspec

from visurf import names
from visurf.actors import ActorSystem, introspect
from visurf.errors import ActorError, AskTimeoutError, WireError
from visurf.messages import NodeStatus
from visurf.recording import MessageCodec
from visurf.transport._qos import LOCAL_ONLY, WireQoS, wire_qos
from visurf.transport._session import KEY_ROOT, key_topic, topic_key

logger = logging.getLogger(__name__)

NODE_PREFIX = f"{KEY_ROOT}/@node"
SERVICE_PREFIX = f"{KEY_ROOT}/@srv"
PARAM_PREFIX = f"{KEY_ROOT}/@param"
INFO_PREFIX = f"{KEY_ROOT}/@info"
#: How often the bridge looks for new nodes and services to announce, s.
SYNC_PERIOD_S = 0.2
#: Refusals of one topic logged at most this often, s.
REFUSAL_LOG_PERIOD_S = 5.0


@dataclass(slots=True)
class _Inbox:
    """One imported topic's samples waiting for the event loop (filled on Zenoh threads)."""

    topic: names.Topic[Any]
    qos: WireQoS
    pending: deque[bytes] = field(default_factory=deque)
    scheduled: bool = False
    received: int = 0
    delivered: int = 0  # published on the local bus
    dropped: int = 0
    refused: int = 0
    last_log_s: float = -1e9


class Bridge:
    """Connects ``system``'s bus, services and parameters to the other processes.

    Args:
        system: the running actor system of this process.
        session: an open Zenoh session (see :func:`~visurf.transport.open_session`).
        process: this process's name in the launch.
        codec: the wire codec (default: every message type).
        import_all: bring in every topic of the other processes, not only
            those subscribed to here.

    Attributes:
        refused: messages refused on the way in (wrong type, version or fields).
        peers: nodes of other processes alive now, ``(process, node)``.
    """

    def __init__(
        self,
        system: ActorSystem,
        session: Any,
        process: str,
        *,
        codec: MessageCodec | None = None,
        import_all: bool = False,
    ) -> None:
        self.system = system
        self.session = session
        self.process = process
        self.codec = codec or MessageCodec()
        self.import_all = import_all
        self.refused = 0
        self.peers: set[tuple[str, str]] = set()
        self._loop: asyncio.AbstractEventLoop | None = None
        self._lock = threading.Lock()
        self._publishers: dict[str, Any] = {}
        self._inboxes: dict[str, _Inbox] = {}
        self._subscribers: list[Any] = []
        self._tokens: dict[str, Any] = {}
        self._queryables: dict[str, Any] = {}
        self._importing = False
        self._removers: list[Callable[[], None]] = []
        self._closed = False

    # -- lifecycle ------------------------------------------------------------------

    def start(self) -> None:
        """Start bridging (in the event loop's thread, the system running)."""
        import zenoh

        self._loop = asyncio.get_running_loop()
        bus = self.system.bus
        self._removers.append(bus.add_tap(self._export))
        self._removers.append(bus.add_subscribe_hook(self._import))
        self.system.services.set_remote(self.call)
        if self.import_all:
            self._subscribers.append(
                self.session.declare_subscriber(
                    f"{KEY_ROOT}/**", self._on_any, allowed_origin=zenoh.Locality.REMOTE
                )
            )
        self._tokens[""] = self.session.liveliness().declare_token(
            f"{NODE_PREFIX}/{self.process}/@process"
        )
        self._subscribers.append(
            self.session.liveliness().declare_subscriber(
                f"{NODE_PREFIX}/**", self._on_liveliness, history=True
            )
        )
        self._queryables["@info"] = self.session.declare_queryable(
            f"{INFO_PREFIX}/{self.process}", self._on_info_query
        )
        self._queryables["@param"] = self.session.declare_queryable(
            f"{PARAM_PREFIX}/**", self._on_param_query
        )
        self.sync()
        self.system.add_task(self._sync_forever(), name=f"bridge:{self.process}", daemon=True)

    def close(self) -> None:
        """Stop bridging and undeclare everything (idempotent). The session stays open."""
        if self._closed:
            return
        self._closed = True
        for remove in self._removers:
            remove()
        self._removers.clear()
        self.system.services.set_remote(None)
        for entity in [
            *self._tokens.values(),
            *self._queryables.values(),
            *self._subscribers,
            *self._publishers.values(),
        ]:
            try:
                entity.undeclare()
            except Exception as err:  # a closed session: nothing left to undeclare
                logger.debug("bridge %s: undeclare: %s", self.process, err)
        self._tokens.clear()
        self._queryables.clear()
        self._subscribers.clear()
        self._publishers.clear()

    async def _sync_forever(self) -> None:
        while not self._closed:
            await asyncio.sleep(SYNC_PERIOD_S)
            self.sync()

    def sync(self) -> None:
        """Announce the nodes and services that appeared here, withdraw those gone."""
        if self._closed:
            return
        liveliness = self.session.liveliness()
        actors = {a.name for a in self.system.actors() if a.alive}
        for name in actors - self._tokens.keys():
            self._tokens[name] = liveliness.declare_token(f"{NODE_PREFIX}/{self.process}/{name}")
        for name in [n for n in self._tokens if n and n not in actors]:
            self._tokens.pop(name).undeclare()
        served = {f"{SERVICE_PREFIX}{s}" for s in self.system.services.names()}
        for key in served - self._queryables.keys():
            self._queryables[key] = self.session.declare_queryable(
                key, lambda q, key=key: self._on_service_query(key, q)
            )
        for key in [k for k in self._queryables if k.startswith(SERVICE_PREFIX)]:
            if key not in served:
                self._queryables.pop(key).undeclare()

    # -- topics out ---------------------------------------------------------------------

    def _publisher(self, topic: names.Topic[Any]) -> Any:
        import zenoh
        from zenoh import ext

        qos = wire_qos(topic.msg_type)
        key = topic_key(topic.name)
        options: dict[str, Any] = {
            "congestion_control": zenoh.CongestionControl.BLOCK
            if qos.block
            else zenoh.CongestionControl.DROP,
            "priority": zenoh.Priority.REAL_TIME if qos.realtime else zenoh.Priority.DATA,
            "express": qos.realtime,
            "reliability": zenoh.Reliability.RELIABLE
            if qos.reliable
            else zenoh.Reliability.BEST_EFFORT,
            "allowed_destination": zenoh.Locality.REMOTE,
        }
        if qos.latched:
            return ext.declare_advanced_publisher(
                self.session,
                key,
                cache=ext.CacheConfig(1),
                publisher_detection=True,
                **options,
            )
        return self.session.declare_publisher(key, **options)

    def _export(self, topic: names.Topic[Any], message: Any) -> None:
        if self._importing or self._closed or topic.msg_type in LOCAL_ONLY:
            return
        pub = self._publishers.get(topic.name)
        if pub is None:
            pub = self._publishers[topic.name] = self._publisher(topic)
        try:
            data = self.codec.encode_wire(message)
        except WireError as err:
            logger.error("bridge %s: not sent on %s: %s", self.process, topic.name, err)
            return
        try:
            pub.put(data)
        except Exception as err:  # the session closed under us: this process is ending
            logger.debug("bridge %s: put on %s: %s", self.process, topic.name, err)

    # -- topics in --------------------------------------------------------------------

    def _import(self, topic: names.Topic[Any]) -> None:
        import zenoh
        from zenoh import ext

        if self._closed or topic.msg_type in LOCAL_ONLY:
            return
        qos = wire_qos(topic.msg_type)
        with self._lock:
            if topic.name in self._inboxes:
                return
            inbox = self._inboxes[topic.name] = _Inbox(topic, qos)
        if self.import_all:
            return  # the catch-all subscriber fills it
        key = topic_key(topic.name)
        callback = lambda sample: self._arrived(inbox, sample)  # noqa: E731
        if qos.latched:
            sub = ext.declare_advanced_subscriber(
                self.session,
                key,
                callback,
                history=ext.HistoryConfig(detect_late_publishers=True, max_samples=1),
                allowed_origin=zenoh.Locality.REMOTE,
            )
        else:
            sub = self.session.declare_subscriber(
                key, callback, allowed_origin=zenoh.Locality.REMOTE
            )
        self._subscribers.append(sub)

    def _on_any(self, sample: Any) -> None:
        """The catch-all subscriber's callback (Zenoh thread)."""
        name = key_topic(str(sample.key_expr))
        if name is None:
            return
        with self._lock:
            inbox = self._inboxes.get(name)
        if inbox is None:
            try:
                topic = names.topic(name)
            except ValueError:
                return  # not a topic this ViSurf knows: nothing to bring in
            if topic.msg_type in LOCAL_ONLY:
                return
            with self._lock:
                inbox = _Inbox(topic, wire_qos(topic.msg_type))
                inbox = self._inboxes.setdefault(name, inbox)
        self._arrived(inbox, sample)

    def _arrived(self, inbox: _Inbox, sample: Any) -> None:
        """A Zenoh thread got a sample: copy it into the inbox, wake the loop once."""
        data = sample.payload.to_bytes()
        with self._lock:
            pending = inbox.pending
            if len(pending) >= inbox.qos.depth:
                pending.popleft()
                inbox.dropped += 1
            pending.append(data)
            inbox.received += 1
            if inbox.scheduled:
                return
            inbox.scheduled = True
        self._call_in_loop(self._deliver, inbox)

    def _call_in_loop(self, fn: Callable[..., Any], *args: Any) -> None:
        loop = self._loop
        if loop is None or self._closed:
            return
        try:
            loop.call_soon_threadsafe(fn, *args)
        except RuntimeError:  # the loop has closed: this process is ending
            self._closed = True

    def _deliver(self, inbox: _Inbox) -> None:
        """On the loop: decode what arrived for one topic and publish it on the local bus."""
        with self._lock:
            items = list(inbox.pending)
            inbox.pending.clear()
            inbox.scheduled = False
        if self._closed:
            return
        topic = inbox.topic
        for data in items:
            try:
                message = self.codec.decode_wire(data, expected=topic.msg_type)
            except WireError as err:
                self._refuse(inbox, err)
                continue
            self._importing = True
            try:
                self.system.bus.publish(topic, message)
                inbox.delivered += 1
            finally:
                self._importing = False

    def _refuse(self, inbox: _Inbox, err: WireError) -> None:
        self.refused += 1
        inbox.refused += 1
        now = time.monotonic()
        if now - inbox.last_log_s >= REFUSAL_LOG_PERIOD_S:
            inbox.last_log_s = now
            logger.error(
                "bridge %s: on %s %s (%d refused so far)",
                self.process,
                inbox.topic.name,
                err,
                inbox.refused,
            )

    def inbox_counts(self) -> dict[str, tuple[int, int, int]]:
        """Per imported topic: (received, dropped by a full inbox, refused)."""
        with self._lock:
            return {n: (i.received, i.dropped, i.refused) for n, i in self._inboxes.items()}

    # -- liveliness ---------------------------------------------------------------------

    def _on_liveliness(self, sample: Any) -> None:
        import zenoh

        parts = str(sample.key_expr).split("/")
        if len(parts) != 4 or parts[2] == self.process:
            return
        alive = sample.kind == zenoh.SampleKind.PUT
        self._call_in_loop(self._node_changed, parts[2], parts[3], alive)

    def _node_changed(self, process: str, node: str, alive: bool) -> None:
        peer = (process, node)
        if alive:
            self.peers.add(peer)
        else:
            self.peers.discard(peer)
        if node == "@process":
            logger.log(
                logging.INFO if alive else logging.WARNING,
                "process %s %s",
                process,
                "joined" if alive else "is gone",
            )
            return
        self.system.bus.publish(
            names.NODES, NodeStatus(self.system.clock.now_s(), process, node, alive)
        )

    def processes(self) -> set[str]:
        """The other processes alive now."""
        return {p for p, n in self.peers if n == "@process"}

    # -- services ---------------------------------------------------------------------

    async def call(self, service: names.Service[Any], request: Any, timeout_s: float) -> Any:
        """Call ``service`` in whichever process serves it, waiting at most ``timeout_s``.

        Raises:
            AskTimeoutError: no answer in time (nobody serves it, or it is busy).
            ActorError: the server refused the request (its error, one line).
            WireError: the answer was not a message this ViSurf reads.
        """
        replies = await self._query(
            f"{SERVICE_PREFIX}{service.name}", self.codec.encode_wire(request), timeout_s
        )
        if not replies:
            raise AskTimeoutError(
                f"service {service.name!r}: no process answered within {timeout_s} s"
            )
        ok, data = replies[0]
        if not ok:
            raise ActorError(f"service {service.name!r} failed: {data.decode(errors='replace')}")
        return self.codec.decode_wire(data)

    async def _query(
        self, selector: str, payload: bytes | None, timeout_s: float
    ) -> list[tuple[bool, bytes]]:
        return await query(self.session, selector, payload, timeout_s)

    def _on_service_query(self, key: str, query: Any) -> None:
        payload = query.payload
        data = None if payload is None else payload.to_bytes()
        self._call_in_loop(self._serve, key, query, data)

    def _serve(self, key: str, query: Any, data: bytes | None) -> None:
        self.system.add_task(self._answer(key, query, data), name=f"bridge:serve:{key}")

    async def _answer(self, key: str, query: Any, data: bytes | None) -> None:
        name = key[len(SERVICE_PREFIX) :]
        try:
            if data is None:
                raise WireError("a service call needs a request")
            request = self.codec.decode_wire(data)
            service = names.Service(name, type(request))
            response = await self.system.services.call(service, request)
            query.reply(key, self.codec.encode_wire(response))
        except Exception as err:  # the caller gets the reason; this process goes on
            query.reply_err(f"{type(err).__name__}: {err}".encode())
        finally:
            query.drop()

    # -- parameters and introspection -----------------------------------------------------

    def _on_param_query(self, query: Any) -> None:
        payload = query.payload
        data = None if payload is None else payload.to_bytes()
        self._call_in_loop(self._answer_param, query, str(query.key_expr), data)

    def _answer_param(self, query: Any, key: str, data: bytes | None) -> None:
        name = key[len(PARAM_PREFIX) :]
        params = self.system.params
        try:
            try:
                params.get(name)
            except KeyError:
                return  # not declared in this process: another answers
            if data is not None:
                params.set(name, msgspec.msgpack.decode(data))
            query.reply(key, msgspec.msgpack.encode(params.get(name)))
        except (TypeError, ValueError, msgspec.DecodeError) as err:
            query.reply_err(f"{type(err).__name__}: {err}".encode())
        finally:
            query.drop()

    async def get_param(self, name: str, timeout_s: float = 1.0) -> Any:
        """The value of parameter ``name`` in the process that declared it.

        Raises:
            KeyError: no process declared it.
        """
        for ok, data in await self._query(f"{PARAM_PREFIX}{name}", None, timeout_s):
            if ok:
                return msgspec.msgpack.decode(data)
        raise KeyError(f"no process declares parameter {name!r}")

    async def set_param(self, name: str, value: Any, timeout_s: float = 1.0) -> Any:
        """Set parameter ``name`` wherever it is declared; returns the value in force.

        Raises:
            KeyError: no process declared it.
            ValueError: a process refused the value (its reason).
        """
        replies = await self._query(
            f"{PARAM_PREFIX}{name}", msgspec.msgpack.encode(value), timeout_s
        )
        for ok, data in replies:
            if not ok:
                raise ValueError(data.decode(errors="replace"))
        if not replies:
            raise KeyError(f"no process declares parameter {name!r}")
        return msgspec.msgpack.decode(replies[0][1])

    def _on_info_query(self, query: Any) -> None:
        self._call_in_loop(self._answer_info, query)

    def _answer_info(self, query: Any) -> None:
        try:
            info = msgspec.to_builtins(introspect(self.system), str_keys=True)
            info["process"] = self.process
            with self._lock:  # what its bus published that came from other processes
                info["imported"] = {n: i.delivered for n, i in self._inboxes.items()}
            # its own key: replies to one key would be merged into one (consolidation)
            query.reply(f"{INFO_PREFIX}/{self.process}", msgspec.json.encode(info))
        finally:
            query.drop()


async def query(
    session: Any, selector: str, payload: bytes | None, timeout_s: float
) -> list[tuple[bool, bytes]]:
    """Every reply to a Zenoh query, as ``(ok, bytes)``, once the query is complete.

    Zenoh calls back on its own threads: the replies are handed to the event
    loop, which waits at most ``timeout_s`` (plus a second for the end of it).
    """
    import zenoh

    loop = asyncio.get_running_loop()
    done: asyncio.Future[None] = loop.create_future()
    replies: list[tuple[bool, bytes]] = []

    def finish() -> None:
        if not done.done():
            done.set_result(None)

    def on_reply(reply: Any) -> None:  # Zenoh thread
        ok = reply.ok
        item = (
            (True, ok.payload.to_bytes())
            if ok is not None
            else (False, reply.err.payload.to_bytes())
        )
        loop.call_soon_threadsafe(replies.append, item)

    def on_done() -> None:  # Zenoh thread: the query is complete
        loop.call_soon_threadsafe(finish)

    session.get(
        selector,
        zenoh.handlers.Callback(on_reply, on_done),
        payload=payload,
        timeout=timeout_s,
        consolidation=zenoh.ConsolidationMode.NONE,  # every process's reply
    )
    with contextlib.suppress(TimeoutError):
        await asyncio.wait_for(done, timeout_s + 1.0)
    await asyncio.sleep(0)  # the replies scheduled before the end
    return replies


async def process_info(session: Any, timeout_s: float = 1.0) -> list[dict[str, Any]]:
    """Every process's introspection on the wire (``visurf node list``, ``topic list``)."""
    replies = await query(session, f"{INFO_PREFIX}/*", None, timeout_s)
    return sorted(
        (msgspec.json.decode(data) for ok, data in replies if ok), key=lambda i: i["process"]
    )
