"""The MessagePack encoding for a transport: type name and schema version, refusals named."""

from __future__ import annotations

import msgspec
import pytest

from visurf.errors import WireError
from visurf.forms import flat_patch
from visurf.messages import Contact, DeformRequest, FormState, Pose
from visurf.recording import MessageCodec, message_types
from visurf.tools import TrowelSpec


def test_every_message_type_round_trips_on_the_wire() -> None:
    codec = MessageCodec()
    assert {cls.__name__ for cls in message_types()} == set(codec.type_names())
    msgs = [
        Pose(0.1, (1.0, 2.0, 3.0), (0.0, 0.0, 0.0, 1.0)),
        FormState(2.0, "plate", 3, flat_patch(6, 5), ((0.1, 0.9), (0.2, 0.8))),
        DeformRequest(3.0, "plate", TrowelSpec(length_m=0.03), (0.0, 0.0, 0.01), seq=9),
    ]
    for msg in msgs:
        data = codec.encode_wire(msg)
        name, version, _fields = msgspec.msgpack.decode(data)
        assert (name, version) == (type(msg).__name__, type(msg).schema_version)
        assert codec.decode_wire(data, expected=type(msg)) == msg
    awkward = Pose(1 / 3, (0.1 + 0.2, -1e-300, 2.0**60))
    assert codec.decode_wire(codec.encode_wire(awkward)) == awkward  # binary doubles, exact


def test_an_unknown_type_another_version_or_an_unexpected_type_is_refused() -> None:
    codec = MessageCodec()
    pose = {"stamp_s": 0.0, "position_m": [0.0, 0.0, 0.0]}
    with pytest.raises(WireError, match="unknown type 'Teleport'"):
        codec.decode_wire(msgspec.msgpack.encode(("Teleport", 1, pose)))
    with pytest.raises(WireError, match="Pose of schema version 2: this ViSurf reads version 1"):
        codec.decode_wire(msgspec.msgpack.encode(("Pose", 2, pose)))
    with pytest.raises(WireError, match="refused a Contact: expected a Pose"):
        codec.decode_wire(codec.encode_wire(Contact(0.0, "hand")), expected=Pose)
    with pytest.raises(WireError, match="not a ViSurf envelope"):
        codec.decode_wire(b"\x93\x01")
    with pytest.raises(WireError, match=r"\$\.position_m: expected an array of 3 numbers"):
        codec.decode_wire(msgspec.msgpack.encode(("Pose", 1, {**pose, "position_m": [1.0]})))


def test_a_forms_data_is_checked_like_a_form_file_when_it_arrives() -> None:
    codec = MessageCodec()
    state = FormState(0.0, "plate", 1, flat_patch(4, 4))
    _name, _version, fields = msgspec.msgpack.decode(codec.encode_wire(state))
    fields["form"]["knots"][0][1] = 9.0  # no longer non-decreasing
    with pytest.raises(WireError, match=r"refused a FormState: \$\.form: .*knot"):
        codec.decode_wire(msgspec.msgpack.encode(("FormState", 1, fields)))


def test_the_json_schema_of_a_request_names_every_tool_kind() -> None:
    schema = MessageCodec().schema(DeformRequest)
    assert schema["$schema"].endswith("2020-12/schema") and schema["title"] == "DeformRequest"
    kinds = {d["properties"]["kind"]["enum"][0] for d in schema["$defs"].values()}
    assert {"push", "swell", "trowel", "curving", "twist"} <= kinds
    assert schema["additionalProperties"] is False
