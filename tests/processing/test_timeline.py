"""Clock maps: streaming == batch, the offset and skew are recovered, outputs are monotonic."""

from __future__ import annotations

import numpy as np
import pytest

from loadcomp.processing.timeline import (
    ClockMap,
    StreamTimeline,
    TimelineSpec,
    clock_map_batch,
    lower_hull_line,
    timeline_batch,
)


def _stream(n: int, period_ns: int, true_period_ns: int, offset_ns: int, seed: int,
            spikes: bool = True) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Counter (seq), host receive times and the true host sample times."""
    rng = np.random.default_rng(seed)
    k = np.arange(n, dtype=np.int64)
    true_t = offset_ns + k * true_period_ns
    lat = 300_000 + rng.exponential(200_000, n)
    if spikes:
        lat += np.where(rng.random(n) < 0.01, rng.random(n) * 5e6, 0.0)
    recv = true_t + lat.astype(np.int64)
    return k + 1, recv, true_t


def test_lower_hull_line_is_below_points_and_spans_the_mean() -> None:
    pts = [(0, 10), (10, 4), (20, 6), (30, 2), (40, 9)]
    line = lower_hull_line(pts)
    for s, d in pts:
        assert line.offset(s) <= d
    # the hull edge under the mean s = 20 is (10, 4)-(30, 2)
    assert (line.s_ref, line.d_ref) == (10, 4)
    assert line.slope == pytest.approx(-0.1)
    assert lower_hull_line([(5, 7)]).slope == 0.0


@pytest.mark.parametrize("true_period_ns", [4_000_000, 4_032_000])
def test_streaming_and_batch_give_the_same_integers(true_period_ns: int) -> None:
    seq, recv, _ = _stream(20_000, 4_000_000, true_period_ns, 1_700_000_000_000_000_000, 3)
    spec = TimelineSpec.egm(0.004)
    tl = StreamTimeline(spec)
    stream = np.array([tl.map(int(c), int(r)) for c, r in zip(seq, recv, strict=True)])
    batch = timeline_batch(spec, seq, recv)
    assert np.array_equal(stream, batch)
    assert np.all(np.diff(batch) > 0)
    assert np.all(batch <= recv)


def test_the_map_recovers_sample_times_and_skew() -> None:
    # a controller cycle of 4.032 ms counted as 4 ms: 0.8 % skew the fit must absorb
    seq, recv, true_t = _stream(30_000, 4_000_000, 4_032_000, 1_700_000_000_000_000_000, 5)
    t = timeline_batch(TimelineSpec.egm(0.004), seq, recv)
    err = (t - true_t)[2_000:]  # after the first blocks
    # mapped = true time + the minimum latency (0.3 ms), within a few tens of µs; the raw
    # receive times scatter by the jitter (0.2 ms exponential, 1 % spikes up to 5 ms)
    assert abs(float(np.median(err)) - 300_000) < 60_000
    assert float(np.percentile(np.abs(err - 300_000), 99)) < 120_000
    assert float(np.percentile(recv[2_000:] - true_t[2_000:] - 300_000, 99)) > 500_000


def test_counter_wrap_and_restart() -> None:
    seq = (np.arange(5000, dtype=np.int64) + (1 << 32) - 2500) % (1 << 32)
    recv = 1_000_000_000 + np.arange(5000, dtype=np.int64) * 4_000_000 + 250_000
    seq[4000:] = np.arange(1000)  # the controller restarted: a new segment
    spec = TimelineSpec.egm(0.004)
    tl = StreamTimeline(spec)
    stream = np.array([tl.map(int(c), int(r)) for c, r in zip(seq, recv, strict=True)])
    assert np.array_equal(stream, timeline_batch(spec, seq, recv))
    assert tl.segments == 2
    assert np.all(np.diff(stream) > 0)


def test_clock_map_first_block_uses_the_running_minimum() -> None:
    s = np.arange(10, dtype=np.int64) * 1000
    r = s + np.array([50, 40, 60, 30, 30, 70, 20, 90, 90, 90], dtype=np.int64)
    m = ClockMap(1_000_000, 4)
    stream = [m.estimate(int(a), int(b)) for a, b in zip(s, r, strict=True)]
    assert stream == (s + np.minimum.accumulate(r - s)).tolist()
    assert np.array_equal(np.array(stream), clock_map_batch(s, r, 1_000_000, 4))


def test_without_alignment_the_receive_time_is_used() -> None:
    seq, recv, _ = _stream(1000, 4_000_000, 4_000_000, 10**18, 1)
    t = timeline_batch(TimelineSpec.egm(0.004, align=False), seq, recv)
    assert np.array_equal(t, np.maximum.accumulate(recv - np.arange(1000)) + np.arange(1000))
