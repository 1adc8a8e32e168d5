"""Codec, MCAP recording, truncated-recording recovery, the recorder node."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from visurf import names
from visurf.actors import ActorSystem, SimClock
from visurf.errors import RecordingError
from visurf.forms import BSplineSurface, flat_patch, form_json
from visurf.messages import Contact, DeformRequest, FormState, Pose
from visurf.recording import (
    MessageCodec,
    RecorderActor,
    RecordingReader,
    RecordingWriter,
    format_recording_info,
    read_recording,
    recording_info,
)
from visurf.tools import CurvingSpec, PushSpec


def test_codec_round_trips_every_field_exactly() -> None:
    codec = MessageCodec()
    form = flat_patch(5, 4, size_m=(0.3, 0.1))
    msgs = [
        FormState(0.1 + 0.2, "plate", 7, form, ((0.25, 0.5), (1 / 3, 2 / 3))),
        DeformRequest(1e-9, "plate", PushSpec(size_m=0.02), (0.1, -0.2, 3e-5), seq=4),
        DeformRequest(0.5, "plate", CurvingSpec(radius_m=1 / 3, face="cylinder"), (0.0, 0.0, 0.0)),
        Contact(2.5, "hand", "plate", True, 0.001, (0.0, 0.0, 1.0), (1.0, 2.0, 3.0), (0, 0, 2.0)),
    ]
    for m in msgs:
        back = codec.decode(type(m).__name__, codec.encode(m))
        assert back == m
        assert codec.decode_wire(codec.encode_wire(m)) == m  # the MessagePack envelope too
    assert codec.decode("FormState", codec.encode(msgs[0])).form == form


def test_codec_rejects_bad_data_clearly() -> None:
    codec = MessageCodec()
    with pytest.raises(RecordingError, match="unknown message type 'Nope'"):
        codec.decode("Nope", b"{}")
    with pytest.raises(
        RecordingError,
        match=r"Pose: \$\.position_m: expected an array of 3 numbers, got \[1, 2\]",
    ):
        codec.decode("Pose", b'{"stamp_s": 0, "position_m": [1, 2]}')
    with pytest.raises(RecordingError, match=r"\$\.x: unknown field \(allowed here: stamp_s"):
        codec.decode("Pose", b'{"stamp_s": 0, "position_m": [1, 2, 3], "x": 1}')
    with pytest.raises(RecordingError, match=r"cannot encode Pose: \$\.stamp_s is nan"):
        codec.encode(Pose(float("nan"), (0.0, 0.0, 0.0)))
    bad_tool = (
        b'{"stamp_s":0,"form_id":"p","tool":{"kind":"push","size_m":"x"},"position_m":[0,0,0]}'
    )
    with pytest.raises(
        RecordingError, match=r"\$\.tool\.size_m: expected a number > 0 and <= 10, got \"x\""
    ):
        codec.decode("DeformRequest", bad_tool)
    with pytest.raises(RecordingError, match=r"\$\.tool: unknown tool kind 'pus'"):
        codec.decode("DeformRequest", bad_tool.replace(b'"push"', b'"pus"'))


def test_schema_describes_fields() -> None:
    schema = MessageCodec().schema(Pose)
    assert schema["title"] == "Pose"
    assert schema["required"] == ["stamp_s", "position_m"]
    assert schema["properties"]["position_m"]["minItems"] == 3


def write_sample(path: Path, n: int = 300) -> None:
    with RecordingWriter(path, flush_interval_s=0.01) as w:
        w.write(names.form_state("plate"), FormState(0.0, "plate", 0, flat_patch(4, 4)), 0.0)
        for i in range(n):
            w.write(names.POSE, Pose(i * 0.001, (i * 1e-3, 0.0, 0.0)), i * 0.001)


def test_recording_is_standard_mcap_with_json_schemas(tmp_path: Path) -> None:
    path = tmp_path / "r.mcap"
    write_sample(path)
    with open(path, "rb") as fh:  # the mcap library's own reader opens it
        reader = make_reader(fh)
        summary = reader.get_summary()
        assert summary is not None
        schemas = {s.name: s for s in summary.schemas.values()}
        assert schemas["Pose"].encoding == "jsonschema"
        assert json.loads(schemas["Pose"].data)["title"] == "Pose"
        assert {c.message_encoding for c in summary.channels.values()} == {"json"}
        assert summary.statistics is not None and summary.statistics.message_count == 301
    msgs, reader2 = read_recording(path)
    assert not reader2.truncated
    assert [m.message.position_m[0] for m in msgs[1:4]] == [0.0, 0.001, 0.002]
    info = recording_info(path)
    assert [(t.topic, t.count) for t in info.topics] == [
        ("/device/pose", 300),
        ("/forms/plate/state", 1),
    ]
    assert info.topics[0].rate_hz == pytest.approx(1000.0)
    assert "/device/pose" in format_recording_info(info)


def test_truncated_recording_reads_up_to_last_complete_chunk(tmp_path: Path) -> None:
    path = tmp_path / "r.mcap"
    write_sample(path, n=2000)
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    reader = RecordingReader(cut)
    msgs = list(reader)
    assert reader.truncated
    assert "truncated" in reader.note and f"read {len(msgs)} messages" in reader.note
    assert 200 < len(msgs) < 2001
    # what was read is exactly the start of the recording, in order
    stamps = [m.message.stamp_s for m in msgs[1:]]
    assert stamps == [i * 0.001 for i in range(len(stamps))]
    assert recording_info(cut).truncated


def test_unreadable_files_raise_recording_error(tmp_path: Path) -> None:
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"this is not an mcap file at all")
    with pytest.raises(RecordingError, match="not a readable MCAP"):
        list(RecordingReader(bad))
    with pytest.raises(RecordingError, match=r"missing\.mcap: cannot read recording: no such file"):
        RecordingReader(tmp_path / "missing.mcap")
    with pytest.raises(RecordingError, match="is a folder, not a recording"):
        RecordingReader(tmp_path)


async def test_recorder_node_records_topics_and_closes(tmp_path: Path) -> None:
    path = tmp_path / "rec.mcap"
    clock = SimClock()
    async with ActorSystem(clock=clock, auto_advance=True) as system:
        rec = RecorderActor(path, topics=(names.POSE,), flush_interval_s=0.01)
        system.spawn(rec)
        await system.wait_idle()
        for i in range(50):
            system.bus.publish(names.POSE, Pose(clock.now_s(), (float(i), 0.0, 0.0)))
            system.bus.publish(names.Topic("/other", Contact), Contact(0.0, "x"))
            await clock.sleep(0.001)
        await system.wait_idle()
    msgs, reader = read_recording(path)  # closed cleanly: not truncated
    assert not reader.truncated
    assert [m.message.position_m[0] for m in msgs] == [float(i) for i in range(50)]
    assert {m.topic for m in msgs} == {"/device/pose"}
    assert rec.dropped_messages == 0


def test_unknown_message_types_are_skipped_not_fatal(tmp_path: Path) -> None:
    from dataclasses import dataclass

    @dataclass(frozen=True)
    class Custom:
        x: float

    path = tmp_path / "r.mcap"
    with RecordingWriter(path) as w:
        w.write(names.Topic("/custom", Custom), Custom(1.0), 0.0)
        w.write(names.POSE, Pose(0.0, (0.0, 0.0, 0.0)), 0.0)
        assert w.skipped == 1
    msgs, reader = read_recording(path)
    assert [m.topic for m in msgs] == ["/device/pose"] and not reader.truncated


def test_a_form_state_encodes_to_the_same_bytes_whoever_made_the_form_text() -> None:
    """A form's JSON text, made once per value (maybe by a deform worker), is spliced in as is."""
    codec = MessageCodec()
    form = flat_patch(9, 7)
    net = np.array(form.control_points)
    net[..., 2] = 0.1 * np.sin(np.arange(net[..., 2].size)).reshape(net.shape[:2])
    form = form.with_control_points(net)
    state = FormState(1.5, "plate", 3, form, ((0.1, 0.2), (0.3, 0.4)), 1e-9)
    fresh = codec.encode(state)
    assert json.loads(fresh) == {
        "stamp_s": 1.5,
        "form_id": "plate",
        "version": 3,
        "form": form.to_dict(),
        "region": [[0.1, 0.2], [0.3, 0.4]],
        "compaction_tol_m": 1e-9,
    }
    assert form_json(form).encode() in fresh  # the form's text, made once, is the field
    twin = BSplineSurface(form.degree, form.knots, form.control_points)
    form_json(twin, form_json(form))  # the text made elsewhere, handed over
    assert codec.encode(FormState(1.5, "plate", 3, twin, state.region, 1e-9)) == fresh
    assert codec.decode("FormState", fresh).form == form
    # the handed-over text is what goes in (here one with spaces, to see it)
    spaced = BSplineSurface(form.degree, form.knots, form.control_points)
    form_json(spaced, json.dumps(form.to_dict()))
    out = codec.encode(FormState(1.5, "plate", 3, spaced, state.region, 1e-9))
    assert json.dumps(form.to_dict()).encode() in out
    assert codec.decode("FormState", out).form == form
    # and the wire (MessagePack) carries the form's data, not its JSON text
    assert codec.decode_wire(codec.encode_wire(state)).form == form
