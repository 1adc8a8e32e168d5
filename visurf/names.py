"""Every topic, service, parameter and node name of ViSurf, typed.

A :class:`Topic` carries its message class, so the bus refuses a message of
another class on it and mypy sees the mismatch before the code runs; the
runtime takes only these objects, never bare strings, so a misspelled topic
is an ``AttributeError`` here rather than a silent new topic. Names that come
from outside (a recording's channels, a launch file's ``[record] topics``,
the command line) are resolved with :func:`topic`, which knows every name
below and suggests the closest for a typo.

=======================================  ====================================  ==================
name                                     type                                  who
=======================================  ====================================  ==================
``/device/pose``                         :class:`~visurf.messages.Pose`        device, scripted
``/device/twist``                        :class:`~visurf.messages.Twist`       device
``/device/wrench``                       :class:`~visurf.messages.Wrench`      device, scripted
``/device/force``                        :class:`~visurf.messages.ForceCommand` device
``/device/status``                       :class:`~visurf.messages.DeviceStatus` device
``/tool/contact``                        :class:`~visurf.messages.Contact`     tool actors
``/tool/proxy``                          :class:`~visurf.messages.ContactProxy` tool actors
``/<tool>/select``                       :class:`~visurf.messages.SelectTool`  device (timed switches)
``/system/nodes``                        :class:`~visurf.messages.NodeStatus`  transport bridge
``/system/processes``                    :class:`~visurf.messages.ProcessState` every process
``/forms/<id>/state``                    :class:`~visurf.messages.FormState`   form actor
``/forms/<id>/rejected``                 :class:`~visurf.messages.DeformRejected` form actor
``/forms/<id>/unchanged``                :class:`~visurf.messages.DeformUnchanged` form actor
``/forms/<id>/deform_requests``          :class:`~visurf.messages.DeformRequest` form actor
service ``/forms/<id>/deform``           :class:`~visurf.messages.DeformRequest` form actor
parameter ``/forms/<id>/hardness_n``     float, N                              form actor
parameter ``/<tool>/stiffness_n_per_m``  float, N/m                            tool actor
=======================================  ====================================  ==================

Form ids and node names are plain names: non-empty, without ``/``.
"""

from __future__ import annotations

import difflib
import re
from collections.abc import Callable
from typing import Any, Final, Generic, TypeVar

from visurf.messages import (
    Contact,
    ContactProxy,
    DeformRejected,
    DeformRequest,
    DeformUnchanged,
    DeviceStatus,
    ForceCommand,
    FormState,
    NodeStatus,
    Pose,
    ProcessState,
    SelectTool,
    Twist,
    Wrench,
)

M = TypeVar("M")
T = TypeVar("T")


def _rooted(name: object, what: str) -> str:
    if not isinstance(name, str) or not name.startswith("/") or len(name) < 2:
        raise ValueError(f"{what} names start with '/', got {name!r}")
    return name


class _Named:
    """Value semantics of a name with its type: equal when both are equal."""

    __slots__ = ()

    def _key(self) -> tuple[str, type]:  # pragma: no cover - every subclass overrides it
        raise NotImplementedError

    def __eq__(self, other: object) -> bool:
        return type(other) is type(self) and other._key() == self._key()  # type: ignore[attr-defined]

    def __hash__(self) -> int:
        return hash(self._key())

    def __repr__(self) -> str:
        name, cls = self._key()
        return f"{type(self).__name__}({name!r}, {cls.__name__})"


class Topic(_Named, Generic[M]):
    """A named channel that carries one message class.

    Args:
        name: the topic name, ``/``-rooted.
        msg_type: the only message class it carries.

    Raises:
        ValueError: for a name that is not ``/``-rooted.
    """

    __slots__ = ("msg_type", "name")

    def __init__(self, name: str, msg_type: type[M]) -> None:
        self.name = _rooted(name, "topic")
        self.msg_type = msg_type

    def _key(self) -> tuple[str, type]:
        return (self.name, self.msg_type)

    def check(self, message: object) -> None:
        """Raise unless ``message`` is of the class this topic carries.

        Raises:
            TypeError: naming the topic, its class and the message's.
        """
        if not isinstance(message, self.msg_type):
            raise TypeError(
                f"topic {self.name!r} carries {self.msg_type.__name__}, "
                f"got {type(message).__name__}"
            )


def as_topic(topic: object) -> Topic[Any]:
    """``topic`` if it is a :class:`Topic`.

    Raises:
        TypeError: for anything else (a bare name is not a topic: use the
            declarations below, or :func:`topic` for a name from outside).
    """
    if not isinstance(topic, Topic):
        raise TypeError(
            f"topics are visurf.names.Topic objects (e.g. visurf.names.form_state('plate')), "
            f"not {type(topic).__name__} {topic!r}"
        )
    return topic


class Service(_Named, Generic[M]):
    """A named request/response endpoint taking requests of one class.

    Args:
        name: the service name, ``/``-rooted.
        request_type: the class of its requests.
    """

    __slots__ = ("name", "request_type")

    def __init__(self, name: str, request_type: type[M]) -> None:
        self.name = _rooted(name, "service")
        self.request_type = request_type

    def _key(self) -> tuple[str, type]:
        return (self.name, self.request_type)


class Param(_Named, Generic[T]):
    """A named, typed parameter with its meaning and its lower bound.

    Args:
        name: the parameter name, ``/``-rooted.
        value_type: the type of its values (an int is accepted for a float).
        description: what it means, with its unit.
        minimum: the smallest allowed value (numbers), or None.
    """

    __slots__ = ("description", "minimum", "name", "value_type")

    def __init__(
        self,
        name: str,
        value_type: type[T],
        description: str = "",
        minimum: float | None = None,
    ) -> None:
        self.name = _rooted(name, "parameter")
        self.value_type = value_type
        self.description = description
        self.minimum = minimum

    def _key(self) -> tuple[str, type]:
        return (self.name, self.value_type)


def _plain(name: object, what: str) -> str:
    if not isinstance(name, str) or not name or "/" in name:
        raise ValueError(f"{what} must be a non-empty name without '/', got {name!r}")
    return name


# --- the device and the tools ------------------------------------------------------------

POSE: Final = Topic("/device/pose", Pose)
TWIST: Final = Topic("/device/twist", Twist)
WRENCH: Final = Topic("/device/wrench", Wrench)
FORCE: Final = Topic("/device/force", ForceCommand)
STATUS: Final = Topic("/device/status", DeviceStatus)
CONTACT: Final = Topic("/tool/contact", Contact)
PROXY: Final = Topic("/tool/proxy", ContactProxy)

# --- the processes of a launch ------------------------------------------------------------

NODES: Final = Topic("/system/nodes", NodeStatus)
PROCESSES: Final = Topic("/system/processes", ProcessState)

_FIXED: Final = (POSE, TWIST, WRENCH, FORCE, STATUS, CONTACT, PROXY, NODES, PROCESSES)


# --- the forms ------------------------------------------------------------------------------


def form_node(form_id: str) -> str:
    """The node (actor) name of the form actor owning ``form_id``: ``form:<id>``."""
    return f"form:{_plain(form_id, 'a form id')}"


def form_state(form_id: str) -> Topic[FormState]:
    """``/forms/<id>/state``: the form's state after every change (latest value wins)."""
    return Topic(f"/forms/{_plain(form_id, 'a form id')}/state", FormState)


def form_rejected(form_id: str) -> Topic[DeformRejected]:
    """``/forms/<id>/rejected``: deform requests the form refused."""
    return Topic(f"/forms/{_plain(form_id, 'a form id')}/rejected", DeformRejected)


def form_unchanged(form_id: str) -> Topic[DeformUnchanged]:
    """``/forms/<id>/unchanged``: the answer to requests that changed nothing."""
    return Topic(f"/forms/{_plain(form_id, 'a form id')}/unchanged", DeformUnchanged)


def form_deform_requests(form_id: str) -> Topic[DeformRequest]:
    """``/forms/<id>/deform_requests``: every request the form took, in the order applied."""
    return Topic(f"/forms/{_plain(form_id, 'a form id')}/deform_requests", DeformRequest)


def form_deform_service(form_id: str) -> Service[DeformRequest]:
    """``/forms/<id>/deform``: deform the form and answer with its new state."""
    return Service(f"/forms/{_plain(form_id, 'a form id')}/deform", DeformRequest)


def hardness(form_id: str) -> Param[float]:
    """``/forms/<id>/hardness_n``: the force at which the form yields to a tool, N."""
    return Param(
        f"/forms/{_plain(form_id, 'a form id')}/hardness_n",
        float,
        "force at which the form yields to a tool, N",
        minimum=0.0,
    )


def stiffness(tool_node: str) -> Param[float]:
    """``/<tool>/stiffness_n_per_m``: the contact stiffness of a tool actor, N/m."""
    return Param(
        f"/{_plain(tool_node, 'a tool node name')}/stiffness_n_per_m",
        float,
        "contact stiffness of the tool, N/m",
        minimum=0.0,
    )


def tool_select(tool_node: str) -> Topic[SelectTool]:
    """``/<tool>/select``: switch the active tool of a tool node (from any process)."""
    return Topic(f"/{_plain(tool_node, 'a tool node name')}/select", SelectTool)


#: Per-form topics, for :func:`topic`: the name's pattern and the topic it names.
_FORM_TOPICS: Final[tuple[tuple[re.Pattern[str], Callable[[str], Topic[Any]]], ...]] = tuple(
    (re.compile(rf"^/forms/([^/]+)/{suffix}$"), make)
    for suffix, make in (
        ("state", form_state),
        ("rejected", form_rejected),
        ("unchanged", form_unchanged),
        ("deform_requests", form_deform_requests),
    )
)


_SELECT: Final = re.compile(r"^/([^/]+)/select$")


def topic(name: str) -> Topic[Any]:
    """The declared topic called ``name`` (a recording's channel, a launch file's entry).

    Raises:
        ValueError: for a name ViSurf does not declare, naming the closest ones.
    """
    for fixed in _FIXED:
        if fixed.name == name:
            return fixed
    for pattern, make in _FORM_TOPICS:
        match = pattern.match(name)
        if match:
            return make(match.group(1))
    match = _SELECT.match(name)
    if match:
        return tool_select(match.group(1))
    known = [t.name for t in _FIXED] + [
        "/forms/<id>/" + s for s in ("state", "rejected", "unchanged", "deform_requests")
    ]
    known.append("/<tool>/select")
    close = difflib.get_close_matches(name, known, n=2, cutoff=0.5)
    hint = f"; did you mean {' or '.join(close)}?" if close else f"; known: {', '.join(known)}"
    raise ValueError(f"no topic named {name!r}{hint}")


__all__ = [
    "CONTACT",
    "FORCE",
    "NODES",
    "POSE",
    "PROCESSES",
    "PROXY",
    "STATUS",
    "TWIST",
    "WRENCH",
    "Param",
    "Service",
    "Topic",
    "as_topic",
    "form_deform_requests",
    "form_deform_service",
    "form_node",
    "form_rejected",
    "form_state",
    "form_unchanged",
    "hardness",
    "stiffness",
    "tool_select",
    "topic",
]
