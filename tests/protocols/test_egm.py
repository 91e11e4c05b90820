"""EGM: EgmRobot encode/decode, and the ingest core fed random and mutated datagrams."""

from __future__ import annotations

import math

from hypothesis import given, settings
from hypothesis import strategies as st

from loadcomp.proto import egm_pb2
from loadcomp.protocols.egm import (
    MalformedDatagram,
    RobotFrame,
    cycle_tm_ms,
    decode_robot,
    encode_robot,
)
from loadcomp.protocols.ingest import EgmIngestCore

finite = st.floats(-1e6, 1e6, allow_nan=False)


@st.composite
def frames(draw: st.DrawFn) -> RobotFrame:
    joints = tuple(draw(st.lists(finite, min_size=6, max_size=7)))
    return RobotFrame(
        seqno=draw(st.integers(0, 2**32 - 1)), tm_ms=draw(st.integers(0, 2**32 - 1)),
        time_ns=draw(st.integers(0, 2**62)) // 1000 * 1000,
        x_mm=draw(finite), y_mm=draw(finite), z_mm=draw(finite),
        planned_x_mm=draw(finite), planned_y_mm=draw(finite), planned_z_mm=draw(finite),
        joints_deg=joints, planned_joints_deg=joints[::-1],
        quaternion=(0.5, -0.5, 0.5, 0.5), motors_on=draw(st.booleans()),
        rapid_running=draw(st.booleans()), mci_running=draw(st.booleans()),
        utilization_rate=draw(st.floats(0, 100)), move_index=draw(st.integers(0, 2**32 - 1)),
    )


@settings(max_examples=150, deadline=None)
@given(f=frames())
def test_every_field_survives_the_wire(f: RobotFrame) -> None:
    p = decode_robot(encode_robot(f), recv_time_ns=11, recv_mono_ns=22)
    assert (p.seq, p.robot_tm_ms, p.source_time_ns) == (f.seqno, f.tm_ms, f.time_ns)
    assert (p.x_mm, p.y_mm, p.z_mm) == (f.x_mm, f.y_mm, f.z_mm)
    assert (p.planned_x_mm, p.planned_y_mm, p.planned_z_mm) == (
        f.planned_x_mm, f.planned_y_mm, f.planned_z_mm)
    assert (p.qw, p.qx, p.qy, p.qz) == f.quaternion
    assert (p.planned_qw, p.planned_qx, p.planned_qy, p.planned_qz) == f.quaternion
    assert tuple(p.joints_deg) == tuple(f.joints_deg)
    assert tuple(p.planned_joints_deg) == tuple(f.planned_joints_deg)
    assert p.motors_on == f.motors_on and p.rapid_running == f.rapid_running
    assert p.mci_state == (3 if f.mci_running else 2)
    assert p.mtype == egm_pb2.EgmHeader.MSGTYPE_DATA
    assert p.utilization_pct == f.utilization_rate and p.move_index == f.move_index
    assert (p.recv_time_ns, p.recv_mono_ns) == (11, 22)


def test_the_message_is_complete_as_a_controller_sends_it() -> None:
    f = RobotFrame(1, 2, 3_000_000, 1, 2, 3, 1, 2, 3, (0.0,) * 6, (0.0,) * 6)
    m = egm_pb2.EgmRobot.FromString(encode_robot(f))
    assert m.IsInitialized()
    for name in ("header", "feedBack", "planned", "motorState", "mciState", "mciConvergenceMet",
                 "testSignals", "rapidExecState", "measuredForce", "utilizationRate",
                 "moveIndex", "CollisionInfo", "RAPIDfromRobot"):
        assert m.HasField(name), name
    for part in (m.feedBack, m.planned):
        assert part.cartesian.HasField("euler") and part.time.IsInitialized()


def _valid(seqno: int = 7) -> bytes:
    tm = 4 * seqno % 2**32  # the controller's cycle clock
    return encode_robot(RobotFrame(seqno, tm, 10**18, 1, 2, 3, 1, 2, 3, (0.0,) * 6, (0.0,) * 6))


def _feed(core: EgmIngestCore, datagrams: list[bytes], source: str = "127.0.0.1") -> int:
    published = 0
    for i, d in enumerate(datagrams):
        if core.on_datagram(d, source, 1000 + i, 2000 + i) is not None:
            published += 1
    return published


def _sample_implausible(core: EgmIngestCore) -> int:
    x = core.diag.extra
    return int(x["implausible"] - x["implausible_size"])


@settings(max_examples=300, deadline=None)
@given(data=st.lists(st.binary(max_size=300), max_size=20))
def test_random_datagrams_never_escape_and_are_all_counted(data: list[bytes]) -> None:
    core = EgmIngestCore("127.0.0.1")
    published = _feed(core, data)
    d = core.diag
    assert d.received + d.malformed + d.rejected + d.extra["implausible_size"] == len(data)
    assert published == d.received - d.duplicates - _sample_implausible(core)


@st.composite
def mutated(draw: st.DrawFn) -> bytes:
    raw = bytearray(_valid(draw(st.integers(0, 2**32 - 1))))
    for _ in range(draw(st.integers(1, 6))):
        op = draw(st.sampled_from(["flip", "cut", "insert", "delete"]))
        pos = draw(st.integers(0, len(raw)))
        if op == "flip" and pos < len(raw):
            raw[pos] ^= 1 << draw(st.integers(0, 7))
        elif op == "cut":
            del raw[pos:]
        elif op == "insert":
            raw[pos:pos] = draw(st.binary(min_size=1, max_size=8))
        elif op == "delete" and pos < len(raw):
            del raw[pos]
    return bytes(raw)


@settings(max_examples=400, deadline=None)
@given(data=st.lists(mutated(), min_size=1, max_size=10))
def test_mutated_datagrams_decode_or_are_counted_malformed(data: list[bytes]) -> None:
    core = EgmIngestCore("127.0.0.1")
    parsed = 0
    for i, d in enumerate(data):
        try:
            decode_robot(d, i, i)
            parsed += 1
        except MalformedDatagram:
            continue
    out = [core.on_datagram(d, "127.0.0.1", 1000 + i, 2000 + i) for i, d in enumerate(data)]
    assert core.diag.received == parsed and core.diag.received + core.diag.malformed == len(data)
    for p in out:  # whatever got through is a finite pose inside the workspace
        if p is not None:
            assert all(math.isfinite(v) and abs(v) < 3200 for v in (p.x_mm, p.y_mm, p.z_mm))


def test_specific_bad_inputs_are_malformed_with_a_reason() -> None:
    core = EgmIngestCore("127.0.0.1")
    no_pos = egm_pb2.EgmRobot()
    no_pos.header.seqno = 1
    sensor = egm_pb2.EgmRobot.FromString(_valid())
    sensor.header.mtype = egm_pb2.EgmHeader.MSGTYPE_CORRECTION  # an EgmSensor sent back at us
    no_seq = egm_pb2.EgmRobot.FromString(_valid())
    no_seq.header.ClearField("seqno")
    cases = {
        "without feedBack": no_pos.SerializeToString(),
        "not DATA": sensor.SerializeToString(),
        "without header.seqno": no_seq.SerializeToString(),
        "not an EgmRobot": b"\xff\xff\xff",
    }
    for reason, payload in cases.items():
        assert core.on_datagram(payload, "127.0.0.1", 0, 0) is None
        assert reason in core.diag.last_error, (reason, core.diag.last_error)
    assert core.diag.malformed == len(cases) and core.diag.received == 0


def test_parsed_but_not_finite_or_outside_the_workspace_is_implausible() -> None:
    core = EgmIngestCore("127.0.0.1")
    nan = egm_pb2.EgmRobot.FromString(_valid())
    nan.feedBack.cartesian.pos.z = float("nan")
    far = egm_pb2.EgmRobot.FromString(_valid())
    far.feedBack.cartesian.pos.z = 1.1e22  # the bogus pose
    planned = egm_pb2.EgmRobot.FromString(_valid())
    planned.planned.cartesian.pos.x = -9000.0
    for m in (nan, far, planned):
        assert core.on_datagram(m.SerializeToString(), "127.0.0.1", 0, 0) is None
    x = core.diag.extra
    assert (x["implausible_value"], x["implausible_range"], x["implausible"]) == (1, 2, 3)
    assert core.diag.received == 3 and core.diag.malformed == 0
    assert "implausible (range)" in core.diag.last_error

def test_datagrams_from_another_address_are_rejected() -> None:
    core = EgmIngestCore("127.0.0.1")
    assert core.on_datagram(_valid(), "127.0.0.2", 0, 0) is None
    assert core.diag.rejected == 1 and core.diag.received == 0
    assert EgmIngestCore(None).on_datagram(_valid(), "127.0.0.2", 0, 0) is not None


def test_stale_stream_flags_and_events() -> None:
    core = EgmIngestCore("127.0.0.1", stale_ns=50_000_000)
    ms = 1_000_000
    assert core.on_datagram(_valid(1), "127.0.0.1", 0, 0) is not None
    assert not core.poll(50 * ms, 50 * ms)  # exactly 50 ms: not yet
    assert core.poll(51 * ms, 51 * ms)
    assert core.diag.state == "stale" and core.diag.stale_periods == 1
    assert not core.poll(80 * ms, 80 * ms)  # one period, one event
    p = core.on_datagram(_valid(5), "127.0.0.1", 200 * ms, 200 * ms)
    assert p is not None and p.stale_before and p.silent_ns_before == 200 * ms
    assert p.gap_before == 3
    ev = core.monitor.take_events()
    assert [(e.stale, e.last_seq, e.next_seq) for e in ev] == [(True, 1, 0), (False, 1, 5)]
    assert ev[1].silent_ns == 200 * ms and core.diag.state == "ok"


def test_header_tm_is_the_controllers_cycle_clock() -> None:
    assert [cycle_tm_ms(k, 4_000_000, 100) for k in range(4)] == [100, 104, 108, 112]
    steps = {cycle_tm_ms(k + 1, 4_032_000, 0) - cycle_tm_ms(k, 4_032_000, 0) for k in range(500)}
    assert steps == {4, 5}  # a 4.032 ms cycle on a whole-ms clock
    assert cycle_tm_ms(1, 4_000_000, 2**32 - 2) == 2  # wraps like the uint32 field
