"""Zenoh sessions of a launch: peer mode, loopback only, no multicast.

Every process of a launch opens one Zenoh session in peer mode. By default
it listens on a unix socket in the launch's runtime folder (a private
``0700`` folder under ``$XDG_RUNTIME_DIR/visurf`` or ``/tmp/visurf-<uid>``)
and connects to the sockets of the other processes there, so nothing is
reachable over any network: multicast scouting is off, gossip runs only
over the links the launch made. A launch file opens more only by naming
endpoints (``[processes.<name>] listen``/``connect``, e.g. the rig's computer
listening on ``tcp/192.0.2.10:7447`` for a modeller elsewhere).

The lease is short (3 s): a frozen or unplugged peer is declared gone within
it, and its nodes' liveliness tokens go with it. Timestamping is on (the
latched topics' caches need it).
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import socket
import tempfile
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from visurf.errors import ConfigError

logger = logging.getLogger(__name__)

#: The root of every key ViSurf puts on the wire; topics go under it by name.
KEY_ROOT = "visurf"
#: A peer silent this long is gone, ms (Zenoh's lease; keep-alives at a quarter of it).
LEASE_MS = 3000
#: Unix socket endpoint scheme.
UNIX_SCHEME = "unixsock-stream/"


@dataclass(frozen=True, slots=True)
class Endpoints:
    """Where one process listens and what it connects to (Zenoh locators).

    Attributes:
        listen: locators to listen on (``unixsock-stream/PATH``, ``tcp/HOST:PORT``).
        connect: locators of peers to connect to (retried until they answer).
    """

    listen: tuple[str, ...] = ()
    connect: tuple[str, ...] = ()


def runtime_base() -> Path:
    """The folder that holds the launches' runtime folders (private to this user)."""
    xdg = os.environ.get("XDG_RUNTIME_DIR")
    base = Path(xdg) / "visurf" if xdg else Path(tempfile.gettempdir()) / f"visurf-{os.getuid()}"
    base.mkdir(mode=0o700, parents=True, exist_ok=True)
    return base


def new_runtime_dir(stem: str) -> Path:
    """A fresh, private runtime folder for one run of a launch file called ``stem``."""
    return Path(tempfile.mkdtemp(prefix=f"{stem}-", dir=runtime_base()))


def shared_runtime_dir(stem: str) -> Path:
    """The runtime folder that ``visurf node FILE --process NAME`` runs of one launch share."""
    folder = runtime_base() / stem
    folder.mkdir(mode=0o700, exist_ok=True)
    return folder


def socket_endpoint(folder: Path, process: str) -> str:
    """The unix socket locator of ``process`` in a runtime folder."""
    return f"{UNIX_SCHEME}{folder / f'{process}.sock'}"


def default_endpoints(folder: Path, process: str, others: Iterable[str]) -> Endpoints:
    """Listen on this process's socket in ``folder``, connect to the others'."""
    return Endpoints(
        listen=(socket_endpoint(folder, process),),
        connect=tuple(socket_endpoint(folder, o) for o in others if o != process),
    )


def live_sockets(folder: Path) -> list[str]:
    """Locators of the unix sockets in ``folder`` (and its subfolders) that accept a connection."""
    found = []
    for path in sorted(folder.rglob("*.sock")):
        with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as probe:
            probe.settimeout(0.2)
            try:
                probe.connect(str(path))
            except OSError:
                continue
        found.append(f"{UNIX_SCHEME}{path}")
    return found


def clear_stale_socket(locator: str) -> None:
    """Remove a unix socket left by a process that died, so the locator can listen again.

    Raises:
        ConfigError: a live process listens there already.
    """
    if not locator.startswith(UNIX_SCHEME):
        return
    path = Path(locator[len(UNIX_SCHEME) :])
    if not path.exists():
        return
    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as probe:
        probe.settimeout(0.2)
        try:
            probe.connect(str(path))
        except OSError:
            with contextlib.suppress(OSError):
                path.unlink()
            return
    raise ConfigError(f"another process already listens on {path}; stop it or pick another")


def zenoh_config(endpoints: Endpoints) -> Any:
    """A ``zenoh.Config``: peer mode on ``endpoints``, multicast scouting off, short lease.

    Raises:
        ConfigError: Zenoh refused a locator.
    """
    import zenoh

    for locator in endpoints.listen:
        clear_stale_socket(locator)
    config = zenoh.Config()
    settings: Sequence[tuple[str, Any]] = (
        ("mode", "peer"),
        ("listen/endpoints", list(endpoints.listen)),
        ("connect/endpoints", list(endpoints.connect)),
        ("scouting/multicast/enabled", False),
        ("scouting/gossip/enabled", True),
        ("timestamping/enabled", True),
        ("transport/link/tx/lease", LEASE_MS),
        ("adminspace/enabled", False),
    )
    try:
        for key, value in settings:
            config.insert_json5(key, json.dumps(value))
    except zenoh.ZError as err:
        raise ConfigError(f"transport: {err}") from err
    return config


def open_session(endpoints: Endpoints) -> Any:
    """Open a Zenoh session on ``endpoints`` (see :func:`zenoh_config`).

    Raises:
        ConfigError: a locator was refused or cannot listen.
    """
    import zenoh

    config = zenoh_config(endpoints)
    try:
        return zenoh.open(config)
    except zenoh.ZError as err:
        raise ConfigError(f"transport: cannot open a session on {endpoints}: {err}") from err


def topic_key(topic_name: str) -> str:
    """The Zenoh key of a topic: ``/device/pose`` -> ``visurf/device/pose``."""
    return KEY_ROOT + topic_name


def key_topic(key: str) -> str | None:
    """The topic name of a Zenoh key (None when it is not a ViSurf topic's key)."""
    if not key.startswith(KEY_ROOT + "/"):
        return None
    return key[len(KEY_ROOT) :]
