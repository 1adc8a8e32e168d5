"""``visurf plot``: PNGs whose axes say what they show and whose curves follow the recording."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from cli_helpers import assert_one_line_error, run_cli
from matplotlib.colors import to_rgb
from PIL import Image

from visurf import names
from visurf.cli import EXIT_USAGE
from visurf.cli._plot import FORCE_COLOR, HARDNESS_COLOR, figure, session_from_recording
from visurf.forms import flat_patch
from visurf.messages import Contact, DeformRejected, DeviceStatus, ForceCommand, FormState
from visurf.recording import RecordingWriter

T0 = 100.0  # the recording's clock starts anywhere: the plots start at 0


def force_n(t: float) -> float:
    """A triangle wave between 0 and 3 N with a 2 s period."""
    return 3.0 * (1.0 - abs((t % 2.0) - 1.0))


@pytest.fixture
def recording(tmp_path: Path) -> Path:
    path = tmp_path / "session.mcap"
    plate = flat_patch(4, 4, size_m=(0.2, 0.2))
    with RecordingWriter(path) as w:
        w.write_parameters(T0, {"/forms/plate/hardness_n": 2.0, "/hand/stiffness_n_per_m": 1e3})
        for k in range(601):  # 6 s at 100 Hz
            t = k / 100.0
            w.write(names.FORCE, ForceCommand(T0 + t, (0.0, 0.0, force_n(t))), T0 + t)
            depth = 0.001 * force_n(t)
            contact = Contact(
                T0 + t, "hand", "plate", depth > 0, depth, resisting_force_n=(0, 0, 1)
            )
            w.write(names.CONTACT, contact, T0 + t)
            status = DeviceStatus(T0 + t, "enabled", cycle_hz=250.0 - 10.0 * (t > 3.0),
                                  skipped_cycles=int(t))  # fmt: skip
            w.write(names.STATUS, status, T0 + t)
            if k % 50 == 0:
                w.write(
                    names.form_state("plate"), FormState(T0 + t, "plate", k // 50, plate), T0 + t
                )
            if k == 350:
                w.write(
                    names.form_rejected("plate"), DeformRejected(T0 + t, "plate", 9, "no"), T0 + t
                )
        w.write_parameters(
            T0 + 4.0, {"/forms/plate/hardness_n": 2.5, "/hand/stiffness_n_per_m": 1e3}
        )
    return path


def test_the_session_holds_the_recorded_series(recording: Path) -> None:
    s = session_from_recording(recording)
    assert s.duration_s == pytest.approx(6.0)
    assert s.force.t_s[0] == 0.0 and len(s.force.t_s) == 601
    assert np.allclose(s.force.values, [force_n(t) for t in s.force.t_s])
    assert np.allclose(s.penetration.values, [force_n(t) for t in s.penetration.t_s])  # mm
    assert s.hardness["plate"].values == [2.0, 2.5, 2.5]
    assert s.hardness["plate"].t_s == [0.0, 4.0, 6.0]
    assert s.loop_hz.values[0] == 250.0 and s.loop_hz.values[-1] == 240.0
    assert s.skipped.values[-1] == 6.0
    assert s.deformations["plate"].values[-1] == 12.0
    assert s.rejected["plate"].values == [1.0]


def test_plot_writes_pngs_with_axes_that_name_what_they_show(
    recording: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "plots"
    code, stdout, _ = run_cli(capsys, "plot", str(recording), "--out", str(out))
    assert code == 0 and "6.0 s of session" in stdout
    for name in ("session", "force", "penetration", "loop", "deformations"):
        with Image.open(out / f"{name}.png") as img:
            assert img.format == "PNG" and img.size[0] == 800
    fig = figure(session_from_recording(recording))
    axes = fig.axes
    titles = [ax.get_title() for ax in axes]
    assert titles[:4] == [
        "Force and hardness",
        "Penetration",
        "Loop rate and skipped cycles",
        "Deformations",
    ]
    assert [ax.get_ylabel() for ax in axes[:4]] == ["force (N)", "depth (mm)", "rate (Hz)", "count"]
    assert all(ax.get_xlabel() == "time (s)" for ax in axes[:4])
    assert axes[4].get_ylabel() == "skipped cycles"  # the loop panel's second axis
    labels = [t.get_text() for t in axes[0].get_legend().get_texts()]
    assert labels == ["force on the hand", "contact force", "hardness (plate)"]


def _pixels_near(img: np.ndarray, xy: np.ndarray, color: str, radius: int = 3) -> bool:
    """Whether ``img`` has a pixel of ``color`` within ``radius`` of display point ``xy``."""
    h = img.shape[0]
    col, row = round(xy[0]), round(h - xy[1])
    window = img[row - radius : row + radius + 1, col - radius : col + radius + 1, :3].astype(float)
    target = np.array(to_rgb(color)) * 255.0
    return bool((np.abs(window - target).max(axis=2) < 40).any())


def test_the_force_curve_and_the_hardness_are_drawn_where_the_data_are(
    recording: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "plots"
    assert run_cli(capsys, "plot", str(recording), "--out", str(out))[0] == 0
    fig = figure(session_from_recording(recording), ("force",))
    fig.canvas.draw()  # the same layout as the file
    (ax, *_) = fig.axes
    img = np.asarray(Image.open(out / "force.png").convert("RGB"))
    assert img.shape[1::-1] == fig.canvas.get_width_height()
    for t in (0.5, 1.0, 1.7, 2.9, 4.25, 5.5):
        assert _pixels_near(img, ax.transData.transform((t, force_n(t))), FORCE_COLOR), t
        # and not where the data are not
        wrong = (force_n(t) + 1.5) % 3.0
        assert not _pixels_near(img, ax.transData.transform((t, wrong)), FORCE_COLOR, 1), t
    assert _pixels_near(img, ax.transData.transform((2.0, 2.0)), HARDNESS_COLOR)
    # after the change at 4 s (clear of the legend, upper right)
    assert _pixels_near(img, ax.transData.transform((4.2, 2.5)), HARDNESS_COLOR)
    assert not _pixels_near(img, ax.transData.transform((4.2, 2.0)), HARDNESS_COLOR, 1)


def test_plot_of_a_missing_file_is_one_line(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    code, _, err = run_cli(capsys, "plot", str(tmp_path / "none.mcap"))
    assert code == EXIT_USAGE
    assert_one_line_error(err, "none.mcap")
