"""Generated protobuf modules (see ``generate.py``; sources in ``schemas/``)."""

from loadcomp.proto import egm_pb2, loadcomp_pb2

__all__ = ["egm_pb2", "loadcomp_pb2"]
