"""Hostile inputs for the command line: the files and the runner of the fuzz suite.

:func:`make_files` writes, into one folder, every kind of bad input a user
(or a hostile one) can hand ``visurf``: bytes that are not UTF-8, data nested
100000 deep, a YAML alias bomb, a FIFO, big files, numbers out of any sane
range, a form whose weights overflow, a recording nested too deep. :func:`run`
runs ``python -m visurf`` on them as a subprocess, with a timeout (a hang is a
failure, not a stuck suite), and :func:`check` asserts what the README
promises: the documented exit code, one line on stderr naming what was wrong,
no traceback, and no torn output.
"""

from __future__ import annotations

import os
import pickle
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

CONFIGS = Path(__file__).resolve().parents[2] / "configs"
#: A command that takes longer than this hangs (startup is ~1.5 s here).
TIMEOUT_S = 90.0

PLATE = '{ kind = "flat_patch", n_u = 6, n_v = 6, size_m = [0.2, 0.2] }'
TOOL = '{ kind = "push", size_m = 0.04 }'
WAYPOINTS = """[
    { t_s = 0.0, position_m = [0.0, 0.0, 0.02] },
    { t_s = 1.0, position_m = [0.0, 0.0, -0.004] },
]"""


def launch_text(
    *,
    system: str = "",
    shape: str = PLATE,
    form: str = "",
    tool: str = TOOL,
    scripted: str = "",
    waypoints: str = WAYPOINTS,
    extra: str = "",
) -> str:
    """A small scripted launch file on a simulated clock, with parts replaced."""
    return f"""
[system]
clock = "sim"
duration_s = 60.0
{system}
[[forms]]
id = "plate"
shape = {shape}
{form}
[[tools]]
name = "hand"
tool = {tool}
forms = ["plate"]
[[scripted]]
name = "script"
rate_hz = 50.0
{scripted}
waypoints = {waypoints}
{extra}
"""


def device_launch_text(rig: Path) -> str:
    """A launch file whose ``[device]`` uses the rig file ``rig``."""
    return f"""
[[forms]]
id = "plate"
shape = {PLATE}
[[tools]]
name = "hand"
tool = {TOOL}
forms = ["plate"]
[device]
rig = "{rig}"
"""


def _deep(depth: int) -> str:
    return "[" * depth + "]" * depth


def _alias_bomb(key_path: str) -> str:
    text = 'a: &a ["x","x","x","x","x","x","x","x","x","x"]\n'
    for prev, name in zip("abcdefghi", "bcdefghij", strict=True):
        text += f"{name}: &{name} [" + ",".join([f"*{prev}"] * 10) + "]\n"
    return text + key_path


def make_files(folder: Path) -> dict[str, Path]:
    """Write the hostile files (and a few good ones) into ``folder``; returns them by name."""
    folder.mkdir(parents=True, exist_ok=True)
    files: dict[str, Path] = {}

    def put(name: str, data: bytes | str) -> None:
        path = folder / name
        path.write_bytes(data.encode("utf-8") if isinstance(data, str) else data)
        files[name] = path

    good = launch_text()
    put("good.toml", good)
    put("garbage.toml", bytes(range(256)) * 8)
    put("utf16.toml", good.encode("utf-16"))
    put("latin1.toml", ("# caf\xe9\n" + good).encode("latin-1"))
    put("pickle.yaml", pickle.dumps({"forms": []}))
    put("deep.toml", "x = " + _deep(100_000) + "\n")
    put("deep.yaml", "forms: " + _deep(100_000) + "\n")
    put("bomb.yaml", _alias_bomb("forms: *j\n"))
    put("big.toml", "# " + "x" * (2 << 20) + "\n" + good)
    put("rate_1e9.toml", launch_text(scripted="rate_hz = 1e9").replace("rate_hz = 50.0\n", ""))
    put("rate_inf.toml", launch_text(scripted="rate_hz = inf").replace("rate_hz = 50.0\n", ""))
    put(
        "nan_waypoint.toml",
        launch_text(waypoints="[{ t_s = 0.0, position_m = [nan, 0.0, 0.0] }, "
                              "{ t_s = 1.0, position_m = [0.0, 0.0, 0.0] }]"),
    )  # fmt: skip
    put("negative_tool.toml", launch_text(tool='{ kind = "trowel", length_m = -0.1 }'))
    put("huge_tool.toml", launch_text(tool='{ kind = "trowel", length_m = 1e300 }'))
    put(
        "far_center.toml",
        launch_text(shape='{ kind = "flat_patch", n_u = 6, n_v = 6, center_m = [1e308, 0, 0] }'),
    )
    put("huge_net.toml", launch_text(shape='{ kind = "flat_patch", n_u = 100000, n_v = 100 }'))
    put("nan_hardness.toml", launch_text(form="hardness_n = nan"))
    put("nan_param.toml", launch_text(extra='[params]\n"/hand/stiffness_n_per_m" = nan'))
    put("capped.toml", launch_text(system="").replace("duration_s = 60.0", "duration_s = 0.2"))
    # rig files, through a launch file's [device]
    rig_text = (CONFIGS / "rig.yaml").read_text(encoding="utf-8")
    put("rig_garbage.yaml", os.urandom(3000))
    put("rig_bomb.yaml", _alias_bomb("") + rig_text.replace("cycle_hz: 500", "cycle_hz: *j"))
    put("rig_deep.yaml", "rig: " + _deep(100_000) + "\n")
    put("rig_big.yaml", rig_text + "# " + "x" * (5 << 20) + "\n")
    for rig in ("rig_garbage", "rig_bomb", "rig_deep", "rig_big"):
        put(f"{rig}_launch.toml", device_launch_text(files[f"{rig}.yaml"]))
    # forms and processes
    put("form_garbage.json", os.urandom(2000))
    put("form_deep.json", _deep(100_000))
    put("form_nan.json", '{"format": "visurf.form", "version": 1, "degree": NaN}')
    put("form_heavy.json", _heavy_form())
    put("process_garbage.json", b"\x80\x04\x95" + os.urandom(500))
    put("process_deep.json", '{"a": ' * 50_000 + "1" + "}" * 50_000)
    put("form.json", _plain_form())
    put("recording_deep.mcap", _deep_recording())
    put("recording_garbage.mcap", b"\x89MCAP0\r\n" + os.urandom(4000))
    fifo = folder / "fifo.toml"
    if not fifo.exists():
        os.mkfifo(fifo)
    files["fifo.toml"] = fifo
    files["folder.toml"] = folder
    (folder / "a_file").write_text("not a folder\n")
    files["a_file"] = folder / "a_file"
    return files


def _plain_form() -> str:
    import json

    from visurf.forms import flat_patch

    return json.dumps(flat_patch(4, 4, size_m=(0.2, 0.2)).to_dict())


def _heavy_form() -> str:
    """A form whose weights (1e308) overflow when it is evaluated: no finite normals."""
    import json

    from visurf.forms import flat_patch

    data = flat_patch(4, 4, size_m=(0.2, 0.2)).to_dict()
    n = 16
    weights = [1e308 if i % 2 else 1e-308 for i in range(n)]
    data["weights"] = [weights[i * 4 : (i + 1) * 4] for i in range(4)]
    return json.dumps(data)


def _deep_recording() -> bytes:
    import io

    from mcap.writer import Writer

    buffer = io.BytesIO()
    writer = Writer(buffer)
    writer.start(profile="", library="hostile")
    schema = writer.register_schema("FormState", "jsonschema", b"{}")
    channel = writer.register_channel("/forms/plate/state", "json", schema)
    data = b'{"stamp_s":0,"form_id":"plate","version":1,"form":' + _deep(100_000).encode() + b"}"
    writer.add_message(channel, log_time=0, data=data, publish_time=0)
    writer.finish()
    return buffer.getvalue()


@dataclass
class Result:
    """How one command ended."""

    argv: list[str]
    code: int
    out: str
    err: str
    seconds: float
    hung: bool = False
    extra: dict[str, object] = field(default_factory=dict)

    def describe(self) -> str:
        return (
            f"visurf {' '.join(self.argv)} -> {self.code} in {self.seconds:.1f} s"
            f"{' (HUNG)' if self.hung else ''}\nstdout: {self.out[-800:]}\nstderr: {self.err[-1500:]}"
        )


def _env() -> dict[str, str]:
    env = dict(os.environ)
    for name in ("DISPLAY", "WAYLAND_DISPLAY", "VISURF_DEBUG"):
        env.pop(name, None)
    env["PYTHONUNBUFFERED"] = "1"
    return env


def run(
    argv: list[str],
    *,
    cwd: Path,
    interrupt_after_s: float | None = None,
    timeout_s: float = TIMEOUT_S,
) -> Result:
    """``python -m visurf ARGV`` in ``cwd``; with ``interrupt_after_s``, a Ctrl-C (SIGINT to
    its process group, as a terminal sends it) that long after the start."""
    start = time.monotonic()
    proc = subprocess.Popen(
        [sys.executable, "-m", "visurf", *argv],
        cwd=cwd,
        env=_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    hung = False
    try:
        if interrupt_after_s is not None:
            try:
                out, err = proc.communicate(timeout=interrupt_after_s)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGINT)
                out, err = proc.communicate(timeout=timeout_s)
        else:
            out, err = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        hung = True
        os.killpg(proc.pid, signal.SIGKILL)
        out, err = proc.communicate()
    return Result(argv, proc.returncode, out, err, time.monotonic() - start, hung)


def check(result: Result, code: int, *words: str) -> str:
    """Assert the documented ending: ``code``, no traceback, one last line naming ``words``.

    Returns:
        The last line of stderr.
    """
    assert not result.hung, f"hung: {result.describe()}"
    assert result.code == code, f"exit {result.code}, expected {code}: {result.describe()}"
    assert "Traceback" not in result.err, result.describe()
    lines = result.err.strip().splitlines()
    if code == 0:
        return lines[-1] if lines else ""
    assert lines, f"nothing on stderr: {result.describe()}"
    last = lines[-1]
    assert last.startswith("visurf"), result.describe()
    for word in words:
        assert word in last, f"{word!r} not in {last!r}"
    return last


def leftovers(folder: Path) -> list[str]:
    """Temporary files a failed write left behind (none may stay)."""
    return sorted(
        p.name for p in folder.rglob("*") if p.name.endswith(".part") or ".visurf-" in p.name
    )
