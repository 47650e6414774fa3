"""msgpack encoding with strict, typed decoding and JSON Schema export.

Decoders are cached per type: msgspec decoders are cheap to use and relatively costly to build.
"""

from __future__ import annotations

import json
from typing import Any, TypeVar

import msgspec

from msgs.errors import DecodeError

T = TypeVar("T")

_encoder = msgspec.msgpack.Encoder()


def encode(message: msgspec.Struct) -> bytes:
    """The msgpack bytes of ``message`` as they travel and are recorded."""
    return _encoder.encode(message)


_decoders: dict[type[Any], msgspec.msgpack.Decoder[Any]] = {}


def _decoder(kind: type[Any]) -> msgspec.msgpack.Decoder[Any]:
    decoder = _decoders.get(kind)
    if decoder is None:  # two threads may both build one: harmless, the last stays
        decoder = _decoders[kind] = msgspec.msgpack.Decoder(kind)
    return decoder


def decode(payload: bytes | bytearray | memoryview, kind: type[T]) -> T:
    """Decode ``payload`` as ``kind``; raise DecodeError naming the schema and the problem."""
    try:
        message: T = _decoder(kind).decode(payload)
        return message
    except (msgspec.ValidationError, msgspec.DecodeError) as exc:
        raise DecodeError(f"payload is not a valid {kind.__name__}: {exc}") from exc


def json_schema(kind: type) -> dict[str, Any]:
    """The JSON Schema of ``kind`` (msgspec-generated), for MCAP channel schemas."""
    return msgspec.json.schema(kind)


def json_schema_bytes(kind: type) -> bytes:
    return json.dumps(json_schema(kind), sort_keys=True).encode()
