"""Hostile input, end to end: every bad file, option and path gets the documented ending.

Each case runs ``python -m visurf`` as a subprocess (see ``hostile``) and
checks the exit code (2: the user can fix what they passed; 1: the job
failed; 130: Ctrl-C), one line on stderr naming the problem, no traceback, no
hang and no torn output. The cases are the ones of issue 16 (bytes that are
not UTF-8, deep nesting, special and big files, numbers out of range, bad
options and output paths, a full disk, Ctrl-C); ``test_hostile_loaders.py``
generates many more against the loaders in process.
"""

from __future__ import annotations

import concurrent.futures
import re
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest
from hostile import check, leftovers, make_files, run


@dataclass(frozen=True)
class Case:
    """One command and the ending it must have."""

    name: str
    argv: tuple[str, ...]
    code: int
    words: tuple[str, ...] = ()


# {name} in argv is replaced by that hostile file's path; {out} by a fresh output folder
CASES = [
    # bytes that are not UTF-8 text, for every file kind
    Case("launch: binary", ("launch", "{garbage.toml}"), 2, ("not UTF-8",)),
    Case("launch: UTF-16", ("launch", "{utf16.toml}"), 2, ("UTF-16",)),
    Case("launch: Latin-1", ("launch", "{latin1.toml}"), 2, ("not UTF-8",)),
    Case("launch: a pickle", ("launch", "{pickle.yaml}"), 2, ("not UTF-8",)),
    Case("rig: binary", ("launch", "{rig_garbage_launch.toml}"), 2, ("rig_garbage.yaml",)),
    Case("form: binary", ("export", "{form_garbage.json}", "-f", "obj"), 2, ("not UTF-8",)),
    Case("process: a pickle", ("replay", "{process_garbage.json}"), 2, ("not UTF-8",)),
    Case("recording: garbage", ("info", "{recording_garbage.mcap}"), 2, ("recording",)),
    # deep nesting
    Case("launch: deep TOML", ("launch", "{deep.toml}"), 2, ("nested deeper",)),
    Case("launch: deep YAML", ("launch", "{deep.yaml}"), 2, ("nested deeper",)),
    Case("rig: deep YAML", ("launch", "{rig_deep_launch.toml}"), 2, ("nested deeper",)),
    Case("form: deep JSON", ("render", "{form_deep.json}", "-o", "{out}/x.png"), 2, ("nested",)),
    Case("process: deep JSON", ("replay", "{process_deep.json}"), 2, ("nested",)),
    Case("recording: deep FormState", ("replay", "{recording_deep.mcap}"), 2, ("nested",)),
    Case("recording: deep, export", ("export", "{recording_deep.mcap}", "-f", "obj"), 2, ()),
    # special and big files, alias bombs
    Case("launch: a FIFO", ("launch", "{fifo.toml}"), 2, ("FIFO",)),
    Case("launch: a folder", ("launch", "{folder.toml}"), 2, ("folder",)),
    Case("launch: /dev/zero", ("launch", "/dev/zero"), 2, ()),
    Case("form: /dev/zero", ("render", "/dev/zero", "-o", "{out}/x.png"), 2, ("device",)),
    Case("form: /proc EIO", ("render", "/proc/self/mem", "-o", "{out}/x.png"), 2, ("mem",)),
    Case("launch: 2 MB", ("launch", "{big.toml}"), 2, ("MB",)),
    Case("rig: 5 MB", ("launch", "{rig_big_launch.toml}"), 2, ("MB",)),
    Case("launch: alias bomb", ("launch", "{bomb.yaml}"), 2, ("aliases",)),
    Case("rig: alias bomb", ("launch", "{rig_bomb_launch.toml}"), 2, ("aliases",)),
    # numbers
    Case("scripted rate 1e9", ("launch", "{rate_1e9.toml}"), 2, ("rate_hz",)),
    Case("scripted rate inf", ("launch", "{rate_inf.toml}"), 2, ("rate_hz",)),
    Case("NaN waypoint", ("launch", "{nan_waypoint.toml}"), 2, ("position_m",)),
    Case("negative tool", ("launch", "{negative_tool.toml}"), 2, ("length_m",)),
    Case("1e300 m tool", ("launch", "{huge_tool.toml}"), 2, ("length_m",)),
    Case("center 1e308", ("launch", "{far_center.toml}"), 2, ("center_m",)),
    Case("n_u 100000", ("launch", "{huge_net.toml}"), 2, ("n_u",)),
    Case("hardness NaN", ("launch", "{nan_hardness.toml}"), 2, ("hardness_n",)),
    Case("param NaN", ("launch", "{nan_param.toml}"), 2, ("finite",)),
    Case("form NaN", ("export", "{form_nan.json}", "-f", "obj"), 2, ("NaN",)),
    Case("weights 1e308", ("export", "{form_heavy.json}", "-o", "{out}/x.obj"), 2, ("finite",)),
    Case(
        "render --elevation nan",
        ("render", "{form.json}", "-o", "{out}/x.png", "--elevation", "nan", "--azimuth", "0"),
        2,
        ("elevation",),
    ),
    Case("replay --speed 1e-9", ("replay", "{recording_deep.mcap}", "--speed", "1e-9"), 2),
    Case(
        "export --resolution 1e6",
        ("export", "{form.json}", "-f", "obj", "--resolution", "1000000"),
        2,
        ("resolution",),
    ),
    # options
    Case("info with nothing", ("info",), 2, ("recording", "launch")),
    Case("info with both", ("info", "{recording_deep.mcap}", "--launch", "{good.toml}"), 2),
    Case("record a topic without /", ("record", "{good.toml}", "-o", "{out}/r.mcap", "-t", "x"), 2),
    # output paths
    Case("render into a missing folder", ("render", "{form.json}", "-o", "{out}/no/x.png"), 2),
    Case("render under a file", ("render", "{form.json}", "-o", "{a_file}/x.png"), 2),
    Case(
        "export onto /dev/full",
        ("export", "{form.json}", "-f", "obj", "-o", "/dev/full"),
        2,
        ("device",),
    ),
    Case("save forms under a file", ("launch", "{good.toml}", "--save-forms", "{a_file}/f"), 2),
    Case("demo --out a file", ("demo", "--out", "{a_file}"), 2, ("file",)),
    Case("replay --save-form missing", ("replay", "{good_process}", "--save-form", "{out}/n/f"), 2),
    Case("record onto /proc", ("record", "{good.toml}", "-o", "/proc/version"), 2),
    # the run's outcome
    Case("duration cap", ("launch", "{capped.toml}"), 1, ("duration_s",)),
    Case("a good run", ("launch", "{good.toml}"), 0),
]


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("hostile")
    files = make_files(folder)
    # a good process file, written by the program itself
    process = folder / "good.process.json"
    from visurf.tools import DeformationProcess, save_process

    save_process(process, DeformationProcess(initial_form=_form(files)))
    files["good_process"] = process
    return files


def _form(files: dict[str, Path]):  # type: ignore[no-untyped-def]
    from visurf.forms import load_form

    return load_form(files["form.json"])


def _argv(case: Case, files: dict[str, Path], out: Path) -> list[str]:
    values = {name: str(path) for name, path in files.items()} | {"out": str(out)}
    return [re.sub(r"\{([^}]+)\}", lambda m: values[m.group(1)], arg) for arg in case.argv]


@pytest.fixture(scope="module")
def results(
    files: dict[str, Path], tmp_path_factory: pytest.TempPathFactory
) -> Iterator[dict[str, tuple[object, Path]]]:
    """Every case run once, two at a time (each is a whole interpreter)."""
    jobs = {}
    with concurrent.futures.ThreadPoolExecutor(max_workers=2) as pool:
        for case in CASES:
            out = tmp_path_factory.mktemp("out")
            cwd = tmp_path_factory.mktemp("cwd")
            jobs[case.name] = (pool.submit(run, _argv(case, files, out), cwd=cwd), out)
        yield {name: (job.result(), out) for name, (job, out) in jobs.items()}


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_a_hostile_input_gets_the_documented_ending(
    case: Case, results: dict[str, tuple[object, Path]]
) -> None:
    result, out = results[case.name]
    check(result, case.code, *case.words)  # type: ignore[arg-type]
    assert leftovers(out) == [], "a failed write left a temporary file"
    if case.code != 0:
        written = [p for p in out.rglob("*") if p.is_file()]
        assert written == [], f"a failed command wrote {written}"


# -- Ctrl-C at any moment ---------------------------------------------------------------

WALL_CLOCK_RUN = """
[system]
duration_s = 120.0
[[forms]]
id = "plate"
shape = { kind = "flat_patch", n_u = 6, n_v = 6, size_m = [0.2, 0.2] }
[[tools]]
name = "hand"
tool = { kind = "push", size_m = 0.04 }
forms = ["plate"]
[[scripted]]
name = "script"
rate_hz = 50.0
waypoints = [
    { t_s = 0.0, position_m = [0.0, 0.0, 0.02] },
    { t_s = 60.0, position_m = [0.0, 0.0, -0.004] },
]
"""


@pytest.mark.parametrize(
    ("moment", "argv", "after_s"),
    [
        ("while importing", ("launch", "{run}"), 0.35),
        ("while the run runs", ("launch", "{run}", "--record", "{out}/r.mcap"), 6.0),
        (
            "while exporting every format",
            ("export", "{form}", "-f", "all", "--out-dir", "{out}"),
            2.5,
        ),
    ],
)
def test_ctrl_c_at_any_moment_is_130_and_one_line(
    moment: str, argv: tuple[str, ...], after_s: float, files: dict[str, Path], tmp_path: Path
) -> None:
    run_file = tmp_path / "run.toml"
    run_file.write_text(WALL_CLOCK_RUN, encoding="utf-8")
    out = tmp_path / "out"
    out.mkdir()
    values = {"run": str(run_file), "out": str(out), "form": str(files["form.json"])}
    args = [re.sub(r"\{([^}]+)\}", lambda m: values[m.group(1)], a) for a in argv]
    result = run(args, cwd=tmp_path, interrupt_after_s=after_s)
    if result.code == 0 and moment.startswith("while exporting"):
        # it finished before the Ctrl-C came: then every file is there, whole
        assert len([p for p in out.iterdir() if p.is_file()]) >= 5
        return
    check(result, 130)
    assert result.err.strip().splitlines()[-1] == "visurf: interrupted"
    assert leftovers(out) == []
    if moment.startswith("while exporting"):
        assert [p for p in out.iterdir() if p.is_file()] == []  # all files or none
    if moment == "while the run runs":
        from visurf.recording import recording_info

        assert recording_info(out / "r.mcap").messages > 0  # closed, readable


# A Ctrl-C that lands inside a third-party import is lost or garbled there (importlib's
# module-lock callback swallows it and the run then goes on to exit 0; numba turns it into
# an ImportError or a RuntimeError; found at 0.35-0.38 s into `visurf launch`, where the
# command modules load numba). So the start-up handler stays until the arguments are parsed.
CTRL_C_IN_IMPORTS = """
import os, signal, sys, time
import visurf.__main__ as script
import visurf.cli as cli

build = cli.build_parser

def interrupted_while_importing():
    try:  # a package that loses a Ctrl-C while it loads, as importlib's lock callback does
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.2)
    except BaseException:
        pass
    return build()

cli.build_parser = interrupted_while_importing
sys.argv = ["visurf", "launch", sys.argv[1]]
script.entry()
"""


def test_ctrl_c_while_the_command_modules_load_ends_at_once(tmp_path: Path) -> None:
    import subprocess
    import sys

    run_file = tmp_path / "run.toml"
    run_file.write_text(WALL_CLOCK_RUN.replace("t_s = 60.0", "t_s = 1.0"), encoding="utf-8")
    done = subprocess.run(
        [sys.executable, "-c", CTRL_C_IN_IMPORTS, str(run_file)],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=tmp_path,
    )
    assert done.returncode == 130, done.stderr
    assert done.stderr.strip().splitlines() == ["visurf: interrupted"]
    assert done.stdout == ""  # the run never started


EDS = Path(__file__).resolve().parents[1] / "data" / "eds" / "cia404_ft_sensor.eds"


def test_a_reader_that_goes_away_ends_the_command_quietly(tmp_path: Path) -> None:
    # `visurf can eds check X | head -1`: the reader has gone before the report is written
    import os
    import subprocess
    import sys

    read_end, write_end = os.pipe()
    os.close(read_end)
    try:
        done = subprocess.run(
            [sys.executable, "-m", "visurf", "can", "eds", "check", str(EDS)],
            stdout=write_end,
            stderr=subprocess.PIPE,
            text=True,
            timeout=60,
            cwd=tmp_path,
        )
    finally:
        os.close(write_end)
    assert done.returncode == 141  # as the shell reports a program ended by SIGPIPE
    assert done.stderr == ""
