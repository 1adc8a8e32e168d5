"""Introspection: nodes, topics, rates and queue depths, like ``ros2 node list`` / ``topic hz``."""

from __future__ import annotations

from dataclasses import dataclass

from visurf.actors._system import ActorSystem


@dataclass(frozen=True, slots=True)
class SubscriberInfo:
    """One subscription of a topic.

    Attributes:
        owner: the subscribing node ("" for a non-actor subscriber).
        depth: the QoS depth (1 = latest value wins).
        pending: messages waiting now.
        dropped: messages discarded because the queue was full.
    """

    owner: str
    depth: int
    pending: int
    dropped: int


@dataclass(frozen=True, slots=True)
class TopicInfo:
    """One topic: name, type, traffic and subscribers."""

    name: str
    type_name: str
    published: int
    rate_hz: float
    subscribers: tuple[SubscriberInfo, ...]


@dataclass(frozen=True, slots=True)
class NodeInfo:
    """One actor: lifecycle, mailbox and counters."""

    name: str
    kind: str
    state: str
    mailbox_depth: int
    mailbox_capacity: int
    overflow: str
    processed: int
    restarts: int
    dropped: int
    rejected: int


@dataclass(frozen=True, slots=True)
class SystemInfo:
    """A snapshot of a running system."""

    time_s: float
    nodes: tuple[NodeInfo, ...]
    topics: tuple[TopicInfo, ...]
    services: tuple[str, ...]
    params: tuple[tuple[str, object], ...]
    failures: int


def introspect(system: ActorSystem) -> SystemInfo:
    """Take a snapshot of ``system``'s nodes, topics, services and parameters."""
    nodes = tuple(
        NodeInfo(
            name=a.name,
            kind=type(a).__name__,
            state=a.state.value,
            mailbox_depth=a.mailbox_depth,
            mailbox_capacity=a.mailbox_capacity,
            overflow=a.overflow.value,
            processed=a.processed,
            restarts=a.restarts,
            dropped=a.dropped,
            rejected=a.rejected,
        )
        for a in system.actors()
    )
    topics = tuple(
        TopicInfo(
            name=t.name,
            type_name=t.msg_type.__name__,
            published=t.published,
            rate_hz=t.rate_hz(),
            subscribers=tuple(
                SubscriberInfo(s.owner, s.qos.depth, s.pending(), s.dropped)
                for s in t.subscriptions
            ),
        )
        for t in system.bus.topics()
    )
    return SystemInfo(
        time_s=system.clock.now_s(),
        nodes=nodes,
        topics=topics,
        services=tuple(system.services.names()),
        params=tuple((p.name, p.value) for p in system.params.items()),
        failures=len(system.failures),
    )


def format_info(info: SystemInfo) -> str:
    """Render a :class:`SystemInfo` as text tables."""
    lines = [f"time: {info.time_s:.6g} s   failures: {info.failures}", "", "nodes:"]
    lines.append(
        f"  {'name':<20} {'kind':<20} {'state':<9} {'mailbox':>9} {'policy':<12} "
        f"{'processed':>9} {'restarts':>8} {'dropped':>7}"
    )
    for n in info.nodes:
        lines.append(
            f"  {n.name:<20} {n.kind:<20} {n.state:<9} "
            f"{f'{n.mailbox_depth}/{n.mailbox_capacity}':>9} {n.overflow:<12} "
            f"{n.processed:>9} {n.restarts:>8} {n.dropped:>7}"
        )
    lines += ["", "topics:"]
    lines.append(f"  {'name':<32} {'type':<16} {'published':>9} {'rate_hz':>9}  subscribers")
    for t in info.topics:
        subs = ", ".join(
            f"{s.owner or '?'}(depth {s.depth}, pending {s.pending}, dropped {s.dropped})"
            for s in t.subscribers
        )
        lines.append(
            f"  {t.name:<32} {t.type_name:<16} {t.published:>9} {t.rate_hz:>9.4g}  {subs or '-'}"
        )
    if info.services:
        lines += ["", "services:"] + [f"  {s}" for s in info.services]
    if info.params:
        lines += ["", "parameters:"] + [f"  {k} = {v!r}" for k, v in info.params]
    return "\n".join(lines)
