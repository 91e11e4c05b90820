"""Generated protobuf modules (see ``generate.py``; sources in ``schemas/``).

protoc names the generated modules after the schema files (``loadcomp_pb2``, ``egm_pb2``), not
after this package, so pickle cannot find a message's class by its module: every message type
is registered (``copyreg``) to pickle as its full name and its serialised bytes, which is what
the campaign's worker processes send each other.
"""

from __future__ import annotations

import copyreg
from typing import Any

from google.protobuf.message import Message

from loadcomp.proto import egm_pb2, loadcomp_pb2

_CLASSES: dict[str, type[Message]] = {}


def _restore(full_name: str, data: bytes) -> Message:
    return _CLASSES[full_name].FromString(data)


def _reduce(m: Message) -> tuple[Any, tuple[str, bytes]]:
    return _restore, (m.DESCRIPTOR.full_name, m.SerializeToString(deterministic=True))


def _register(cls: type[Message]) -> None:
    _CLASSES[cls.DESCRIPTOR.full_name] = cls
    copyreg.pickle(cls, _reduce)
    for nested in cls.DESCRIPTOR.nested_types:
        _register(getattr(cls, nested.name))


for _mod in (egm_pb2, loadcomp_pb2):
    for _name in _mod.DESCRIPTOR.message_types_by_name:
        _register(getattr(_mod, _name))

__all__ = ["egm_pb2", "loadcomp_pb2"]
