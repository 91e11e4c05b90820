"""Net F/T RDT requests and records, and the RDT ingest core fed random and mutated datagrams."""

from __future__ import annotations

import struct

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from loadcomp.protocols.ingest import RdtIngestCore
from loadcomp.protocols.netft_xml import NetFtCalibration
from loadcomp.protocols.rdt import (
    CMD_SET_BIAS,
    CMD_START_REALTIME,
    CMD_STOP,
    COMMANDS,
    STATUS_ERROR,
    STATUS_LATCHED,
    STATUS_SATURATION,
    MalformedRecord,
    Request,
    pack_record,
    pack_redirect_request,
    pack_request,
    unpack_record,
    unpack_records,
    unpack_request,
)

u32 = st.integers(0, 2**32 - 1)
i32 = st.integers(-(2**31), 2**31 - 1)
CAL = NetFtCalibration(1_000_000, 1_000_000)


def test_requests_are_byte_exact() -> None:
    assert pack_request(CMD_START_REALTIME, 0) == bytes.fromhex("1234 0002 00000000")
    assert pack_request(CMD_STOP) == bytes.fromhex("1234 0000 00000000")
    assert pack_request(CMD_SET_BIAS) == bytes.fromhex("1234 0042 00000000")
    redirect = pack_redirect_request(CMD_START_REALTIME, 10, "127.0.0.5", 5000)
    assert redirect == bytes.fromhex("1234 8002 0000000a 7f000005 1388")
    assert unpack_request(redirect) == Request(CMD_START_REALTIME, 10, ("127.0.0.5", 5000))


@settings(max_examples=100, deadline=None)
@given(cmd=st.sampled_from(sorted(COMMANDS)), count=u32)
def test_requests_round_trip(cmd: int, count: int) -> None:
    assert unpack_request(pack_request(cmd, count)) == Request(cmd, count)


@settings(max_examples=300, deadline=None)
@given(data=st.binary(max_size=40))
def test_random_requests_parse_or_raise_malformed(data: bytes) -> None:
    try:
        req = unpack_request(data)
    except MalformedRecord:
        return
    assert data[:2] == b"\x12\x34" and req.command in COMMANDS


@settings(max_examples=100, deadline=None)
@given(seq=u32, ft=u32, status=u32, counts=st.tuples(i32, i32, i32, i32, i32, i32))
def test_records_round_trip(seq: int, ft: int, status: int, counts: tuple[int, ...]) -> None:
    raw = pack_record(seq, ft, status, counts)
    assert len(raw) == 36 and raw[:4] == struct.pack("!I", seq)
    r = unpack_record(raw)
    assert (r.rdt_sequence, r.ft_sequence, r.status, r.counts) == (seq, ft, status, counts)


def _core(**kw: object) -> RdtIngestCore:
    return RdtIngestCore(CAL, box_address="127.0.0.1", **kw)  # type: ignore[arg-type]


def _sample_implausible(core: RdtIngestCore) -> int:
    x = core.diag.extra
    return int(x["implausible"] - x["implausible_count"])


@settings(max_examples=300, deadline=None)
@given(data=st.lists(st.binary(max_size=100), max_size=20))
def test_random_datagrams_never_escape_and_are_all_counted(data: list[bytes]) -> None:
    core = _core()
    out = [w for d in data for w in core.on_datagram(d, "127.0.0.1", 0, 0)]
    d = core.diag
    records = sum(1 for x in data if len(x) == 36)  # real-time mode: one record per datagram
    wrong_count = sum(1 for x in data if x and len(x) % 36 == 0 and len(x) != 36)
    malformed = sum(1 for x in data if not x or len(x) % 36)
    assert d.malformed == malformed and d.received == records
    assert d.extra["implausible_count"] == wrong_count
    assert len(out) == d.received - d.duplicates - _sample_implausible(core)


@st.composite
def mutated_streams(draw: st.DrawFn) -> list[bytes]:
    out = []
    for i in range(1, draw(st.integers(1, 30))):
        raw = bytearray(pack_record(i, 7 * i, 0, (1, 2, 3, 4, 5, 6)))
        if draw(st.booleans()):
            pos = draw(st.integers(0, 35))
            raw[pos] ^= 1 << draw(st.integers(0, 7))
        if draw(st.integers(0, 9)) == 0:
            del raw[draw(st.integers(0, 35)):]
        out.append(bytes(raw))
    return out


@settings(max_examples=200, deadline=None)
@given(data=mutated_streams())
def test_mutated_records_are_decoded_or_counted(data: list[bytes]) -> None:
    core = _core()
    core.restarted()
    published = sum(len(core.on_datagram(d, "127.0.0.1", 0, 0)) for d in data)
    d = core.diag
    assert d.received + d.malformed == len(data)
    assert published == d.received - d.duplicates - _sample_implausible(core)
    assert d.extra["saturated"] <= d.received and d.extra["status_errors"] <= d.received


def test_scaling_axis_sign_and_units() -> None:
    core = RdtIngestCore(NetFtCalibration(100, 1000, force_unit="lbf", torque_unit="lbf-in"),
                         force_axis="fz", force_sign=-1)
    (w,) = core.on_datagram(pack_record(1, 7, 0, (100, 0, -200, 1000, 0, 0)), "x", 5, 6)
    assert w.fx_n == pytest.approx(4.4482216152605)
    assert w.fz_n == pytest.approx(-2 * 4.4482216152605)
    assert w.force_n == pytest.approx(2 * 4.4482216152605)  # compression positive
    assert w.tx_nm == pytest.approx(0.1129848290276167)
    assert w.source_time_ns == 1_000_000  # ft_sequence 7 of the 7 kHz clock


def test_status_bits_are_published_and_counted_never_dropped() -> None:
    core = _core()
    statuses = [0, STATUS_ERROR | STATUS_SATURATION, STATUS_ERROR | STATUS_LATCHED, 0]
    ws = [core.on_datagram(pack_record(i + 1, 7 * i, s, (0,) * 6), "127.0.0.1", 0, 0)[0]
          for i, s in enumerate(statuses)]
    assert [(w.saturated, w.error, w.latched) for w in ws] == [
        (False, False, False), (True, True, False), (False, True, True), (False, False, False)]
    x = core.diag.extra
    assert (x["saturated"], x["status_errors"], x["status_latched"]) == (1, 2, 1)
    assert "saturation" in core.diag.last_error or "latched" in core.diag.last_error
    assert core.diag.state == "ok"  # back to healthy after the last record


def test_gap_at_the_start_of_a_stream_and_after_a_restart() -> None:
    core = _core()
    core.restarted()
    assert core.on_datagram(pack_record(3, 0, 0, (0,) * 6), "127.0.0.1", 0, 0)[0].gap_before == 2
    core.restarted()  # start re-sent: rdt_sequence restarts at 1
    (w,) = core.on_datagram(pack_record(1, 0, 0, (0,) * 6), "127.0.0.1", 0, 0)
    assert w.gap_before == 0 and w.session == 2 and core.diag.gaps == 2


def test_buffered_datagrams_and_foreign_sources() -> None:
    core = RdtIngestCore(NetFtCalibration(1e6, 1e6, buffer_size=4), box_address="127.0.0.1",
                         box_port=49152, buffered=True)
    buf = b"".join(pack_record(i, 7 * i, 0, (i,) * 6) for i in range(1, 5))
    assert [w.seq for w in core.on_datagram(buf, "127.0.0.1", 0, 0, 49152)] == [1, 2, 3, 4]
    assert core.on_datagram(buf, "10.0.0.9", 0, 0, 49152) == []
    assert core.on_datagram(buf, "127.0.0.1", 0, 0, 49153) == []  # the box's address, not its port
    assert core.diag.rejected == 2
    assert core.on_datagram(buf[:72], "127.0.0.1", 0, 0, 49152) == []  # 2 records, not 4
    assert core.diag.extra["implausible_count"] == 1 and core.diag.received == 4


def test_simulated_box_follows_the_request_semantics() -> None:
    from loadcomp.protocols.rdt import CMD_START_BUFFERED
    from loadcomp.sim import FtSample, Truth
    from services.netft_sim import RdtSession

    truth = Truth(0, 0, 0, 0, 0, 0, 0)
    f = FtSample(j=0, t_s=0.0, t_sent_s=0.000288, ft_sequence=0, counts=(1, 2, 3, 4, 5, 6),
                 status=0, truth=truth)
    box = RdtSession(buffer_size=4)
    assert box.command(b"\x12\x34\x00\x02", ("127.0.0.1", 9)) is None  # short: ignored
    assert box.client is None
    box.command(pack_request(CMD_START_REALTIME, 3), ("127.0.0.1", 9))
    recs = [unpack_record(box.record(f, 7 * i) or b"") for i in range(3)]
    assert [r.rdt_sequence for r in recs] == [1, 2, 3] and box.finished()
    box.command(pack_redirect_request(CMD_START_BUFFERED, 0, "127.0.0.7", 4000), ("1.2.3.4", 5))
    assert box.client == ("127.0.0.7", 4000)
    out = [box.record(f, i) for i in range(8)]
    assert [o is None for o in out] == [True, True, True, False] * 2
    assert [r.rdt_sequence for r in unpack_records(out[3] or b"")] == [1, 2, 3, 4]
    box.command(pack_request(CMD_STOP), ("127.0.0.7", 4000))
    assert box.client is None and box.counts == {"start": 2, "stop": 1, "bias": 0,
                                                 "reset_latch": 0}
