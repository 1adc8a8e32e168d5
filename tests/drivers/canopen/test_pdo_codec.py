"""PDO codecs: bit-exact CiA 301 packing for any mapping, struct for the byte-aligned ones."""

from __future__ import annotations

import struct

import pytest
from canopen.objectdictionary import datatypes as dt
from hypothesis import given
from hypothesis import strategies as st

from visurf.drivers.canopen._pdo import BIT_LENGTHS, BitCodec, Field, make_codec, value_range


def _field(data_type: int) -> Field:
    return Field(0x2000, 1, data_type, BIT_LENGTHS[data_type])


def test_byte_aligned_mappings_stay_on_struct() -> None:
    codec = make_codec([_field(dt.UNSIGNED16), _field(dt.INTEGER32), _field(dt.REAL32)])
    assert isinstance(codec, struct.Struct) and codec.format == "<Hif" and codec.size == 10


def test_a_boolean_takes_one_bit_lsb_first() -> None:
    # CiA 301: objects fill the frame in mapping order from bit 0 of byte 0
    codec = make_codec([_field(dt.BOOLEAN), _field(dt.BOOLEAN), _field(dt.UNSIGNED16)])
    assert isinstance(codec, BitCodec) and codec.size == 3  # 18 bits
    data = codec.pack(1, 0, 0xABCD)
    # bit 0 = 1, bit 1 = 0, bits 2..17 = 0xABCD
    assert int.from_bytes(data, "little") == 1 | (0xABCD << 2)
    assert codec.unpack_from(data) == (1, 0, 0xABCD)


def test_integer24_and_64_and_real32_round_trip_with_their_signs() -> None:
    codec = make_codec([_field(dt.INTEGER24), _field(dt.REAL32)])
    assert codec.size == 7
    data = codec.pack(-5, 1.5)
    assert data[:3] == (-5 & 0xFFFFFF).to_bytes(3, "little")
    assert data[3:] == struct.pack("<f", 1.5)
    assert codec.unpack_from(data) == (-5, 1.5)
    wide = make_codec([_field(dt.INTEGER64)])
    assert wide.unpack_from(wide.pack(-(2**63))) == (-(2**63),)


@given(
    st.lists(
        st.sampled_from(
            [dt.BOOLEAN, dt.INTEGER8, dt.UNSIGNED8, dt.INTEGER16, dt.INTEGER24, dt.UNSIGNED24]
        ),
        min_size=1,
        max_size=6,
    ),
    st.data(),
)
def test_any_mapping_of_up_to_64_bits_round_trips(types: list[int], data: st.DataObject) -> None:
    fields = [_field(t) for t in types]
    codec = make_codec(fields)
    bounds = [value_range(t) for t in types]
    values = tuple(data.draw(st.integers(int(lo), int(hi))) for lo, hi in bounds)  # type: ignore[misc]
    frame = codec.pack(*values)
    assert len(frame) == codec.size == (sum(f.bits for f in fields) + 7) // 8
    assert codec.unpack_from(frame) == values


def test_a_dummy_reserves_its_bits_and_reads_zero() -> None:
    dummy = Field(0x0005, 0, 0x0005, 8)
    assert dummy.dummy and dummy.entry == 0x0005_0008
    codec = make_codec([_field(dt.UNSIGNED16), dummy, _field(dt.INTEGER32)])
    frame = codec.pack(0x1234, 0, -1)
    assert frame == bytes([0x34, 0x12, 0x00, 0xFF, 0xFF, 0xFF, 0xFF])


@pytest.mark.parametrize(
    ("data_type", "low", "high"),
    [(dt.BOOLEAN, 0, 1), (dt.INTEGER24, -(2**23), 2**23 - 1), (dt.UNSIGNED64, 0, 2**64 - 1)],
)
def test_value_ranges_follow_the_bit_length(data_type: int, low: int, high: int) -> None:
    assert value_range(data_type) == (low, high)
