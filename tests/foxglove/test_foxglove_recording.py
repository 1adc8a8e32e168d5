"""Foxglove's schemas in a recording: beside visurf's own channels, decodable, listed, ignored by replay."""

from __future__ import annotations

import asyncio
from pathlib import Path
from typing import Any

import pytest
from foxglove_helpers import decoder
from mcap.reader import make_reader

from visurf.actors import SimClock
from visurf.cli import main
from visurf.foxglove import FRAME_TOOL, TOPIC_TF, TOPIC_TOOL, form_topic, net_topic
from visurf.launch import load_launch, run_launch
from visurf.recording import read_recording, recording_info, replay_file

REPO = Path(__file__).resolve().parents[2]
CONFIG = REPO / "configs" / "launch" / "push_trowel_curving.toml"


def with_foxglove_recording(tmp: Path) -> Path:
    """The push-trowel-curving launch file, recording with the Foxglove switch on."""
    text = CONFIG.read_text(encoding="utf-8")
    config = tmp / "fox.toml"
    config.write_text(
        text + '\n[record]\npath = "unused.mcap"\nfoxglove = true\n', encoding="utf-8"
    )
    return config


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Any]:
    tmp = tmp_path_factory.mktemp("foxrec")
    rec = tmp / "run.mcap"
    spec = load_launch(with_foxglove_recording(tmp))
    result = asyncio.run(run_launch(spec, clock=SimClock(), record_path=str(rec)))
    assert result.reason == "done" and result.problem() is None
    return rec, result


def test_the_mcap_reader_finds_foxglove_schemas_and_decodes_a_scene_update(
    recording: tuple[Path, Any],
) -> None:
    rec, result = recording
    with open(rec, "rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        assert summary is not None
        channels = {c.topic: c for c in summary.channels.values()}
        schemas = summary.schemas
        fox = {t: c for t, c in channels.items() if t.startswith("/foxglove/")}
        assert {form_topic("plate"), net_topic("plate"), TOPIC_TF, TOPIC_TOOL} <= set(fox)
        for channel in fox.values():
            schema = schemas[channel.schema_id]
            assert channel.message_encoding == "protobuf" and schema.encoding == "protobuf"
        names = {schemas[c.schema_id].name for c in fox.values()}
        assert {"foxglove.SceneUpdate", "foxglove.FrameTransforms"} <= names
        # visurf's own channels are still JSON with a JSON schema
        assert channels["/forms/plate/state"].message_encoding == "json"
        assert schemas[channels["/forms/plate/state"].schema_id].encoding == "jsonschema"
        last = None
        for schema, _channel, message in reader.iter_messages(topics=[form_topic("plate")]):
            last = (schema, message)
    assert last is not None
    schema, message = last
    update = decoder(schema.name, schema.data)(message.data)
    (entity,) = update.entities
    assert entity.id == "form/plate" and entity.models[0].media_type == "model/gltf-binary"
    assert len(entity.models[0].data) > 10_000
    # the last scene frame shows the final form: its bounds reach the curving tool's dimple
    final = result.forms["plate"]
    assert final.version == 6
    with open(rec, "rb") as fh:
        tool = [m for _s, _c, m in make_reader(fh).iter_messages(topics=[TOPIC_TOOL])]
    tool_schema = schemas[channels[TOPIC_TOOL].schema_id]
    tools = [decoder(tool_schema.name, tool_schema.data)(m.data).entities[0] for m in tool]
    assert [t.frame_id for t in tools] == [FRAME_TOOL] * len(tools)
    kinds = [{kv.key: kv.value for kv in t.metadata}["kind"] for t in tools]
    assert kinds == ["trowel", "curving"]  # the switch is restored from the deform requests


def test_visurf_reads_its_own_channels_lists_the_others_and_replays(
    recording: tuple[Path, Any], capsys: pytest.CaptureFixture[str]
) -> None:
    rec, result = recording
    records, reader = read_recording(rec)
    assert records and not any(r.topic.startswith("/foxglove/") for r in records)
    assert form_topic("plate") in reader.other_topics
    info = recording_info(rec)
    by_topic = {t.topic: t for t in info.topics}
    assert by_topic[form_topic("plate")].type_name == "foxglove.SceneUpdate"
    assert by_topic[form_topic("plate")].encoding == "protobuf"
    assert main(["info", str(rec)]) == 0
    out = capsys.readouterr().out
    line = next(ln for ln in out.splitlines() if ln.startswith(form_topic("plate") + " "))
    assert "foxglove.SceneUpdate" in line and line.endswith("protobuf")
    assert "/forms/plate/state" in out
    _report, replayed = asyncio.run(replay_file(rec))
    assert replayed["plate"].form == result.forms["plate"].form
