"""Typed names: a topic carries its message class, and a misspelled name cannot be used."""

from __future__ import annotations

from pathlib import Path

import pytest

from visurf import names
from visurf.actors import ActorSystem
from visurf.forms import flat_patch
from visurf.messages import FormState, Pose
from visurf.recording import RecordingWriter


def test_the_declared_names() -> None:
    assert names.form_state("plate") == names.Topic("/forms/plate/state", FormState)
    assert names.form_deform_service("plate").name == "/forms/plate/deform"
    assert names.hardness("plate").name == "/forms/plate/hardness_n"
    assert names.stiffness("hand").name == "/hand/stiffness_n_per_m"
    assert names.form_node("plate") == "form:plate"
    assert names.POSE.msg_type is Pose
    with pytest.raises(ValueError, match="without '/'"):
        names.form_state("a/b")


def test_a_name_from_outside_resolves_to_its_declared_topic_or_is_refused() -> None:
    assert names.topic("/device/pose") is names.POSE
    assert names.topic("/forms/lid/rejected") == names.form_rejected("lid")
    with pytest.raises(ValueError, match=r"no topic named '/form/s/state'; did you mean"):
        names.topic("/form/s/state")
    with pytest.raises(ValueError, match="/device/pose"):
        names.topic("/device/psoe")


async def test_publishing_a_message_on_the_wrong_topic_fails(system: ActorSystem) -> None:
    state = FormState(0.0, "s", 1, flat_patch(4, 4))
    with pytest.raises(TypeError, match="carries Pose, got FormState"):
        system.bus.publish(names.POSE, state)  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="Topic objects"):
        system.bus.publish("/form/s/state", state)  # type: ignore[arg-type]
    system.bus.publish(names.form_state("s"), state)
    assert system.bus.get(names.form_state("s")) is not None


def test_recording_on_a_misspelled_or_wrong_topic_fails(tmp_path: Path) -> None:
    state = FormState(0.0, "s", 1, flat_patch(4, 4))
    with RecordingWriter(tmp_path / "r.mcap") as rec:
        with pytest.raises(TypeError, match="Topic objects"):
            rec.write("/form/s/state", state, 0.0)  # type: ignore[arg-type]
        with pytest.raises(TypeError, match="carries Pose, got FormState"):
            rec.write(names.POSE, state, 0.0)  # type: ignore[arg-type]
        rec.write(names.form_state("s"), state, 0.0)
        assert rec.messages_written == 1
