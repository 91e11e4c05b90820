"""Reading recordings the way a third party would: only the schemas embedded in the file."""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path
from typing import Any

from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from mcap.reader import make_reader


def decode_with_embedded_schemas(path: Path) -> dict[str, list[Any]]:
    """Every message of the file, decoded with a descriptor pool built from the file alone."""
    pool = descriptor_pool.DescriptorPool()
    classes: dict[int, Any] = {}
    out: dict[str, list[Any]] = defaultdict(list)
    with open(path, "rb") as f:
        reader = make_reader(f)
        for schema, channel, message in reader.iter_messages():
            assert schema is not None and schema.encoding == "protobuf", channel.topic
            assert channel.message_encoding == "protobuf"
            if schema.id not in classes:
                fds = descriptor_pb2.FileDescriptorSet.FromString(schema.data)
                for fd in fds.file:
                    try:
                        pool.FindFileByName(fd.name)
                    except KeyError:
                        pool.Add(fd)
                classes[schema.id] = message_factory.GetMessageClass(
                    pool.FindMessageTypeByName(schema.name)
                )
            msg = classes[schema.id].FromString(message.data)
            out[channel.topic].append((message.log_time, message.publish_time, msg))
    return out
