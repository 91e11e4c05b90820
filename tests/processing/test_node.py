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
from tests.processing.conftest import calibrated, estimators, session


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


@pytest.mark.parametrize(("case", "limit_kgf"), [("TA22-80mm-120cpm-40x", 0.4),
                                                  ("free-80mm-120cpm-40x", 0.2)])
def test_compensated_peaks_are_within_the_target(case: str, limit_kgf: float) -> None:
    _chans, inp = session(case)
    res = run_batch(inp, calibrated().with_estimators(estimators("diff", "fcfe")))
    assert len(res.tares) == 1 and res.tares[0].ok
    assert res.tares[0].m_tool_kg == pytest.approx(4.5, abs=0.01)
    for name in ("diff", "fcfe"):
        peaks = res.peaks[name]
        assert sum(p.counted for p in peaks) >= 10
        assert abs(_dev_kgf(peaks)) < limit_kgf
    assert abs(_dev_kgf(res.peaks["diff"], raw=True)) > 3.0  # 4.5 kg at ≈ 1 g: it mattered


def test_free_air_peaks_are_the_force_at_the_bottom_with_zero_reference() -> None:
    chans, inp = session("free-80mm-120cpm-40x")
    res = run_batch(inp, calibrated().with_estimators(estimators("diff")))
    p = [x for x in res.peaks["diff"] if x.counted]
    assert all(x.free_air and x.reference_force_n == 0.0 for x in p)
    assert 75.0 < np.mean([x.depth_mm for x in p]) < 81.0  # the regulator converging
    # uncompensated: F_mes = −m·a_true at the bottom (the simulator's true acceleration)
    tru = chans["cell1/sim/truth"].decode(pb.Truth.DESCRIPTOR, ["recv_time_ns", "a_true_mm_s2"])
    a_b = np.interp([x.time_ns for x in p], tru["recv_time_ns"], tru["a_true_mm_s2"])
    raw = np.array([x.raw_peak_force_n for x in p])
    assert np.mean(np.abs(raw + 4.5 * a_b * 1e-3)) < 0.3
    assert np.mean(raw) < -40.0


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
    # F = preload + k·(encoder depth − δ(F)): within the spring law's and the depth's errors
    assert np.max(np.abs(ref_s - ref_t)) < 0.01 * np.mean(ref_t)
