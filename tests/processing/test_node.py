"""The processing node: one implementation, the same bytes however the streams are cut or
interleaved; accurate on the simulated cell; refuses bad tares; flags incomplete cycles."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import replace

import numpy as np
import pytest

from loadcomp.analysis.simulate import SimSession
from loadcomp.processing.live import LiveCompensator, LiveEstimator
from loadcomp.processing.node import CompensationNode, EstimationNode, Output, ProcessingNode
from loadcomp.processing.offline import NodeInputs, collect, run_node, run_windows
from loadcomp.processing.peaks import summarize
from loadcomp.processing.settings import NodeSettings
from loadcomp.processing.streams import EstimateChunk, ForceChunk, PoseChunk, WrenchChunk
from loadcomp.proto import loadcomp_pb2 as pb
from loadcomp.runtime.calibration_file import load_calibration
from loadcomp.runtime.topics import ESTIMATES, POSE, TEST_STATE, TRUTH, WRENCH, relative
from loadcomp.sim import cell_params
from tests.helpers import ROOT
from tests.processing.conftest import CFG, calibrated, estimators, session

TOOL_KG = cell_params(CFG).tool_mass_kg


def _bytes(outs: Iterable[Output]) -> dict[str, list[bytes]]:
    """Every output as the services publish it, per topic."""
    out: dict[str, list[bytes]] = {}
    for o in outs:
        if isinstance(o, (EstimateChunk, ForceChunk)):
            kind = "estimate" if isinstance(o, EstimateChunk) else "force"
            out.setdefault(f"{kind}/{o.estimator}", []).extend(o.payloads())
        else:
            out.setdefault(f"peak/{o.estimator}", []).append(o.SerializeToString())
    return out


def _windowed(sess: SimSession, st: NodeSettings, width_ns: int) -> dict[str, list[bytes]]:
    node = ProcessingNode(st)
    return _bytes(o for outs in run_windows(node, sess.inputs.windows(width_ns)) for o in outs)


def _live(sess: SimSession, st: NodeSettings) -> dict[str, list[bytes]]:
    """What the two live services publish: one message at a time in log order, each estimate
    crossing the bus as a message and arriving one input message later."""
    est, comp = EstimationNode(st, live=False), CompensationNode(st, live=False)
    outs: list[Output] = []
    in_flight: list[bytes] = []
    for r in sess.raw:
        rel = relative(r.topic)
        arrived, in_flight = in_flight, []
        ests: list[EstimateChunk] = []
        if rel == POSE:
            p = PoseChunk.from_messages([pb.Pose.FromString(r.data)])
            ests = est.on_poses(p)
            outs.extend(comp.on_poses(p))
        elif rel == WRENCH:
            w = WrenchChunk.from_messages([pb.Wrench.FromString(r.data)])
            ests = est.on_wrenches(w)
            outs.extend(comp.on_wrenches(w))
        elif rel == TEST_STATE:
            s = pb.TestState.FromString(r.data)
            est.on_test_state(s)
            comp.on_test_state(s)
        elif rel == TRUTH:
            tr = pb.Truth.FromString(r.data)
            outs.extend(comp.on_reference(np.array([tr.recv_time_ns]),
                                          np.array([tr.contact_force_n])))
        for e in ests:
            outs.append(e)
            in_flight.extend(e.payloads())
        for b in arrived:
            outs.extend(comp.on_estimates(EstimateChunk.from_messages([pb.Estimate.FromString(b)])))
    return _bytes(outs)


def _services(sess: SimSession, st: NodeSettings) -> dict[str, list[bytes]]:
    """What the two live services publish, fed as they are fed (:mod:`~.processing.live`):
    every message through ``on_message``, the wrenches held until a stage needs them (one
    decision for the held wrenches and the pose or estimates that need them), ``tick`` every
    0.1 s of log time, each output's estimates crossing the bus as one ``EstimateBatch`` that
    arrives one input message later."""
    est, comp = LiveEstimator(st), LiveCompensator(st)
    outs: list[Output] = []
    in_flight: list[bytes] = []

    def estimated(chunks: list[EstimateChunk]) -> None:
        if chunks:
            outs.extend(chunks)
            batch = pb.EstimateBatch()
            for c in chunks:
                c.add_to(batch)
            in_flight.append(batch.SerializeToString())

    next_tick = 0
    for r in sess.raw:
        if r.log_time >= next_tick:
            estimated(est.tick())
            outs.extend(comp.tick())
            next_tick = r.log_time + 100_000_000
        rel = relative(r.topic)
        arrived, in_flight = in_flight, []
        if rel in est.topics:
            estimated(est.on_message(rel, r.data))
        if rel in comp.topics:
            outs.extend(comp.on_message(rel, r.data))
        for b in arrived:
            outs.extend(comp.on_message(ESTIMATES, b))
    estimated(est.tick())
    for b in in_flight:
        outs.extend(comp.on_message(ESTIMATES, b))
    outs.extend(comp.tick())
    return _bytes(outs)


@pytest.mark.parametrize("variant", ["all-on", "ablations"])
def test_the_node_gives_the_same_bytes_however_the_streams_are_cut(variant: str) -> None:
    sess = session("TA22-50mm-120cpm-8x")
    st = calibrated().with_estimators(estimators("diff", "ldd", "kf", "savgol", "harmonic"))
    if variant == "all-on":  # the settling inverted too, as the shipped calibration file's
        settling = load_calibration(ROOT / "cell1.calibration.yaml").loadcell.settling
        assert settling is not None
        st = replace(st, calibration=replace(st.calibration, settle_fraction=settling.fraction,
                                             settle_time_s=settling.time_s))
    if variant == "ablations":
        st = replace(st, align_clocks=False, delay_matching=False,
                     calibration=replace(st.calibration, filter_hz=None), match_filter_hz=8.0)
    wide = _windowed(sess, st, 100_000_000)
    assert all(len(v) > 0 for v in wide.values()) and len(wide) == 15
    assert _windowed(sess, st, 7_000_000) == wide  # (a second run: deterministic too)
    live = _live(sess, st)
    assert live.keys() == wide.keys()
    for topic in wide:
        assert live[topic] == wide[topic], topic
    services = _services(sess, st)
    assert services.keys() == wide.keys()
    for topic in wide:
        assert services[topic] == wide[topic], topic


def _dev_kgf(peaks: list[pb.Peak], raw: bool = False) -> float:
    use = [p for p in peaks if p.counted and p.HasField("reference_force_n")]
    s = summarize([p.raw_peak_force_n if raw else p.peak_force_n for p in use],
                  [p.reference_force_n for p in use], free_air=use[0].free_air)
    assert s.mean_dev_kgf is not None
    return s.mean_dev_kgf


@pytest.mark.parametrize("case", ["TA22-80mm-120cpm-40x", "free-80mm-120cpm-40x"])
def test_compensated_force_is_f_mes_plus_m_times_the_paired_estimate(case: str) -> None:
    """The node's contract, whatever the cell: the tare weighs the tool, every tared force is
    F_mes + m·a(t + D) with the estimate interpolated at t + D, and the inertia mattered. (The
    accuracy on the simulated cell is the campaign's figure, not a test.)"""
    res = run_node(session(case).inputs, calibrated().with_estimators(estimators("diff", "fcfe")))
    assert len(res.tares) == 1 and res.tares[0].ok
    assert res.tares[0].m_tool_kg == pytest.approx(TOOL_KG, abs=0.02)
    for name in ("diff", "fcfe"):
        f, e = res.forces[name], res.estimates[name]
        a = np.interp(f.time_ns + round(e.delay_s * 1e9), e.time_ns, e.a_mm_s2)
        m = f.tared
        np.testing.assert_allclose(f.fz_comp_n[m], f.fz_mes_n[m] + a[m] * 1e-3 * f.m_tool_kg[m],
                                   atol=0.02)  # np.interp vs the integer-ns interpolation
        assert sum(p.counted for p in res.peaks[name]) >= 10
    assert abs(_dev_kgf(res.peaks["diff"], raw=True)) > 1.0  # 6.3 kg at ≈ 1 g: it mattered


def test_free_air_peaks_are_the_force_at_the_bottom_with_zero_reference() -> None:
    sess = session("free-80mm-120cpm-40x")
    res = run_node(sess.inputs, calibrated().with_estimators(estimators("diff")))
    p = [x for x in res.peaks["diff"] if x.counted]
    assert all(x.free_air and x.reference_force_n == 0.0 for x in p)
    assert 75.0 < np.mean([x.depth_mm for x in p]) < 81.0  # the regulator converging
    # uncompensated: F_mes ≈ −m·a_true at the bottom (the simulator's true acceleration); the
    # box's filter is not the first-order one the calibration inverts, hence the tolerance
    a_b = np.interp([x.time_ns for x in p], sess.truth_t_ns, sess.truth.a_true_mm_s2)
    raw = np.array([x.raw_peak_force_n for x in p])
    assert np.mean(np.abs(raw + TOOL_KG * a_b * 1e-3)) < 0.15 * np.mean(np.abs(raw))
    assert np.mean(raw) < -15.0


def test_a_tare_window_with_motion_is_refused_and_nothing_is_compensated() -> None:
    inp = session("TA22-50mm-120cpm-8x").inputs
    # the running flag "rises" during the compressions: the window before it is not at rest
    i, first = next((i, s) for i, s in enumerate(inp.states) if s.running)
    moved = pb.TestState()
    moved.CopyFrom(first)
    moved.recv_time_ns = first.recv_time_ns + 3_000_000_000
    states = [s for s in inp.states if not s.running or s.recv_time_ns > moved.recv_time_ns]
    states.insert(1, moved)
    res = run_node(replace(inp, states=states), calibrated().with_estimators(estimators("diff")))
    assert len(res.tares) == 1 and not res.tares[0].ok
    assert "not stationary" in res.tares[0].reason
    f = res.forces["diff"]
    assert not f.tared.any()
    assert np.array_equal(f.fz_comp_n, f.fz_cal_n)
    # every compression is then incomplete ("not tared") and none is counted
    pk = res.peaks["diff"]
    assert pk and not any(p.counted for p in pk)
    assert all("not tared" in p.incomplete_reason for p in pk)


def test_without_truth_a_known_spring_gives_the_reference() -> None:
    inp = session("TA22-50mm-120cpm-40x").inputs
    st = calibrated().with_estimators(estimators("diff"))
    with_truth = [p for p in run_node(inp, st).peaks["diff"] if p.counted]
    spring = replace(st, peaks=replace(st.peaks, spring_rate_n_mm=14.60, preload_n=5.0))
    no_truth = [p for p in run_node(replace(inp, reference=None), spring).peaks["diff"]
                if p.counted]
    assert len(no_truth) == len(with_truth) >= 10
    ref_t = np.array([p.reference_force_n for p in with_truth])
    ref_s = np.array([p.reference_force_n for p in no_truth])
    # F = preload + k·(encoder depth − δ(F)) from the robot's own depth misses the arm's
    # dynamic overshoot at the bottom (the tool goes deeper than encoder + static δ): low by
    # k × a millimetre or two — why the lab's reference is rate × interferometer depth
    gap = ref_t - ref_s
    assert np.all(gap > 0) and np.max(gap) < 14.60 * 3.0
    # (the peak's depth subtracts δ at the compensated peak, the reference δ at itself)
    np.testing.assert_allclose(ref_s, 5.0 + 14.60 * np.array([p.depth_mm for p in no_truth]),
                               rtol=2e-3)


def _without(inp: NodeInputs, lo_ns: int, hi_ns: int) -> NodeInputs:
    """The inputs with the wrenches received in [lo, hi) gone (a dead Net F/T), the first one
    after the outage flagged as the ingest does (records missing, stale before)."""
    w = inp.wrench
    keep = (w.recv_time_ns < lo_ns) | (w.recv_time_ns >= hi_ns)
    idx = np.flatnonzero(keep)
    gap = np.zeros(len(idx), dtype=np.int64)
    after = int(np.searchsorted(w.recv_time_ns[idx], hi_ns))
    gap[after] = len(w) - len(idx)
    flags = WrenchChunk.flags_of(gap, gap > 0, np.zeros(len(idx), bool), np.zeros(len(idx), bool))
    return replace(inp, wrench=WrenchChunk(w.seq[idx], w.source_time_ns[idx],
                                           w.recv_time_ns[idx], w.ft_sequence[idx],
                                           w.force_n[idx], gap, flags))


def test_a_cycle_with_a_gap_is_incomplete_never_counted_and_says_why() -> None:
    inp = session("TA22-50mm-120cpm-40x").inputs
    st = calibrated().with_estimators(estimators("diff"))
    good = run_node(inp, st).peaks["diff"]
    counted = [p for p in good if p.counted]
    victim = counted[len(counted) // 2]
    t = victim.recv_time_ns
    res = run_node(_without(inp, t - 50_000_000, t + 50_000_000), st)
    bad = {p.cycle: p for p in res.peaks["diff"]}
    hit = bad[victim.cycle]
    assert hit.incomplete and not hit.counted
    assert "force gap" in hit.incomplete_reason
    # the other compressions are untouched
    others = [p for p in res.peaks["diff"] if not p.incomplete and p.counted]
    assert len(others) == len(counted) - 1


def test_collect_and_counters() -> None:
    sess = session("TA22-50mm-120cpm-8x")
    st = calibrated().with_estimators(estimators("diff", "rts"))
    node = ProcessingNode(st)
    res = collect(st, node, run_windows(node, sess.inputs.windows(100_000_000)),
                  sess.inputs.pose)
    assert len(res.estimates["rts"]) == len(res.estimates["diff"]) == len(sess.inputs.pose)
    assert not res.estimates["rts"].causal and res.estimates["diff"].causal
    assert res.counters.poses == len(sess.inputs.pose)
    assert res.counters.wrenches == len(sess.inputs.wrench)
    assert res.counters.peaks == sum(len(v) for v in res.peaks.values()) > 0
    assert res.late_forces == {"diff": 0, "rts": 0}


def _box(t_ns: int, index: int, cutoff: float, **kw: object) -> pb.NetFtConfig:
    return pb.NetFtConfig(recv_time_ns=t_ns, rdt_rate_hz=1000, filter_index=index,
                          filter_cutoff_hz=cutoff, **kw)  # type: ignore[arg-type]


@pytest.mark.parametrize(("box", "why"), [
    ((5, 35.0), "the box filters at 35 Hz"),
    ((7, 8.0), ""),
])
def test_a_box_that_filters_otherwise_than_configured_is_not_compensated(
        box: tuple[int, float], why: str) -> None:
    inp = session("TA22-50mm-120cpm-8x").inputs
    st = calibrated().with_estimators(estimators("diff"))
    assert st.calibration.filter_hz == 8.0
    t0 = int(inp.wrench.recv_time_ns[0])
    res = run_node(replace(inp, boxes=[_box(t0, *box)]), st)
    pk = [p for p in res.peaks["diff"] if p.step >= 0]
    if why:
        assert not res.forces["diff"].tared.any()
        assert pk and not any(p.counted for p in pk)
        assert all("Net F/T settings differ" in p.incomplete_reason for p in pk)
    else:
        assert sum(p.counted for p in pk) > 0


def test_a_box_whose_stream_runs_otherwise_than_its_page_is_not_compensated() -> None:
    inp = session("TA22-50mm-120cpm-8x").inputs
    st = calibrated().with_estimators(estimators("diff"))
    t0 = int(inp.wrench.recv_time_ns[0])
    node = ProcessingNode(st)
    node.on_box(_box(t0, 7, 8.0, rate_mismatch=True, measured_rate_hz=500.0))
    assert any("although its page says 1000 Hz" in e for e in node.comp.force.events)
    res = run_node(replace(inp, boxes=[_box(t0, 7, 8.0, rate_mismatch=True,
                                            measured_rate_hz=500.0)]), st)
    assert not res.forces["diff"].tared.any()
