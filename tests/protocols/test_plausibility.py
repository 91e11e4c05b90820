"""Plausibility of parsed samples: the simulated cell always passes, forged or mutated copies never.

The property tests interleave a real stream with what an attacker on the cell network can send —
exact copies, copies with bits flipped, copies with the sequence number rewritten near the live
one, stale copies, a consistent forgery far ahead — and require that exactly the real stream is
published, in order, with every counter of the real stream (gaps, restarts, late) untouched.
"""

from __future__ import annotations

import struct

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from loadcomp.proto import egm_pb2
from loadcomp.protocols.egm import RobotFrame, cycle_tm_ms, encode_robot
from loadcomp.protocols.ingest import EgmIngestCore, RdtIngestCore
from loadcomp.protocols.netft_xml import NetFtCalibration
from loadcomp.protocols.plausibility import ClockRule
from loadcomp.protocols.rdt import FT_CLOCK_HZ, pack_record
from loadcomp.protocols.rdt_rate import RateProbe
from loadcomp.protocols.sequence import WRAP
from loadcomp.runtime.config import EgmLimits
from loadcomp.sim import CellModel, case_params

MS = 1_000_000
ARRIVAL_NS = 300_000  # transport delay of the simulated link
CAL = NetFtCalibration(100_000, 100_000, max_rating=(3300.0,) * 3 + (300.0,) * 3)


# --------------------------------------------------------------------------- real streams
def _egm_frame(k: int, z: float = 600.0, seq0: int = 0) -> RobotFrame:
    joints = (0.0, 10.0, 20.0, 0.0, 60.0, 0.0)
    return RobotFrame(seqno=(seq0 + k) % WRAP, tm_ms=cycle_tm_ms(k, 4 * MS, 12_345),
                      time_ns=10**18 + k * 4 * MS, x_mm=800.0, y_mm=0.0, z_mm=z,
                      planned_x_mm=800.0, planned_y_mm=0.0, planned_z_mm=z,
                      joints_deg=joints, planned_joints_deg=joints)


def _sim_egm(case: str) -> list[tuple[bytes, int]]:
    """(datagram, arrival mono ns) of every EGM cycle robot_sim sends for ``case``."""
    p = case_params(case)
    e = CellModel(p).egm_arrays()
    period_ns = round(p.egm_period_s * 1e9)
    out = []
    for k in range(len(e)):
        j = tuple(float(v) for v in e.joints_deg[k])
        f = RobotFrame(seqno=k, tm_ms=cycle_tm_ms(k, period_ns, 12_345),
                       time_ns=10**18 + round(e.t_s[k] * 1e9), x_mm=float(e.x_mm[k]),
                       y_mm=float(e.y_mm[k]), z_mm=float(e.z_mm[k]), planned_x_mm=float(e.x_mm[k]),
                       planned_y_mm=float(e.y_mm[k]), planned_z_mm=float(e.planned_z_mm[k]),
                       joints_deg=j, planned_joints_deg=j)
        out.append((encode_robot(f), round(e.t_s[k] * 1e9) + ARRIVAL_NS))
    return out


def _sim_rdt(case: str, rate_hz: float, per_datagram: int) -> list[tuple[bytes, int]]:
    """(datagram, arrival mono ns) of the records netft_sim sends at ``rate_hz``."""
    f = CellModel(case_params(case)).ft_arrays(rate_hz=rate_hz)
    recs = [pack_record(j + 1, j * FT_CLOCK_HZ // int(rate_hz), int(f.status[j]),
                        tuple(int(c) for c in f.counts[j])) for j in range(len(f))]
    out = []
    for i in range(0, len(recs) - per_datagram + 1, per_datagram):
        t_last = f.t_s[i + per_datagram - 1]
        out.append((b"".join(recs[i:i + per_datagram]), round(t_last * 1e9) + ARRIVAL_NS))
    return out


@pytest.mark.parametrize("case", ["TA22-80mm-120cpm-6x", "free-80mm-120cpm-6x",
                                  "TA48-50mm-80cpm-4x"])
def test_the_simulated_cell_is_plausible(case: str) -> None:
    egm = EgmIngestCore("127.0.0.1")
    sent = _sim_egm(case)
    published = sum(egm.on_datagram(d, "127.0.0.1", t, t) is not None for d, t in sent)
    assert published == len(sent) and egm.diag.extra["implausible"] == 0
    for rate, per in ((1000.0, 1), (7000.0, 7)):
        rdt = RdtIngestCore(NetFtCalibration(CAL.counts_per_force, CAL.counts_per_torque,
                                             rdt_rate_hz=int(rate), buffer_size=per,
                                             max_rating=CAL.max_rating), buffered=per > 1)
        rdt.restarted()
        dgs = _sim_rdt(case, rate, per)
        n = sum(len(rdt.on_datagram(d, "127.0.0.1", t, t)) for d, t in dgs)
        assert n == per * len(dgs) and rdt.diag.extra["implausible"] == 0
        assert rdt.rate.rate_hz == pytest.approx(rate)
        assert rdt.diag.gaps == 0 and rdt.diag.extra["restarts"] == 0


# --------------------------------------------------------------------------- attacks (RDT)
def _record(i: int) -> bytes:
    """Real record i (1-based) of a 1 kHz stream: a plausible, varying force."""
    return pack_record(i, 70_000 + 7 * i, 0, (10 * i, -5 * i, 4_000_000 + 1000 * (i % 50), 3, 2, 1))


def _flip(raw: bytes, bit: int) -> bytes:
    b = bytearray(raw)
    b[bit // 8 % len(b)] ^= 1 << (bit % 8)
    return bytes(b)


@st.composite
def rdt_attacks(draw: st.DrawFn) -> list[tuple[int, str, int, int]]:
    """Per real record i: a list of (i, kind, j, arg) forgeries sent right after it."""
    out = []
    for i in range(1, draw(st.integers(5, 60))):
        for _ in range(draw(st.integers(0, 3))):
            kind = draw(st.sampled_from(["copy", "flip", "near", "stale", "ahead"]))
            j = draw(st.integers(max(1, i - 40), i))
            out.append((i, kind, j, draw(st.integers(0, 36 * 8 - 1))))
    return out


def _forge_rdt(kind: str, i: int, j: int, arg: int) -> bytes:
    if kind == "copy":
        return _record(j)
    if kind == "flip":
        return _flip(_record(j), arg)
    if kind == "near":  # a recent record with its rdt_sequence rewritten near the live one
        seq = i + (arg % 9) - 4
        return struct.pack("!I", (seq if seq != i else i + 5) % WRAP) + _record(j)[4:]
    if kind == "stale":
        return _record(max(1, j - 1000) if j > 1000 else 1)
    k = 300 + arg  # "ahead": consistent counters, far newer than the host clock allows
    return pack_record(i + k, 70_000 + 7 * (i + k), 0, (0, 0, 4_000_000, 0, 0, 0))


@settings(max_examples=150, deadline=None)
@given(attacks=rdt_attacks())
def test_forged_rdt_records_never_publish_nor_displace_a_real_one(
        attacks: list[tuple[int, str, int, int]]) -> None:
    core = RdtIngestCore(CAL, box_address="127.0.0.1")
    core.restarted()
    n = max((i for i, *_ in attacks), default=4) + 1
    seen: list[int] = []
    forged = 0
    for i in range(1, n + 1):
        t = i * MS + ARRIVAL_NS
        seen += [w.seq for w in core.on_datagram(_record(i), "127.0.0.1", t, t)]
        for a, kind, j, arg in attacks:
            if a == i:
                forged += 1
                seen += [w.seq for w in core.on_datagram(_forge_rdt(kind, i, j, arg),
                                                         "127.0.0.1", t + 1000, t + 1000)]
    assert seen == list(range(1, n + 1))  # exactly the real stream, in order
    d = core.diag
    assert d.gaps == d.reordered == d.extra["restarts"] == 0
    assert d.received == n + forged
    assert d.duplicates + d.extra["implausible"] == forged


def test_rdt_sequence_rules_by_reason() -> None:
    core = RdtIngestCore(CAL, box_address="127.0.0.1")
    core.restarted()

    def feed(raw: bytes, t_ms: float) -> list[int]:
        t = int(t_ms * MS)
        return [w.seq for w in core.on_datagram(raw, "127.0.0.1", t, t)]

    assert feed(_record(5000), 0) == []  # a session starts at 1, not at 5000
    for i in range(1, 11):
        assert feed(_record(i), i) == [i]
    x = core.diag.extra
    assert feed(_record(10), 11) == [] and core.diag.duplicates == 1
    assert feed(_record(3), 11) == [] and x["implausible_sequence"] == 2  # stale copy
    near = struct.pack("!I", 11) + _record(9)[4:]
    assert feed(near, 11) == [] and x["implausible_clock"] == 1  # forged seqno, ft of record 9
    assert feed(_record(11), 11) == [11]  # the real 11 is not taken for a duplicate
    assert feed(pack_record(400, 70_000 + 7 * 400, 0, (0,) * 6), 12) == []  # 389 ms ahead
    assert x["implausible_clock"] == 2
    assert feed(pack_record(12, 70_084, 0, (0, 0, 2**31 - 1, 0, 0, 0)), 12) == []  # 21 kN
    assert x["implausible_range"] == 1
    huge = b"".join(_record(12 + i) for i in range(1800))  # the 1 800-record datagram
    assert feed(huge, 12) == [] and x["implausible_count"] == 1
    assert core.diag.received == 17  # not one of the 1 800 was unpacked
    assert feed(_record(14), 14) == [14] and core.diag.gaps == 2  # 12 (dropped) and 13: a gap
    assert feed(_record(13), 14) == [13] and core.diag.reordered == 1 and core.diag.gaps == 1
    assert x["restarts"] == 0 and x["implausible"] == 6


def test_a_stream_at_another_rate_than_the_page_says_is_refused_and_named() -> None:
    core = RdtIngestCore(CAL, box_address="127.0.0.1")  # the page says 1000 Hz
    core.restarted()
    out = []
    for i in range(1, 600):  # the box really streams at 7 kHz: ft_sequence +1 per record
        t = i * MS // 7
        out += core.on_datagram(pack_record(i, 5000 + i, 0, (0,) * 6), "127.0.0.1", t, t)
    assert len(out) == 1  # the first record anchors; none after it fits 1 kHz
    assert core.diag.extra["implausible_clock"] == 598
    assert core.rate.rate_hz == pytest.approx(7000.0)
    assert "the stream runs at 7000.0 Hz, the box's page says 1000 Hz" in core.diag.last_error


def test_a_new_rdt_session_must_continue_the_boxs_clock() -> None:
    core = RdtIngestCore(CAL, box_address="127.0.0.1", stale_ns=100 * MS)
    core.restarted()

    def feed(seq: int, ft: int, t_ms: float) -> list[int]:
        t = int(t_ms * MS)
        raw = pack_record(seq, ft, 0, (0, 0, 4_000_000, 0, 0, 0))
        return [w.seq for w in core.on_datagram(raw, "127.0.0.1", t, t)]

    for i in range(1, 2001):  # two seconds of a session
        assert feed(i, 70_000 + 7 * i, i) == [i]
    core.poll(2150 * MS, 2150 * MS)  # the box stalled: stale, and start is re-sent
    core.restarted()
    x = core.diag.extra
    assert feed(5, 70_035, 2160) == [] and x["implausible_clock"] == 1  # record 5 of the old one
    assert feed(3000, 70_000 + 7 * 2150, 2160) == [] and x["implausible_clock"] == 2
    assert feed(2001, 70_000 + 7 * 2001, 2160) == [2001]  # the old session, still going on
    assert feed(1, 70_000 + 7 * 2155, 2161) == [1]  # the new session, the clock run on
    assert core.diag.gaps == 0 and x["restarts"] == 0
    core.poll(2300 * MS, 2300 * MS)
    core.restarted()
    assert feed(1, 700, 2500) == []  # a rebooted box, its clock from 0: not yet...
    core.poll(3200 * MS, 3200 * MS)  # ...but after a second of silence the past is forgotten
    assert feed(1, 7000, 3200) == [1] and feed(2, 7007, 3201) == [2]


def test_rate_probe_runs_and_breaks() -> None:
    p = RateProbe(run=10)
    for i in range(1, 12):
        p.add(i, 3 * i)  # 7000 / 3 Hz
    assert p.rate_hz == pytest.approx(7000 / 3) and p.runs == 1
    p.add(40, 120)  # a gap breaks the run; nothing half-measured is published
    for i in range(41, 50):
        p.add(i, 120 + 7 * (i - 40))
    assert p.rate_hz == pytest.approx(7000 / 3) and not p.mismatch(7000 / 3, 0.005)
    p.add(50, 120 + 70)
    assert p.rate_hz == pytest.approx(1000.0) and p.mismatch(7000 / 3, 0.005)


def test_clock_rule_across_the_wrap() -> None:
    r = ClockRule(ticks_per_seq=4.0, tick_ns=1e6, rel_tol=0.02, abs_tol_ticks=2.0,
                  max_ahead_ns=250 * MS)
    assert r.signed_delta(3, WRAP - 5) == 8 and r.signed_delta(WRAP - 5, 3) == -8
    assert r.plausible(2, 8, 8 * MS) and r.plausible(2, 10, 0) and not r.plausible(2, 11, 8 * MS)
    assert r.plausible(-3, -12, 0)  # a late one: behind, consistent
    assert not r.plausible(100, 400, 100 * MS)  # 400 ms of source time in 100 ms of host time
    assert r.plausible(100, None, 200 * MS) and not r.plausible(100, None, 100 * MS)


# --------------------------------------------------------------------------- attacks (EGM)
def _egm(k: int, **change: float) -> bytes:
    m = egm_pb2.EgmRobot.FromString(encode_robot(_egm_frame(k, 600.0 - 0.2 * k)))
    for name, v in change.items():
        if name == "seqno":
            m.header.seqno = int(v) % WRAP
        elif name == "tm":
            m.header.tm = int(v) % WRAP
        else:
            setattr(m.feedBack.cartesian.pos, name, v)
    return m.SerializeToString()


@st.composite
def egm_attacks(draw: st.DrawFn) -> list[tuple[int, str, int, int]]:
    out = []
    for k in range(1, draw(st.integers(5, 50))):
        for _ in range(draw(st.integers(0, 3))):
            kind = draw(st.sampled_from(["copy", "flip", "near", "stale", "ahead"]))
            out.append((k, kind, draw(st.integers(max(0, k - 30), k)), draw(st.integers(0, 4000))))
    return out


def _forge_egm(kind: str, k: int, j: int, arg: int) -> bytes:
    if kind == "copy":
        return _egm(j)
    if kind == "flip":
        raw = _egm(j)
        return _flip(raw, arg % (len(raw) * 8))
    if kind == "near":
        seq = k + (arg % 9) - 4
        return _egm(j, seqno=seq if seq != k else k + 5)
    if kind == "stale":
        return _egm(max(0, j - 2000))
    a = 100 + arg % 500  # consistent seqno, tm and position, 400+ ms ahead of the host clock
    return _egm(k + a, tm=12_345 + 4 * (k + a))


@settings(max_examples=150, deadline=None)
@given(attacks=egm_attacks())
def test_forged_egm_datagrams_never_publish_nor_displace_a_real_one(
        attacks: list[tuple[int, str, int, int]]) -> None:
    core = EgmIngestCore("127.0.0.1")
    n = max((k for k, *_ in attacks), default=4) + 1
    seen: list[int] = []
    forged = 0
    for k in range(n + 1):
        t = k * 4 * MS + ARRIVAL_NS
        p = core.on_datagram(_egm(k), "127.0.0.1", t, t)
        seen += [p.seq] if p is not None else []
        for a, kind, j, arg in attacks:
            if a == k:
                forged += 1
                q = core.on_datagram(_forge_egm(kind, k, j, arg), "127.0.0.1", t + 10, t + 10)
                seen += [q.seq] if q is not None else []
    assert seen == list(range(n + 1))
    d = core.diag
    assert d.gaps == d.reordered == d.extra["restarts"] == 0
    assert d.received + d.malformed == n + 1 + forged
    assert d.duplicates + d.extra["implausible"] + d.malformed == forged


def test_egm_steps_beyond_the_robot_are_implausible() -> None:
    core = EgmIngestCore("127.0.0.1", limits=EgmLimits(max_speed_mm_s=2000.0,
                                                       max_accel_mm_s2=20_000.0))
    x = core.diag.extra

    def feed(k: int, z: float, t_ms: float | None = None) -> bool:
        t = int((4 * k if t_ms is None else t_ms) * MS)
        return core.on_datagram(encode_robot(_egm_frame(k, z)), "127.0.0.1", t, t) is not None

    # bounds over one 4 ms cycle: 8.1 mm of travel, 0.52 mm off the straight-line prediction
    assert feed(0, 600.0) and feed(1, 600.0) and feed(2, 599.6)  # 0.4 mm off: 50 m/s²
    assert not feed(3, 589.0) and x["implausible_step"] == 1  # 10.6 mm in 4 ms: 2.6 m/s
    assert not feed(3, 598.5) and x["implausible_step"] == 2  # 0.7 mm off the prediction
    assert feed(3, 599.2)  # constant velocity
    assert feed(5, 598.4)  # a lost cycle: the step is judged over 8 ms
    assert not feed(6, 604.0, t_ms=24) and x["implausible_step"] == 3
    assert core.diag.gaps == 1 and x["implausible"] == 3


def test_egm_tm_must_follow_the_seqno_and_silence_reanchors() -> None:
    core = EgmIngestCore("127.0.0.1", stale_ns=50 * MS)
    x = core.diag.extra

    def feed(k: int, tm: int, t_ms: float) -> bool:
        raw = _egm(k, tm=tm)
        return core.on_datagram(raw, "127.0.0.1", int(t_ms * MS), int(t_ms * MS)) is not None

    assert feed(0, 1000, 0) and feed(1, 1004, 4) and feed(2, 1009, 8)  # 5 ms steps: within 2 ms
    assert feed(3, 1011, 12)  # the 3/5 ms steps of a jittery ms clock
    assert not feed(4, 1030, 16) and x["implausible_clock"] == 1
    assert feed(4, 1016, 16)
    assert core.poll(100 * MS, 100 * MS)  # stale; a stalled sender may still resume...
    assert not feed(0, 50, 120) and x["implausible_sequence"] == 1  # ...so a restart is refused
    assert feed(30, 1120, 125)  # it resumed: 25 cycles later, tm advanced alike
    # a second of silence: the stream may come back anywhere (here a restarted controller)
    core.poll(1200 * MS, 1200 * MS)
    assert feed(0, 50, 1200) and x["restarts"] == 1 and feed(1, 54, 1204)
    assert x["implausible"] == 2


def test_a_datagram_arriving_after_the_silence_makes_the_stream_stale_itself() -> None:
    core = EgmIngestCore("127.0.0.1", stale_ns=50 * MS)
    assert core.on_datagram(_egm(0), "127.0.0.1", 0, 0) is not None
    assert core.on_datagram(b"junk", "127.0.0.1", 30 * MS, 30 * MS) is None
    assert core.diag.stale_periods == 0
    assert core.on_datagram(b"junk", "127.0.0.1", 80 * MS, 80 * MS) is None  # arrived 80 ms on
    assert core.diag.stale_periods == 1 and core.diag.state == "stale"
    assert core.on_datagram(bytes(5000), "127.0.0.1", 81 * MS, 81 * MS) is None
    assert core.diag.extra["implausible_size"] == 1 and core.diag.malformed == 2


def test_after_a_stall_the_stream_resumes_and_forged_copies_do_not_take_over() -> None:
    core = EgmIngestCore("127.0.0.1", stale_ns=50 * MS)
    for k in range(100):
        assert core.on_datagram(_egm(k), "127.0.0.1", k * 4 * MS, k * 4 * MS) is not None
    t = 99 * 4 * MS + 80 * MS  # the sender stalled 80 ms; the attacker did not
    assert core.on_datagram(_egm(40), "127.0.0.1", t, t) is None  # a stale copy arrives first
    assert core.diag.state == "stale"
    assert core.on_datagram(_egm(50, seqno=120), "127.0.0.1", t, t) is None  # a forged seqno
    resumed = [core.on_datagram(_egm(k), "127.0.0.1", t + k, t + k) for k in range(100, 121)]
    assert all(p is not None for p in resumed) and resumed[0].stale_before  # the backlog
    assert core.diag.gaps == 0 and core.diag.extra["implausible"] == 2


def test_measured_positions_of_a_restarted_stream_need_no_history() -> None:
    core = EgmIngestCore("127.0.0.1", stale_ns=50 * MS)
    zs = np.linspace(600.0, 598.0, 5)
    for k, z in enumerate(zs):
        assert core.on_datagram(encode_robot(_egm_frame(k, float(z))), "127.0.0.1",
                                k * 4 * MS, k * 4 * MS) is not None
    core.poll(200 * MS, 200 * MS)
    far = encode_robot(_egm_frame(1000, 100.0))  # 4 s later, 500 mm away: fine after silence
    assert core.on_datagram(far, "127.0.0.1", 4000 * MS, 4000 * MS) is not None
    assert core.diag.gaps == 995
