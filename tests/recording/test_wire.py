"""The MessagePack encoding for a transport: type name and schema version, refusals named."""

from __future__ import annotations

import msgspec
import numpy as np
import pytest

from visurf.errors import WireError
from visurf.forms import BSplineCurve, BSplineSurface, flat_patch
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


def test_a_forms_net_travels_packed_exact_and_a_packing_that_lies_is_refused() -> None:
    codec = MessageCodec()
    plate = flat_patch(7, 5)
    rational = BSplineSurface(
        plate.degree, plate.knots, plate.control_points, np.full((7, 5), 1 / 3)
    )
    curve = BSplineCurve(2, [0, 0, 0, 0.3, 1, 1, 1], [[0.0, 0.1], [1 / 3, 2.0], [2, 1], [3, 0]])
    for form in (plate, rational, curve):
        state = FormState(0.0, "f", 1, form)
        _name, _version, fields = msgspec.msgpack.decode(codec.encode_wire(state))
        assert isinstance(fields["form"]["control_points"]["f8"], bytes)  # no list of lists
        back = codec.decode_wire(codec.encode_wire(state))
        assert back == state and back.form.to_dict() == form.to_dict()  # bit for bit
    _name, _version, fields = msgspec.msgpack.decode(codec.encode_wire(FormState(0, "f", 1, plate)))
    lies = [
        {**fields["form"]["control_points"], "shape": [7, 5, 4]},  # more than the bytes
        {**fields["form"]["control_points"], "f8": "text"},
        {**fields["form"]["control_points"], "shape": [-7, -5, 3]},
        {**fields["form"]["control_points"], "extra": 1},
    ]
    for packed in lies:
        bad = {**fields, "form": {**fields["form"], "control_points": packed}}
        with pytest.raises(WireError, match="'control_points': not a packed float64 array"):
            codec.decode_wire(msgspec.msgpack.encode(("FormState", 1, bad)))
    nan = np.full(7 * 5 * 3, np.nan).tobytes()
    bad = {**fields, "form": {**fields["form"], "control_points": {"f8": nan, "shape": [7, 5, 3]}}}
    with pytest.raises(WireError, match="refused a FormState"):  # the form's own checks
        codec.decode_wire(msgspec.msgpack.encode(("FormState", 1, bad)))


def test_the_json_schema_of_a_request_names_every_tool_kind() -> None:
    schema = MessageCodec().schema(DeformRequest)
    assert schema["$schema"].endswith("2020-12/schema") and schema["title"] == "DeformRequest"
    kinds = {d["properties"]["kind"]["enum"][0] for d in schema["$defs"].values()}
    assert {"push", "swell", "trowel", "curving", "twist"} <= kinds
    assert schema["additionalProperties"] is False
