"""ATI Net F/T Raw Data Transfer (RDT) over UDP: requests and records, big-endian.

Request (8 bytes, ``!HHI``): header 0x1234, command, sample_count (0 = until stopped).
Record (36 bytes, ``!IIIiiiiii``): rdt_sequence, ft_sequence, status, Fx, Fy, Fz, Tx, Ty, Tz in counts;
force = counts / counts_per_force (N), torque = counts / counts_per_torque (N·m).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

HEADER = 0x1234
CMD_STOP = 0x0000
CMD_START_REALTIME = 0x0002
CMD_START_BUFFERED = 0x0003
CMD_START_MULTI = 0x0004
CMD_RESET_LATCH = 0x0041
CMD_SET_BIAS = 0x0042

REQUEST = struct.Struct("!HHI")
RECORD = struct.Struct("!IIIiiiiii")
RECORD_SIZE = RECORD.size  # 36

STATUS_ERROR = 0x80000000
STATUS_SATURATION = 0x00020000
STATUS_LATCHED = 0x00010000

FT_CLOCK_HZ = 7000  # ft_sequence counts the box's internal 7 kHz cycles


class MalformedRecord(ValueError):
    """Bytes that are not an RDT record / request."""


@dataclass(frozen=True, slots=True)
class Request:
    command: int
    sample_count: int


@dataclass(frozen=True, slots=True)
class Record:
    rdt_sequence: int
    ft_sequence: int
    status: int
    counts: tuple[int, int, int, int, int, int]


def pack_request(command: int, sample_count: int = 0) -> bytes:
    return REQUEST.pack(HEADER, command, sample_count)


def unpack_request(data: bytes) -> Request:
    """Parse an 8-byte request (longer forms, e.g. 0x8002 + address, keep their first 8 bytes)."""
    if len(data) < REQUEST.size:
        raise MalformedRecord(f"RDT request of {len(data)} bytes, expected {REQUEST.size}")
    header, command, count = REQUEST.unpack_from(data)
    if header != HEADER:
        raise MalformedRecord(f"RDT request header 0x{header:04x}, expected 0x{HEADER:04x}")
    return Request(command, count)


def pack_record(rdt_sequence: int, ft_sequence: int, status: int, counts: tuple[int, ...]) -> bytes:
    return RECORD.pack(
        rdt_sequence & 0xFFFFFFFF, ft_sequence & 0xFFFFFFFF, status & 0xFFFFFFFF, *counts
    )


def unpack_record(data: bytes) -> Record:
    if len(data) != RECORD_SIZE:
        raise MalformedRecord(f"RDT record of {len(data)} bytes, expected {RECORD_SIZE}")
    seq, ft_seq, status, *counts = RECORD.unpack(data)
    return Record(seq, ft_seq, status, tuple(counts))  # type: ignore[arg-type]


def status_flags(status: int) -> tuple[bool, bool]:
    """(saturated, error) from the status word."""
    return bool(status & STATUS_SATURATION), bool(status & STATUS_ERROR)
