"""``visurf render``: a form file and a recording to PNG, a recording to GIF, headless."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from cli_helpers import (
    Sculpted,
    assert_one_line_error,
    even_share,
    highlight_mask,
    image,
    run_cli,
    surface_mask,
)
from PIL import Image

from visurf.cli import EXIT_USAGE

SIZE = "320x240"


def test_form_file_renders_the_plate(
    capsys: pytest.CaptureFixture[str], sculpted: Sculpted, tmp_path: Path
) -> None:
    out = tmp_path / "flat.png"
    code, stdout, _ = run_cli(
        capsys, "render", str(sculpted.initial_path), "--out", str(out), "--size", SIZE
    )
    assert code == 0 and str(out) in stdout
    img = image(out)
    assert img.shape == (240, 320, 3)
    covered = surface_mask(img).mean()
    assert 0.25 < covered < 0.95  # the plate fills the view, framed, not cropped
    assert even_share(img) > 0.9  # a flat plate is shaded evenly
    assert not highlight_mask(img).any()  # nothing was deformed


def test_recording_renders_the_sculpted_end_state(
    capsys: pytest.CaptureFixture[str], sculpted: Sculpted, tmp_path: Path
) -> None:
    out = tmp_path / "end.png"
    code, _, _ = run_cli(
        capsys, "render", str(sculpted.recording), "--out", str(out), "--size", SIZE
    )
    assert code == 0
    img = image(out)
    assert surface_mask(img).mean() > 0.25
    # grooves, a dimple and a twist: light and shade across the plate, and the
    # last deformed region highlighted
    assert even_share(img) < 0.7
    assert highlight_mask(img).mean() > 0.01


def test_recording_animates_to_a_gif_thinned_to_frames(
    capsys: pytest.CaptureFixture[str], sculpted: Sculpted, tmp_path: Path
) -> None:
    out = tmp_path / "sculpt.gif"
    code, _, _ = run_cli(
        capsys,
        "render",
        str(sculpted.recording),
        "--out",
        str(out),
        "--size",
        "160x120",
        "--frames",
        "4",
    )
    assert code == 0
    with Image.open(out) as gif:
        assert gif.n_frames == 4 and gif.size == (160, 120)
        gif.seek(0)
        first = np.asarray(gif.convert("RGB"))
        gif.seek(3)
        last = np.asarray(gif.convert("RGB"))
    assert not highlight_mask(first).any()  # frame 1 is the flat plate
    changed = (np.abs(first.astype(int) - last.astype(int)) > 12).any(axis=2)
    assert changed.mean() > 0.02


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["--out", "x.jpg"], ["x.jpg", ".png"]),
        (["--out", "x.gif"], ["recording"]),
        (["--out", "x.png", "--elevation", "30"], ["--azimuth"]),
        (["--out", "x.png", "--size", "big"], ["WIDTHxHEIGHT"]),
        (["--out", "x.png", "--frames", "0"], ["frames"]),
    ],
)
def test_user_mistakes_are_one_line_exit_2(
    capsys: pytest.CaptureFixture[str], sculpted: Sculpted, args: list[str], words: list[str]
) -> None:
    code, _, err = run_cli(capsys, "render", str(sculpted.initial_path), *args)
    assert code == EXIT_USAGE
    assert_one_line_error(err, *words)


def test_a_form_missing_from_the_recording_is_named(
    capsys: pytest.CaptureFixture[str], sculpted: Sculpted, tmp_path: Path
) -> None:
    code, _, err = run_cli(
        capsys, "render", str(sculpted.recording), "--out", str(tmp_path / "a.png"), "--form", "lid"
    )
    assert code == EXIT_USAGE
    assert_one_line_error(err, "'lid'", "plate")
    assert not (tmp_path / "a.png").exists()


def test_a_broken_form_file_is_one_line(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "visurf.form"', encoding="utf-8")
    code, _, err = run_cli(capsys, "render", str(bad), "--out", str(tmp_path / "a.png"))
    assert code == EXIT_USAGE
    assert_one_line_error(err, "bad.json")
