"""The actor runtime: actors, the system that supervises them, topics, services, clocks.

Domain-free: the form, tool, scripted and device actors built on it are in
:mod:`visurf.nodes`, launch files in :mod:`visurf.launch`, recording in
:mod:`visurf.recording`.

* :class:`Actor` (tell/ask, lifecycle hooks, bounded mailbox with an
  :class:`OverflowPolicy`) and the :class:`ActorSystem` that owns every task
  and supervises (:class:`SupervisionPolicy`, :class:`Strategy`).
* Topics with per-subscription :class:`QoS` (the system's ``bus``), services
  and typed parameters (``system.services``, ``system.params``); their names
  and types are declared in :mod:`visurf.names`.
* Clocks: :class:`WallClock`, and :class:`SimClock` for deterministic tests.
* Introspection: :func:`introspect` and :func:`format_info`, as ``ros2 node
  list`` / ``topic hz`` do.
"""

from visurf.actors._actor import Actor, ActorState, OverflowPolicy
from visurf.actors._clock import Clock, SimClock, WallClock, wait_with_timeout
from visurf.actors._introspect import SystemInfo, format_info, introspect
from visurf.actors._system import ActorSystem, Failure, Strategy, SupervisionPolicy
from visurf.actors._topics import QoS, Subscription

__all__ = [
    "Actor",
    "ActorState",
    "ActorSystem",
    "Clock",
    "Failure",
    "OverflowPolicy",
    "QoS",
    "SimClock",
    "Strategy",
    "Subscription",
    "SupervisionPolicy",
    "SystemInfo",
    "WallClock",
    "format_info",
    "introspect",
    "wait_with_timeout",
]
