"""The ``[device]`` launch section: validated as data, and a run through the real path."""

from __future__ import annotations

import asyncio
import shutil
from pathlib import Path
from typing import Any

import pytest

from visurf.drivers.canopen import load_rig
from visurf.errors import ConfigError
from visurf.launch import (
    LaunchSpec,
    make_device_node,
    parse_launch,
    read_launch_data,
    run_launch,
)
from visurf.messages import ForceCommand

CONFIGS = Path(__file__).resolve().parents[2] / "configs"

FORMS = [
    {
        "id": "plate",
        "shape": {
            "kind": "flat_patch",
            "n_u": 32,
            "n_v": 32,
            "size_m": [0.2, 0.2],
            "center_m": [0.0, 0.0, -0.01],
        },
        "hardness_n": 3.0,
    }
]
TOOLS = [
    {
        "name": "hand",
        "tool": {"kind": "trowel", "length_m": 0.03, "width_m": 0.03},
        "forms": ["plate"],
        "stiffness_n_per_m": 2000.0,
    }
]
PUSH = {
    "kind": "force",
    "keyframes": [
        {"t_s": 0.0, "force_n": [0.0, 0.0, 0.0]},
        {"t_s": 0.3, "force_n": [0.0, 0.0, 0.0]},
        {"t_s": 0.4, "force_n": [0.0, 0.0, -4.0]},
        {"t_s": 1.4, "force_n": [0.0, 0.0, -4.0]},
        {"t_s": 1.5, "force_n": [0.0, 0.0, 0.0]},
    ],
}


def _launch(device: dict[str, Any], **top: Any) -> dict[str, Any]:
    return {"forms": FORMS, "tools": TOOLS, "device": device, **top}


def test_device_section_is_validated_with_the_key_named() -> None:
    rig = str(CONFIGS / "rig.yaml")
    spec = parse_launch(_launch({"rig": rig, "hand": PUSH, "settle_s": 0.2}), "t.toml")
    assert spec.device is not None and spec.device.name == "device"
    assert spec.device.settle_s == 0.2 and spec.scripted == ()
    bad: list[tuple[dict[str, Any], dict[str, Any], str]] = [
        (
            {"rig": rig, "hand": {"kind": "glove"}},
            {},
            r"\$\.device\.hand\.kind: expected \"force\" or \"trajectory\", got \"glove\"",
        ),
        (
            {"rig": rig, "hand": {"kind": "force", "keyframes": [{"t_s": 0, "force_n": [1, 2]}]}},
            {},
            r"\$\.device\.hand\.keyframes\[0\]\.force_n: expected an array of 3 numbers",
        ),
        (
            {"rig": rig, "haptics": {"contact": {"hardnes_n": 2}}},
            {},
            r"\$\.device\.haptics\.contact\.hardnes_n: unknown key",
        ),
        ({"rig": rig, "gripper": 1}, {}, r"\$\.device\.gripper: unknown key"),
        ({"hand": PUSH}, {}, r"\$\.device\.rig: is required"),
        (
            {"rig": rig},
            {
                "scripted": [
                    {
                        "name": "s",
                        "waypoints": [
                            {"t_s": 0.0, "position_m": [0, 0, 0]},
                            {"t_s": 1.0, "position_m": [0, 0, 0]},
                        ],
                    }
                ]
            },
            r"remove \[\[scripted\]\]",
        ),
        (
            {
                "rig": rig,
                "events": [{"t_s": 1.0, "tool_actor": "nobody", "tool": {"kind": "push"}}],
            },
            {},
            r"unknown tool actor 'nobody'",
        ),
        (
            {
                "rig": rig,
                "events": [
                    {"t_s": 1.0, "tool_actor": "hand", "tool": {"kind": "twist", "blend": -1}}
                ],
            },
            {},
            r"\$\.device\.events\[0\]\.tool\.blend: expected a number in \[0, 1\], got -1",
        ),
    ]
    for device, top, message in bad:
        with pytest.raises(ConfigError, match=message):
            parse_launch(_launch(device, **top), "t.toml")


#: The push of tests/data/push_trowel.toml: 4 N on a plate that yields beyond 3 N.
PUSH_LAUNCH = Path(__file__).resolve().parents[1] / "data" / "push_trowel.toml"


def _push_launch(clock: str = "wall") -> LaunchSpec:
    data, path = read_launch_data(PUSH_LAUNCH)
    data["system"]["clock"] = clock
    del data["record"]
    return parse_launch(data, str(path), folder=path.parent)


async def test_a_launch_with_a_device_pushes_the_plate_through_the_real_path(
    tmp_path: Path,
) -> None:
    spec = _push_launch()
    assert spec.device is not None and spec.device.rig == str((CONFIGS / "rig.yaml").resolve())
    result = await run_launch(spec)
    assert result.reason == "done"  # the hand's script played, then the run ended
    assert result.device is not None and result.device.state == "enabled", result.device
    assert result.forms["plate"].version > 0  # 4 N > 3 N: the plate yielded
    assert result.failures == []
    assert result.info is not None
    topics = {t.name: t for t in result.info.topics}
    for name in ("/device/pose", "/device/wrench", "/device/twist", "/device/force"):
        assert topics[name].published > 100, name
    assert topics["/tool/contact"].published > 100


def test_in_simulated_time_the_device_path_runs_deterministically(tmp_path: Path) -> None:
    # the same push on a SimClock: the master stepped once per simulated period, the rig
    # in lockstep; two runs give the same plate bit for bit, stamped in simulated time
    spec = _push_launch("sim")
    stamps: list[float] = []

    def tap(topic: Any, msg: Any) -> None:
        if isinstance(msg, ForceCommand):
            stamps.append(msg.stamp_s)

    runs = []
    for _ in range(2):
        stamps.clear()
        result = asyncio.run(run_launch(spec, on_started=lambda s: s.bus.add_tap(tap)))
        assert result.reason == "done" and result.problem() is None, result.problem()
        assert result.device is not None and result.device.skipped_cycles == 0
        runs.append((result.forms["plate"].version, result.forms["plate"].form, list(stamps)))
    (v1, form1, t1), (v2, form2, t2) = runs
    assert v1 > 0 and (v1, form1) == (v2, form2)
    # one force command a cycle, every stamp on the simulated clock
    assert t1 == t2 and t1[1] - t1[0] == pytest.approx(load_rig(CONFIGS / "rig.yaml").cycle_s)
    assert 1.7 <= t1[-1] <= 2.0  # the hand's 1.5 s script, 0.3 s settling


def test_simulated_time_needs_the_simulated_rig(tmp_path: Path) -> None:
    rig = tmp_path / "real.yaml"
    rig.write_text((CONFIGS / "rig.yaml").read_text().replace("backend: sim", "backend: canopen"))
    shutil.copytree(CONFIGS / "eds", tmp_path / "eds")  # the rig's EDS files, beside it
    device = {"rig": str(rig), "settle_s": 0.1}
    spec = parse_launch(_launch(device, system={"clock": "sim"}), "t.toml")
    with pytest.raises(
        ConfigError, match=r"t.toml: \$\.system\.clock: simulated time needs the simulated rig"
    ):
        make_device_node(spec.device, spec.source, simulated=True)  # type: ignore[arg-type]


def test_simulated_time_refuses_a_launch_in_several_processes() -> None:
    device = {"rig": str(CONFIGS / "rig.yaml"), "hand": PUSH, "process": "device"}
    spec = parse_launch(_launch(device, system={"clock": "sim"}), "t.toml")
    assert len(spec.process_names()) == 2
    with pytest.raises(ConfigError, match=r"t.toml: \$\.system\.clock: simulated time .* one"):
        asyncio.run(run_launch(spec))
