"""An attacker on the cell network, for tests/services/test_ingest_attack.py.

It sees what the pipeline publishes (the real poses and wrenches) and sends, from 127.0.0.1, kinds
of datagrams that parse but are not the cell's data, plus plain garbage:

- ``random``: random bytes; ``truncated``/``bitflip``: copies of recent real datagrams cut short or
  with 1–3 bits flipped; ``oversize``: 3–60 kB of bytes (EGM), 1 800 records (RDT);
- ``stale``: exact copies of datagrams more than a second old; ``duplicate``: of the newest;
- ``near``: a recent datagram with its sequence number rewritten near the live one;
- ``ahead``: the newest with sequence number and source clock advanced consistently, further than
  the host clock allows;
- ``foreign`` (EGM): valid copies from another address (127.0.0.2);
- ``wrongport`` (RDT): valid copies from the box's address but another port, or the box's port
  but another address (the ingest's connected socket never sees them).

RDT datagrams are sent *as the box* — source 127.0.0.1:``netft.rdt_port`` — through a raw socket
(``IP_HDRINCL``, needs CAP_NET_RAW), since the box's port is the only one the ingest listens to.
Every payload is a pure function of the kind, the recent real messages and a seeded RNG.
"""

from __future__ import annotations

import bisect
import random
import socket
import struct
from collections.abc import Callable, Sequence
from typing import Any

from loadcomp.proto import loadcomp_pb2 as pb
from loadcomp.protocols.egm import RobotFrame, encode_robot
from loadcomp.protocols.rdt import pack_record

EGM_KINDS = ("random", "truncated", "bitflip", "oversize", "stale", "duplicate", "near",
             "ahead", "foreign")
RDT_KINDS = ("random", "truncated", "bitflip", "oversize", "stale", "duplicate", "near",
             "ahead", "wrongport")


def raw_socket_available() -> bool:
    try:
        socket.socket(socket.AF_INET, socket.SOCK_RAW, socket.IPPROTO_RAW).close()
        return True
    except OSError:
        return False


def _checksum(data: bytes) -> int:
    if len(data) % 2:
        data += b"\0"
    s = sum(struct.unpack(f"!{len(data) // 2}H", data))
    s = (s >> 16) + (s & 0xFFFF)
    s += s >> 16
    return ~s & 0xFFFF


class Spoofer:
    """Sends UDP datagrams with any source address and port (raw IPv4, loopback only)."""

    def __init__(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_RAW, socket.IPPROTO_RAW)

    def send(self, payload: bytes, src: tuple[str, int], dst: tuple[str, int]) -> None:
        assert src[0].startswith("127.") and dst[0].startswith("127."), "loopback only"
        s, d = socket.inet_aton(src[0]), socket.inet_aton(dst[0])
        length = 8 + len(payload)
        pseudo = s + d + struct.pack("!BBH", 0, socket.IPPROTO_UDP, length)
        udp = struct.pack("!HHHH", src[1], dst[1], length, 0)
        udp = struct.pack("!HHHH", src[1], dst[1], length,
                          _checksum(pseudo + udp + payload) or 0xFFFF)
        ip = struct.pack("!BBHHHBBH4s4s", 0x45, 0, 20 + length, 0, 0x4000, 64,
                         socket.IPPROTO_UDP, 0, s, d)
        self.sock.sendto(ip + udp + payload, (dst[0], 0))

    def close(self) -> None:
        self.sock.close()


# --------------------------------------------------------------------------- real → wire
def egm_datagram(p: Any, *, seqno: int | None = None, tm_ms: int | None = None) -> bytes:
    """The EgmRobot a Pose was decoded from (optionally with another seqno / tm)."""
    return encode_robot(RobotFrame(
        seqno=p.seq if seqno is None else seqno, tm_ms=p.robot_tm_ms if tm_ms is None else tm_ms,
        time_ns=p.source_time_ns, x_mm=p.x_mm, y_mm=p.y_mm, z_mm=p.z_mm,
        planned_x_mm=p.planned_x_mm, planned_y_mm=p.planned_y_mm, planned_z_mm=p.planned_z_mm,
        joints_deg=tuple(p.joints_deg), planned_joints_deg=tuple(p.planned_joints_deg),
        quaternion=(p.qw, p.qx, p.qy, p.qz), motors_on=p.motors_on,
        rapid_running=p.rapid_running, mci_running=p.mci_state == 3,
        utilization_rate=p.utilization_pct, move_index=p.move_index))


def rdt_record(w: Any, fs: float, ts: float, *, seq: int | None = None,
               ft: int | None = None) -> bytes:
    """The RDT record a Wrench was scaled from (counts = value / scale, exact integers)."""
    counts = (round(w.fx_n / fs), round(w.fy_n / fs), round(w.fz_n / fs),
              round(w.tx_nm / ts), round(w.ty_nm / ts), round(w.tz_nm / ts))
    return pack_record(w.seq if seq is None else seq, w.ft_sequence if ft is None else ft,
                       w.status, counts)


def _flip(raw: bytes, rng: random.Random) -> bytes:
    b = bytearray(raw)
    for _ in range(rng.randint(1, 3)):
        i = rng.randrange(len(b) * 8)
        b[i // 8] ^= 1 << (i % 8)
    return bytes(b)


# --------------------------------------------------------------------------- the kinds
Recent = Callable[[], Sequence[tuple[int, Any]]]
"""The real messages seen so far: (test-monotonic ns, decoded message), oldest first."""


def _old(recent: Sequence[tuple[int, Any]], now_ns: int, rng: random.Random) -> Any:
    """A real message that arrived more than a second ago."""
    i = bisect.bisect_left(recent, now_ns - 1_000_000_000, key=lambda x: x[0])
    assert i > 0, "no message older than a second yet"
    return recent[rng.randrange(max(0, i - 2000), i)][1]


def egm_payload(kind: str, recent: Sequence[tuple[int, Any]], now_ns: int,
                rng: random.Random) -> bytes:
    """One EGM datagram of ``kind`` (sent to egm_ingest's port)."""
    newest = recent[-1][1]
    some = rng.choice(recent[-20:])[1]
    if kind == "random":
        return rng.randbytes(rng.randint(1, 600))
    if kind == "truncated":
        raw = egm_datagram(some)
        return raw[:rng.randrange(1, len(raw))]
    if kind == "bitflip":
        return _flip(egm_datagram(some), rng)
    if kind == "oversize":
        return rng.randbytes(rng.randint(3000, 60000))
    if kind == "stale":
        return egm_datagram(_old(recent, now_ns, rng))
    if kind in ("duplicate", "foreign"):
        return egm_datagram(newest)
    if kind == "near":
        k = rng.choice((-3, -2, -1, 1, 1, 2, 2, 3, 4))
        return egm_datagram(rng.choice(recent[-5:])[1], seqno=(newest.seq + k) % 2**32)
    if kind == "ahead":
        a = rng.randint(500, 1500)  # 2–6 s ahead (whatever our lag), consistent seqno and tm
        return egm_datagram(newest, seqno=(newest.seq + a) % 2**32,
                            tm_ms=(newest.robot_tm_ms + 4 * a) % 2**32)
    raise ValueError(kind)


def rdt_payload(kind: str, recent: Sequence[tuple[int, Any]], now_ns: int, rng: random.Random,
                config: pb.NetFtConfig) -> bytes:
    """One RDT datagram of ``kind`` (sent to netft_ingest's port as the box)."""
    fs, ts = config.force_scale_n, config.torque_scale_nm
    step = round(7000 / config.rdt_rate_hz)
    newest = recent[-1][1]
    some = rng.choice(recent[-50:])[1]
    if kind == "random":
        n = rng.choice((rng.randint(1, 200), 36, 36 * rng.randint(2, 10)))
        return rng.randbytes(n)
    if kind == "truncated":
        return rdt_record(some, fs, ts)[:rng.randrange(1, 36)]
    if kind == "bitflip":
        return _flip(rdt_record(some, fs, ts), rng)
    if kind == "oversize":
        return rdt_record(some, fs, ts) * 1800  # the 1 800-record datagram
    if kind == "stale":
        return rdt_record(_old(recent, now_ns, rng), fs, ts)
    if kind in ("duplicate", "wrongport"):
        return rdt_record(newest, fs, ts)
    if kind == "near":
        k = rng.choice((-3, -2, -1, 1, 1, 2, 2, 3, 4))
        return rdt_record(rng.choice(recent[-5:])[1], fs, ts, seq=newest.seq + k)
    if kind == "ahead":
        a = rng.randint(2000, 5000)  # 2–5 s ahead at 1 kHz (whatever our lag), consistent
        return rdt_record(newest, fs, ts, seq=newest.seq + a,
                          ft=(newest.ft_sequence + step * a) % 2**32)
    raise ValueError(kind)
