"""ATI Net F/T Raw Data Transfer (RDT) over UDP: requests and records, big-endian.

Request (8 bytes, ``!HHI``): header 0x1234, command, sample_count (0 = until stopped). A streaming
command with the high bit set (0x8002, 0x8003, 0x8004) is followed by a 4-byte IPv4 address and a
2-byte port (14 bytes): stream to that address instead of the sender.
Record (36 bytes, ``!IIIiiiiii``): rdt_sequence, ft_sequence, status, Fx, Fy, Fz, Tx, Ty, Tz in
counts; force = counts / counts_per_force (force unit), torque = counts / counts_per_torque.
Buffered streaming (0x0003) packs several records into one datagram (a multiple of 36 bytes).
"""

from __future__ import annotations

import socket
import struct
from dataclasses import dataclass

HEADER = 0x1234
CMD_STOP = 0x0000
CMD_START_REALTIME = 0x0002
CMD_START_BUFFERED = 0x0003
CMD_START_MULTI = 0x0004
CMD_RESET_LATCH = 0x0041
CMD_SET_BIAS = 0x0042

COMMANDS = frozenset(
    (CMD_STOP, CMD_START_REALTIME, CMD_START_BUFFERED, CMD_START_MULTI, CMD_RESET_LATCH,
     CMD_SET_BIAS)
)
STREAMING = frozenset((CMD_START_REALTIME, CMD_START_BUFFERED, CMD_START_MULTI))
REDIRECT = 0x8000  # high bit of a streaming command: an address and port follow

REQUEST = struct.Struct("!HHI")
REDIRECT_TAIL = struct.Struct("!4sH")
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
    """One RDT request; ``destination`` is set for the high-bit (stream elsewhere) form."""

    command: int
    sample_count: int
    destination: tuple[str, int] | None = None


@dataclass(frozen=True, slots=True)
class Record:
    rdt_sequence: int
    ft_sequence: int
    status: int
    counts: tuple[int, int, int, int, int, int]


def pack_request(command: int, sample_count: int = 0) -> bytes:
    return REQUEST.pack(HEADER, command, sample_count)


def unpack_request(data: bytes) -> Request:
    """Parse a request: 8 bytes, or 14 for a high-bit streaming command with address and port.

    Raises :class:`MalformedRecord` on a wrong length, header or an unknown command; ``command``
    of the result has the high bit cleared.
    """
    if len(data) not in (REQUEST.size, REQUEST.size + REDIRECT_TAIL.size):
        raise MalformedRecord(f"RDT request of {len(data)} bytes, expected 8 (or 14)")
    header, command, count = REQUEST.unpack_from(data)
    if header != HEADER:
        raise MalformedRecord(f"RDT request header 0x{header:04x}, expected 0x{HEADER:04x}")
    base = command & ~REDIRECT
    if command & REDIRECT:
        if base not in STREAMING or len(data) != REQUEST.size + REDIRECT_TAIL.size:
            raise MalformedRecord(
                f"RDT request 0x{command:04x}: high bit needs a streaming command and an address"
            )
        addr, port = REDIRECT_TAIL.unpack_from(data, REQUEST.size)
        return Request(base, count, (socket.inet_ntoa(addr), port))
    if len(data) != REQUEST.size:
        raise MalformedRecord(f"RDT request 0x{command:04x} of {len(data)} bytes, expected 8")
    if command not in COMMANDS:
        raise MalformedRecord(f"unknown RDT command 0x{command:04x}")
    return Request(command, count)


def pack_redirect_request(command: int, sample_count: int, host: str, port: int) -> bytes:
    """A high-bit streaming request: stream to ``host:port`` instead of the sender."""
    return REQUEST.pack(HEADER, command | REDIRECT, sample_count) + REDIRECT_TAIL.pack(
        socket.inet_aton(host), port
    )


def pack_record(rdt_sequence: int, ft_sequence: int, status: int, counts: tuple[int, ...]) -> bytes:
    return RECORD.pack(
        rdt_sequence & 0xFFFFFFFF, ft_sequence & 0xFFFFFFFF, status & 0xFFFFFFFF, *counts
    )


def unpack_record(data: bytes) -> Record:
    """Parse one 36-byte record; :class:`MalformedRecord` for any other length."""
    if len(data) != RECORD_SIZE:
        raise MalformedRecord(f"RDT record of {len(data)} bytes, expected {RECORD_SIZE}")
    seq, ft_seq, status, *counts = RECORD.unpack(data)
    return Record(seq, ft_seq, status, tuple(counts))  # type: ignore[arg-type]


def unpack_records(data: bytes) -> list[Record]:
    """Parse a real-time (36 bytes) or buffered (n × 36 bytes) datagram."""
    if not data or len(data) % RECORD_SIZE:
        raise MalformedRecord(f"RDT datagram of {len(data)} bytes, not a multiple of {RECORD_SIZE}")
    return [unpack_record(data[i : i + RECORD_SIZE]) for i in range(0, len(data), RECORD_SIZE)]


def status_flags(status: int) -> tuple[bool, bool]:
    """(saturated, error) from the status word."""
    return bool(status & STATUS_SATURATION), bool(status & STATUS_ERROR)


def describe_status(status: int) -> str:
    """Readable summary of an ATI status word (for logs and diag)."""
    if status == 0:
        return "healthy"
    parts = []
    if status & STATUS_ERROR:
        parts.append("error")
    if status & STATUS_SATURATION:
        parts.append("saturation or A/D error")
    if status & STATUS_LATCHED:
        parts.append("monitor condition latched")
    other = status & ~(STATUS_ERROR | STATUS_SATURATION | STATUS_LATCHED)
    if other:
        parts.append(f"other bits 0x{other:08x}")
    return f"0x{status:08x} ({', '.join(parts)})"
