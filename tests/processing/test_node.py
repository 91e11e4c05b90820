"""The processing node: streaming == vectorised (bit for bit), accurate, refuses bad tares."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from loadcomp.analysis.simulate import batch_outputs, stream_outputs
from loadcomp.processing.node import run_batch
from loadcomp.processing.peaks import summarize
from loadcomp.proto import loadcomp_pb2 as pb
from loadcomp.recording.replay import assemble
from loadcomp.sim import cell_params
from tests.processing.conftest import CFG, calibrated, estimators, session

CFG_SIM = cell_params(CFG)


def _payloads(outputs) -> dict[str, list[bytes]]:  # type: ignore[no-untyped-def]
    out = {}
    for oc in outputs.channels:
        b, o = assemble(oc.parts(0, len(oc))) if len(oc) else (np.zeros(0, np.uint8), [0])
        out[oc.topic] = [bytes(b[o[i]:o[i + 1]]) for i in range(len(oc))]
    return out


@pytest.mark.parametrize("variant", ["all-on", "ablations"])
def test_streaming_node_and_batch_engine_write_the_same_bytes(variant: str) -> None:
    chans, inp = session("TA22-50mm-120cpm-8x")
    st = calibrated().with_estimators(estimators("diff", "ldd", "kf", "savgol", "harmonic"))
    if variant == "ablations":
        st = replace(st, align_clocks=False, delay_matching=False,
                     calibration=replace(st.calibration, filter_hz=None), match_filter_hz=8.0)
    res = run_batch(inp, st)
    assert not res.needs_stream, res.reasons
    batch = _payloads(batch_outputs(res, inp, chans))
    stream = _payloads(stream_outputs(chans, st))
    assert batch.keys() == stream.keys()
    for topic in batch:
        assert batch[topic] == stream[topic], topic
    assert all(len(v) > 0 for v in batch.values())
    # and a second batch run is identical
    again = _payloads(batch_outputs(run_batch(inp, st), inp, chans))
    assert again == batch


def _dev_kgf(peaks: list[pb.Peak], raw: bool = False) -> float:
    use = [p for p in peaks if p.counted and p.HasField("reference_force_n")]
    s = summarize([p.raw_peak_force_n if raw else p.peak_force_n for p in use],
                  [p.reference_force_n for p in use], free_air=use[0].free_air)
    assert s.mean_dev_kgf is not None
    return s.mean_dev_kgf


TOOL_KG = CFG_SIM.tool_mass_kg


@pytest.mark.parametrize("case", ["TA22-80mm-120cpm-40x", "free-80mm-120cpm-40x"])
def test_compensated_force_is_f_mes_plus_m_times_the_paired_estimate(case: str) -> None:
    """The node's contract, whatever the cell: the tare weighs the tool, every tared force is
    F_mes + m·a(t + D) with the estimate interpolated at t + D, and the inertia mattered. (The
    accuracy on the simulated cell is the campaign's figure, not a test: earning it back on
    the cell with the real dynamics is the next issue.)"""
    _chans, inp = session(case)
    res = run_batch(inp, calibrated().with_estimators(estimators("diff", "fcfe")))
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
    chans, inp = session("free-80mm-120cpm-40x")
    res = run_batch(inp, calibrated().with_estimators(estimators("diff")))
    p = [x for x in res.peaks["diff"] if x.counted]
    assert all(x.free_air and x.reference_force_n == 0.0 for x in p)
    assert 75.0 < np.mean([x.depth_mm for x in p]) < 81.0  # the regulator converging
    # uncompensated: F_mes ≈ −m·a_true at the bottom (the simulator's true acceleration); the
    # box's filter is not the first-order one the calibration inverts, hence the tolerance
    tru = chans["cell1/sim/truth"].decode(pb.Truth.DESCRIPTOR, ["recv_time_ns", "a_true_mm_s2"])
    a_b = np.interp([x.time_ns for x in p], tru["recv_time_ns"], tru["a_true_mm_s2"])
    raw = np.array([x.raw_peak_force_n for x in p])
    assert np.mean(np.abs(raw + TOOL_KG * a_b * 1e-3)) < 0.15 * np.mean(np.abs(raw))
    assert np.mean(raw) < -15.0


def test_a_tare_window_with_motion_is_refused_and_nothing_is_compensated() -> None:
    _chans, inp = session("TA22-50mm-120cpm-8x")
    # the running flag "rises" during the compressions: the window before it is not at rest
    li, first = next((li, s) for li, s in inp.states if s.running)
    moved = pb.TestState()
    moved.CopyFrom(first)
    moved.recv_time_ns = first.recv_time_ns + 3_000_000_000
    states = [(li, s) for li, s in inp.states
              if not s.running or s.recv_time_ns > moved.recv_time_ns]
    states.insert(1, (li, moved))
    bad = replace(inp, states=states)
    res = run_batch(bad, calibrated().with_estimators(estimators("diff")))
    assert len(res.tares) == 1 and not res.tares[0].ok
    assert "not stationary" in res.tares[0].reason
    f = res.forces["diff"]
    assert not f.tared.any()
    assert np.array_equal(f.fz_comp_n, f.fz_cal_n)


def test_without_truth_a_known_spring_gives_the_reference() -> None:
    _chans, inp = session("TA22-50mm-120cpm-40x")
    st = calibrated().with_estimators(estimators("diff"))
    with_truth = [p for p in run_batch(inp, st).peaks["diff"] if p.counted]
    spring = replace(st, peaks=replace(st.peaks, spring_rate_n_mm=14.60, preload_n=5.0))
    no_truth = [p for p in run_batch(replace(inp, truth=None), spring).peaks["diff"] if p.counted]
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
