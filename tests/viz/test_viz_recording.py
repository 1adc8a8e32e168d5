"""viz consumes messages only, so a recording draws exactly like the live stream."""

from __future__ import annotations

from pathlib import Path

from viz_helpers import bumped, changed

from visurf import names
from visurf.drawing import ViewModel
from visurf.messages import Contact, ForceCommand, FormState, Pose, SelectTool
from visurf.recording import RecordingWriter, read_recording
from visurf.tools import CurvingSpec

#: A tool switch is told to a tool actor, not published; the test records it on a
#: topic of its own so that the file carries it as the live stream does.
SELECT = names.Topic("/tool/select", SelectTool)


def test_a_recorded_session_renders_like_the_live_one(renderer, view, tmp_path: Path) -> None:
    live = [
        (names.form_state("s"), FormState(0.0, "s", 1, bumped(), ((0.3, 0.7), (0.3, 0.7)))),
        (SELECT, SelectTool(0.1, CurvingSpec(radius_m=0.02, face="sphere"))),
        (names.POSE, Pose(0.2, (0.02, 0.0, 0.04))),
        (names.CONTACT, Contact(0.2, "t", "s", True, 0.001, point_m=(0.0, 0.0, 0.03))),
        (names.FORCE, ForceCommand(0.2, force_n=(0.0, 0.0, 3.0))),
    ]
    path = tmp_path / "session.mcap"
    with RecordingWriter(path) as rec:
        for k, (topic, msg) in enumerate(live):
            rec.write(topic, msg, 0.1 * k)  # type: ignore[arg-type]
    recorded, _reader = read_recording(path)
    assert len(recorded) == len(live)

    from_live, from_file = ViewModel(hardness_n=4.0), ViewModel(hardness_n=4.0)
    from_live.consume_all(msg for _, msg in live)
    from_file.consume_all(r.message for r in recorded)
    a = renderer.render(from_live)
    b = renderer.render(from_file)
    assert changed(a, b, tol=2).sum() == 0
    assert view.tool.visible and view.arrow.visible  # tool and force came through the file
