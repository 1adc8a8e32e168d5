"""Generated command lines: every subcommand, its own options, hostile values, as subprocesses.

The corpus (``test_hostile_inputs``) holds the cases of the issue by hand;
here hypothesis draws command lines from each subcommand's real options
(read from the parser, so a new subcommand or option is fuzzed without a
change here) with values a hostile user would type: NaN, infinities, huge and
negative numbers, empty and very long strings, paths to devices, FIFOs,
folders, garbage and the good files. Each runs as ``python -m visurf`` with a
timeout; what must hold is what the README promises: exit 0, 1 or 2 (never a
traceback, never a signal, never a hang), and a failure ends in one line that
starts with ``visurf``. A few draws are valid commands: they run (on small
scripted launch files) and must then succeed or fail cleanly too.

``VISURF_CLI_FUZZ_EXAMPLES`` sets the command lines drawn (default 24: about
a minute); a long run::

    VISURF_CLI_FUZZ_EXAMPLES=2000 .venv/bin/python -m pytest tests/cli/test_hostile_argv.py
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

import pytest
from hostile import check, leftovers, make_files, run
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from visurf.cli import EXIT_FAILED, EXIT_OK, EXIT_USAGE, build_parser

FUZZ_EXAMPLES = int(os.environ.get("VISURF_CLI_FUZZ_EXAMPLES", "24"))

#: Values typed where a number, a name or a path is expected.
WORDS = [
    "nan", "-nan", "inf", "-inf", "1e309", "-1", "0", "1e-300", "1e9", "0x10", "3.5",
    "", " ", "x" * 300, "é\u202eabc", "--", "-", "/", "a:b", "800x600", "0x0", "99999x99999",
]  # fmt: skip
#: Files of the hostile corpus (and good ones) given as paths.
FILES = [
    "garbage.toml", "utf16.toml", "deep.yaml", "fifo.toml", "folder.toml", "big.toml",
    "bomb.yaml", "form.json", "form_nan.json", "form_deep.json", "recording_deep.mcap",
    "recording_garbage.mcap", "good.toml", "capped.toml", "a_file",
]  # fmt: skip
SYSTEM_PATHS = ["/dev/zero", "/dev/full", "/proc/self/mem", "/proc/version", "/no/such/file"]


def _leaves(
    parser: argparse.ArgumentParser, words: tuple[str, ...] = ()
) -> dict[tuple[str, ...], argparse.ArgumentParser]:
    """Every command a user can type (``("can", "sdo", "get")``), with its parser."""
    subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    if not subs:
        return {words: parser}
    return {
        leaf: leaf_parser
        for name, child in subs[0].choices.items()
        for leaf, leaf_parser in _leaves(child, (*words, name)).items()
    }


COMMANDS = _leaves(build_parser())
#: Options never drawn: --debug shows tracebacks (as it says); a dump's --duration
#: may be a day long (as asked), so a dump keeps the one given below.
NOT_DRAWN = {"-h", "--help", "--debug"}
NOT_DRAWN_IN = {("can", "dump"): {"--duration"}}
#: What a command line starts with, so that a valid one is a short job: the demo
#: on a small launch file, the CAN tools on a fresh virtual bus that none answers.
_PREFIX = {
    ("demo",): lambda files, out: ["--config", str(files["good.toml"]), "--out", str(out / "d")],
    ("can", "dump"): lambda files, out: ["--duration", "0.5"],
}


def _options(command: tuple[str, ...]) -> list[str]:
    skip = NOT_DRAWN | NOT_DRAWN_IN.get(command, set())
    return [
        option
        for action in COMMANDS[command]._actions
        for option in action.option_strings
        if option not in skip
    ]


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    return make_files(tmp_path_factory.mktemp("hostile-argv"))


@st.composite
def command_lines(draw: st.DrawFn, files: dict[str, Path], out: Path) -> list[str]:
    command = draw(st.sampled_from(sorted(COMMANDS)))
    value = st.one_of(
        st.sampled_from(WORDS),
        st.sampled_from(FILES).map(lambda f: str(files[f])),
        st.sampled_from(SYSTEM_PATHS),
        st.sampled_from(["x.png", "x.gif", "x.obj", "r.mcap", "f.json", "d"]).map(
            lambda f: str(out / f)
        ),
        st.floats().map(repr),
        st.integers(-(2**66), 2**66).map(str),
    )
    argv = list(command)
    if command[0] == "can":  # a bus of its own (the drawn options may replace it)
        argv += ["-i", "virtual", "-c", f"fuzz-{out.name}"]
    argv += _PREFIX.get(command, lambda files, out: [])(files, out)
    options = _options(command)
    for _ in range(draw(st.integers(0, 4))):
        if options and draw(st.booleans()):
            argv.append(draw(st.sampled_from(options)))
        argv.append(draw(value))
    return argv


@settings(
    max_examples=FUZZ_EXAMPLES,
    deadline=None,
    derandomize=True,  # CI runs the same bounded corpus every time
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(data=st.data())
def test_a_generated_command_line_ends_as_documented(
    data: st.DataObject, files: dict[str, Path], tmp_path_factory: pytest.TempPathFactory
) -> None:
    out = tmp_path_factory.mktemp("out")
    argv = data.draw(command_lines(files, out))
    result = run(argv, cwd=out)
    assert result.code in (EXIT_OK, EXIT_FAILED, EXIT_USAGE), result.describe()
    check(result, result.code)
    assert leftovers(out) == [], f"a temporary file was left: {result.describe()}"


def test_every_subcommand_is_fuzzed() -> None:
    """The draws cover each command (a parser change cannot leave one out)."""
    tops = {command[0] for command in COMMANDS}
    assert {"demo", "launch", "record", "replay", "info", "render", "export"} <= tops
    assert ("can", "sdo", "get") in COMMANDS  # nested commands are walked into
    bare = [c for c in COMMANDS if not _options(c) and not COMMANDS[c]._get_positional_actions()]
    assert bare == [], f"commands with nothing to draw: {bare}"
