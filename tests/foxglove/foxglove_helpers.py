"""Decoding Foxglove's protobuf messages in tests, from the schema the writer gave.

The decoder is built from the schema's FileDescriptorSet by
``mcap-protobuf-support`` (an independent implementation of what Foxglove
does with a channel's schema), never from the SDK that wrote the bytes.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pytest

pytest.importorskip("foxglove", reason="the foxglove extra (foxglove-sdk) is not installed")
from mcap.records import Schema
from mcap_protobuf.decoder import DecoderFactory


def decoder(name: str, data: bytes) -> Callable[[bytes], Any]:
    """A protobuf decoder for schema ``name`` described by the FileDescriptorSet ``data``."""
    # a factory caches by schema id: one factory per schema
    schema = Schema(id=1, name=name, encoding="protobuf", data=data)
    decode = DecoderFactory().decoder_for("protobuf", schema)
    assert decode is not None, f"no protobuf decoder for {name}"
    return decode


def decode(schema_name: str, payload: bytes) -> Any:
    """Decode ``payload`` with the SDK's published schema of ``schema_name``."""
    from visurf.foxglove import schema_of

    schema = schema_of(schema_name)
    assert schema.encoding == "protobuf"
    return decoder(schema.name, bytes(schema.data))(payload)
