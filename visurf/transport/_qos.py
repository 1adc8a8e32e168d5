"""How each message type travels between processes (its wire QoS).

State streams (the device's pose, twist, wrench and force, a tool's contact
and contact proxy) go best effort and express, latest value wins: a late
sample is worth less than the next one, and a slow link must never make the
device wait (congestion drops). Form states are reliable and latched: a
subscriber that joins late gets the newest one at once (the publisher keeps
it in a one-sample cache). Deform requests and their answers are reliable
and kept in order, up to a bounded depth. The device's status and the
processes' states are reliable and latched too.
"""

from __future__ import annotations

from dataclasses import dataclass

from visurf import messages

#: Messages of these types never cross a process: they describe the process itself.
LOCAL_ONLY: frozenset[type] = frozenset({messages.NodeStatus})


@dataclass(frozen=True, slots=True)
class WireQoS:
    """One message type's QoS between processes.

    Attributes:
        reliable: retransmit lost samples (else best effort).
        block: a full queue makes the publisher wait (else the sample is dropped).
        latched: a late subscriber gets the newest sample.
        depth: how many received samples wait for the event loop (1: latest wins).
        realtime: top priority and express (no batching): the haptic path.
    """

    reliable: bool
    block: bool
    latched: bool
    depth: int
    realtime: bool


STREAM = WireQoS(reliable=False, block=False, latched=False, depth=1, realtime=True)
STATE = WireQoS(reliable=True, block=True, latched=True, depth=1, realtime=False)
EVENTS = WireQoS(reliable=True, block=True, latched=False, depth=1024, realtime=False)

_BY_TYPE: dict[type, WireQoS] = {
    messages.Pose: STREAM,
    messages.Twist: STREAM,
    messages.Wrench: STREAM,
    messages.ForceCommand: STREAM,
    messages.VelocityCommand: STREAM,
    messages.PositionCommand: STREAM,
    messages.Contact: STREAM,
    messages.ContactProxy: STREAM,
    messages.FormState: STATE,
    messages.DeviceStatus: WireQoS(
        reliable=True, block=False, latched=True, depth=1, realtime=False
    ),
    messages.ProcessState: WireQoS(
        reliable=True, block=True, latched=True, depth=64, realtime=False
    ),
}


def wire_qos(msg_type: type) -> WireQoS:
    """The QoS of ``msg_type`` on the wire (ordered reliable events unless listed)."""
    return _BY_TYPE.get(msg_type, EVENTS)
