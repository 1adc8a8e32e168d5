"""The ``[device]`` launch section: validated as data, and a run through the real path."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import pytest

from visurf.errors import ConfigError
from visurf.launch import load_launch, parse_launch, run_launch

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
            {"system": {"clock": "sim"}},
            r"\$\.system\.clock: a \[device\] runs in real",
        ),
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


async def test_a_launch_with_a_device_pushes_the_plate_through_the_real_path(
    tmp_path: Path,
) -> None:
    rel = os.path.relpath(CONFIGS / "rig.yaml", tmp_path)
    text = f"""
[system]
duration_s = 20.0
[[forms]]
id = "plate"
shape = {{ kind = "flat_patch", n_u = 32, n_v = 32, size_m = [0.2, 0.2], center_m = [0.0, 0.0, -0.01] }}
hardness_n = 3.0
[[tools]]
name = "hand"
tool = {{ kind = "trowel", length_m = 0.03, width_m = 0.03 }}
forms = ["plate"]
stiffness_n_per_m = 2000.0
[device]
rig = "{rel}"
settle_s = 0.3
hand = {{ kind = "force", keyframes = [
    {{ t_s = 0.0, force_n = [0.0, 0.0, 0.0] }}, {{ t_s = 0.3, force_n = [0.0, 0.0, 0.0] }},
    {{ t_s = 0.4, force_n = [0.0, 0.0, -4.0] }}, {{ t_s = 1.4, force_n = [0.0, 0.0, -4.0] }},
    {{ t_s = 1.5, force_n = [0.0, 0.0, 0.0] }} ] }}
[params]
"/forms/plate/hardness_n" = 3.0
"""
    path = tmp_path / "push.toml"
    path.write_text(text, encoding="utf-8")
    spec = load_launch(path)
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
