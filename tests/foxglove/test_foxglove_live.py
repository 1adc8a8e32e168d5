"""The live Foxglove view of a launch: served on 127.0.0.1 only, channels advertised, a SceneUpdate received.

The client speaks Foxglove's WebSocket protocol (subprotocol
``foxglove.sdk.v1``: JSON ``serverInfo``/``advertise``/``subscribe`` text
frames, binary message-data frames of opcode 1, subscription id and time).
"""

from __future__ import annotations

import asyncio
import base64
import json
import os
import re
import signal
import struct
import sys
from pathlib import Path
from typing import Any

import pytest
from foxglove_helpers import decoder

from visurf.errors import ConfigError
from visurf.foxglove import (
    DEFAULT_HOST,
    DEFAULT_PORT,
    TOPIC_TF,
    form_topic,
    is_loopback,
    parse_endpoint,
)

websockets = pytest.importorskip("websockets")

REPO = Path(__file__).resolve().parents[2]
SUBPROTOCOL = "foxglove.sdk.v1"
OP_MESSAGE_DATA = 0x01
#: Bounds on the steps of the live run, seconds (a loaded 2-core machine).
START_TIMEOUT_S = 120.0
STEP_TIMEOUT_S = 30.0

LAUNCH = """
[system]
clock = "wall"
duration_s = 120.0
[[forms]]
id = "plate"
shape = { kind = "flat_patch", n_u = 12, n_v = 12, size_m = [0.2, 0.2] }
[[tools]]
name = "hand"
tool = { kind = "trowel", length_m = 0.04, width_m = 0.04 }
forms = ["plate"]
[[scripted]]
name = "script"
rate_hz = 50.0
waypoints = [
    { t_s = 0.0, position_m = [0.0, 0.0, 0.02] },
    { t_s = 0.5, position_m = [0.0, 0.0, -0.004] },
    { t_s = 1.0, position_m = [0.0, 0.0, 0.02] },
    { t_s = 100.0, position_m = [0.03, 0.0, 0.02] },
]
"""


def listening_addresses(port: int) -> set[str]:
    """Local addresses with a TCP socket listening on ``port`` (from /proc/net/tcp, tcp6)."""
    found = set()
    for name in ("tcp", "tcp6"):
        path = Path("/proc/net") / name
        if not path.exists():
            continue
        for line in path.read_text().splitlines()[1:]:
            local, state = line.split()[1], line.split()[3]
            addr, port_hex = local.split(":")
            if state == "0A" and int(port_hex, 16) == port:  # 0A: LISTEN
                found.add(addr)
    return found


def test_endpoints_default_to_loopback() -> None:
    assert parse_endpoint("") == (DEFAULT_HOST, DEFAULT_PORT)
    assert parse_endpoint(":0") == ("127.0.0.1", 0)
    assert parse_endpoint("0.0.0.0:9000") == ("0.0.0.0", 9000)
    assert parse_endpoint("[::1]:9001") == ("::1", 9001)
    assert is_loopback("127.0.0.1") and is_loopback("::1") and is_loopback("localhost")
    assert not is_loopback("0.0.0.0") and not is_loopback("192.168.1.2")
    with pytest.raises(ConfigError, match="port"):
        parse_endpoint("127.0.0.1:http")


async def _line(stream: asyncio.StreamReader, pattern: str) -> re.Match[str]:
    while True:
        raw = await asyncio.wait_for(stream.readline(), START_TIMEOUT_S)
        if not raw:
            raise AssertionError(f"the launch ended before printing {pattern!r}")
        match = re.search(pattern, raw.decode())
        if match:
            return match


async def _receive(ws: Any, want: str) -> Any:
    while True:
        frame = await asyncio.wait_for(ws.recv(), STEP_TIMEOUT_S)
        if isinstance(frame, str) and json.loads(frame).get("op") == want:
            return json.loads(frame)


async def test_launch_serves_foxglove_on_loopback_and_streams_the_scene(tmp_path: Path) -> None:
    config = tmp_path / "live.toml"
    config.write_text(LAUNCH, encoding="utf-8")
    proc = await asyncio.create_subprocess_exec(
        sys.executable, "-m", "visurf", "launch", str(config), "--foxglove", "127.0.0.1:0",
        stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.PIPE,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )  # fmt: skip
    try:
        assert proc.stdout is not None
        match = await _line(proc.stdout, r"ws://(127\.0\.0\.1):(\d+)")
        port = int(match.group(2))
        assert listening_addresses(port) == {"0100007F"}  # 127.0.0.1, and nothing else
        async with websockets.connect(
            f"ws://127.0.0.1:{port}", subprotocols=[SUBPROTOCOL], max_size=None
        ) as ws:
            assert ws.subprotocol == SUBPROTOCOL
            info = await _receive(ws, "serverInfo")
            assert info["name"] == "visurf"
            channels: dict[str, Any] = {}
            while form_topic("plate") not in channels or TOPIC_TF not in channels:
                for ch in (await _receive(ws, "advertise"))["channels"]:
                    channels[ch["topic"]] = ch
            scene = channels[form_topic("plate")]
            assert (scene["schemaName"], scene["encoding"]) == ("foxglove.SceneUpdate", "protobuf")
            assert channels[TOPIC_TF]["schemaName"] == "foxglove.FrameTransforms"
            await ws.send(
                json.dumps(
                    {"op": "subscribe", "subscriptions": [{"id": 7, "channelId": scene["id"]}]}
                )
            )
            while True:
                frame = await asyncio.wait_for(ws.recv(), STEP_TIMEOUT_S)
                if isinstance(frame, bytes) and frame[0] == OP_MESSAGE_DATA:
                    sub_id, _t_ns = struct.unpack_from("<IQ", frame, 1)
                    assert sub_id == 7
                    payload = frame[13:]
                    break
            decode = decoder(scene["schemaName"], base64.b64decode(scene["schema"]))
            (entity,) = decode(payload).entities
            assert entity.id == "form/plate" and entity.frame_id == "world"
            assert entity.models[0].media_type == "model/gltf-binary"
    finally:
        if proc.returncode is None:
            proc.send_signal(signal.SIGINT)
        code = await asyncio.wait_for(proc.wait(), STEP_TIMEOUT_S)
        assert proc.stderr is not None
        err = (await proc.stderr.read()).decode()
    assert code == 130, err
    assert "Traceback" not in err
