"""Foxglove's protobuf messages decoded as a viewer decodes them: with the FileDescriptorSet schema their
channel carries (an MCAP schema record, a WebSocket channel advertisement), not with generated classes,
so a test also checks that the schema describes the bytes."""

from __future__ import annotations

from functools import cache

from google.protobuf import descriptor_pool, message_factory
from google.protobuf.descriptor_pb2 import FileDescriptorSet
from google.protobuf.message import Message


@cache
def message_class(schema_name: str, file_descriptor_set: bytes) -> type[Message]:
    """The message class named ``schema_name`` (e.g. ``foxglove.PointCloud``) of a serialized
    FileDescriptorSet whose files come dependencies first (as protoc and foxglove-sdk write them)."""
    pool = descriptor_pool.DescriptorPool()
    for file in FileDescriptorSet.FromString(file_descriptor_set).file:
        pool.Add(file)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(schema_name))


def decode(schema_name: str, file_descriptor_set: bytes, payload: bytes) -> Message:
    """``payload`` parsed as the ``schema_name`` message of ``file_descriptor_set``."""
    return message_class(schema_name, bytes(file_descriptor_set)).FromString(payload)
