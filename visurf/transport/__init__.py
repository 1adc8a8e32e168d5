"""Topics, services and parameters between processes (and machines), over Zenoh.

* :func:`open_session` / :class:`Endpoints`: a Zenoh session in peer mode,
  loopback only by default (a unix socket in the launch's runtime folder),
  multicast scouting off.
* :class:`Bridge`: one process's actor system on the wire: its topics out
  and in (the typed MessagePack envelope, with each type's :class:`WireQoS`),
  liveliness of its nodes, its services as queryables with timeouts, its
  parameters, and its introspection.

The in-process path does not change: a topic published and consumed in one
process never touches Zenoh.
"""

from visurf.transport._bridge import Bridge, process_info, query
from visurf.transport._qos import WireQoS, wire_qos
from visurf.transport._session import (
    LEASE_MS,
    Endpoints,
    default_endpoints,
    live_sockets,
    new_runtime_dir,
    open_session,
    runtime_base,
    shared_runtime_dir,
    socket_endpoint,
)

__all__ = [
    "LEASE_MS",
    "Bridge",
    "Endpoints",
    "WireQoS",
    "default_endpoints",
    "live_sockets",
    "new_runtime_dir",
    "open_session",
    "process_info",
    "query",
    "runtime_base",
    "shared_runtime_dir",
    "socket_endpoint",
    "wire_qos",
]
