"""The ``visurf`` command: help everywhere, exit codes, one-line errors."""

from __future__ import annotations

import argparse
from pathlib import Path

import pytest
from cli_helpers import assert_one_line_error, run_cli

from visurf import names
from visurf.cli import EXIT_FAILED, EXIT_INTERRUPTED, EXIT_USAGE, build_parser
from visurf.forms import flat_patch
from visurf.messages import FormState
from visurf.recording import RecordingWriter


def _commands() -> list[str]:
    parser = build_parser()
    (sub,) = (a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return sorted(sub.choices)


def test_the_issue_s_subcommands_are_all_there() -> None:
    assert {"demo", "launch", "record", "replay", "render", "export", "info"} <= set(_commands())


@pytest.mark.parametrize("command", _commands())
def test_help_everywhere(capsys: pytest.CaptureFixture[str], command: str) -> None:
    code, out, _ = run_cli(capsys, command, "--help")
    assert code == 0
    assert out.startswith(f"usage: visurf {command}")


def test_top_level_help_lists_the_commands(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run_cli(capsys, "--help")
    assert code == 0
    for command in ("demo", "render", "export"):
        assert command in out


def test_unknown_command_is_a_usage_error(capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run_cli(capsys, "sculpt")
    assert code == EXIT_USAGE
    assert_one_line_error(err, "sculpt")


def test_a_missing_file_is_one_line_and_exit_2(
    capsys: pytest.CaptureFixture[str], tmp_path
) -> None:  # type: ignore[no-untyped-def]
    code, _, err = run_cli(capsys, "render", str(tmp_path / "nope.json"), "--out", "x.png")
    assert code == EXIT_USAGE
    assert_one_line_error(err, "nope.json")


def test_ctrl_c_in_a_command_exits_130_without_traceback(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch, tmp_path
) -> None:  # type: ignore[no-untyped-def]
    import visurf.cli._export as export_cmd

    def interrupted(form_path, form_id):  # type: ignore[no-untyped-def]
        raise KeyboardInterrupt

    monkeypatch.setattr(export_cmd, "load_export_form", interrupted)
    code, _, err = run_cli(
        capsys, "export", "plate.json", "--format", "obj", "--out-dir", str(tmp_path)
    )
    assert code == EXIT_INTERRUPTED
    assert "Traceback" not in err and "interrupted" in err


def test_a_replay_that_does_not_reproduce_the_recording_fails_with_one_line(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    """A recording whose last form state no replay can reach: exit 1, the form named."""
    path = tmp_path / "edited.mcap"
    with RecordingWriter(path) as rec:
        rec.write(names.form_state("plate"), FormState(0.0, "plate", 0, flat_patch(6, 6)), 0.0)
        lifted = flat_patch(6, 6, center_m=(0.0, 0.0, 0.01))  # no request in between
        rec.write(names.form_state("plate"), FormState(1.0, "plate", 1, lifted), 1.0)
    code, out, err = run_cli(capsys, "replay", str(path))
    assert code == EXIT_FAILED
    assert "DIFFERS" in out
    assert_one_line_error(err, "plate", "does not reproduce")
