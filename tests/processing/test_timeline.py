"""Clock maps: the same integers however a stream is cut into chunks (and as the textbook
sample-by-sample algorithm), the offset and skew are recovered, outputs are monotonic."""

from __future__ import annotations

from collections import deque

import numpy as np
import pytest

from loadcomp.processing.timeline import (
    WRAP32,
    ClockMap,
    StreamTimeline,
    TimelineSpec,
    lower_hull_line,
)


def _oracle(spec: TimelineSpec, counter: np.ndarray, recv: np.ndarray) -> np.ndarray:
    """The module docstring's algorithm sample by sample, in plain Python (a test oracle)."""
    out: list[int] = []
    last_c: int | None = None
    n = 0
    pts: deque[tuple[int, int]] = deque(maxlen=spec.window_blocks)
    s0 = cur_b = cur_d = cur_s = 0
    line = None
    first = True
    last_t: int | None = None
    for c, r in zip(counter.tolist(), recv.tolist(), strict=True):
        if not spec.align:
            t = r
        else:
            delta = 0 if last_c is None else (c - last_c) % WRAP32
            if last_c is None or delta > spec.max_jump:
                n, pts, line, first = 0, deque(maxlen=spec.window_blocks), None, True
            else:
                n += delta
            last_c = c
            s = n * spec.num // spec.den
            d = r - s
            if first:
                s0, cur_b, cur_d, cur_s, first = s, 0, d, s, False
            else:
                b = (s - s0) // spec.block_ns
                if b > cur_b:
                    pts.append((cur_s, cur_d))
                    line = lower_hull_line(pts)
                    cur_b, cur_d, cur_s = b, d, s
                elif d < cur_d:
                    cur_d, cur_s = d, s
            est = s + cur_d if line is None else \
                s + line.d_ref + round(line.slope * float(s - line.s_ref))
            t = min(r, est)
        if last_t is not None and t <= last_t:
            t = last_t + 1
        last_t = t
        out.append(t)
    return np.array(out, dtype=np.int64)


def _chunked(spec: TimelineSpec, counter: np.ndarray, recv: np.ndarray, step: int
             ) -> tuple[np.ndarray, StreamTimeline]:
    tl = StreamTimeline(spec)
    parts = [tl.map(counter[a:a + step], recv[a:a + step]) for a in range(0, len(recv), step)]
    return np.concatenate(parts), tl


def timeline_batch(spec: TimelineSpec, counter: np.ndarray, recv: np.ndarray) -> np.ndarray:
    return _chunked(spec, counter, recv, len(recv))[0]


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
        assert int(line.offsets(np.array([s]))[0]) <= d
    # the hull edge under the mean s = 20 is (10, 4)-(30, 2)
    assert (line.s_ref, line.d_ref) == (10, 4)
    assert line.slope == pytest.approx(-0.1)
    assert lower_hull_line([(5, 7)]).slope == 0.0


@pytest.mark.parametrize("true_period_ns", [4_000_000, 4_032_000])
def test_any_chunking_gives_the_sample_by_sample_integers(true_period_ns: int) -> None:
    seq, recv, _ = _stream(20_000, 4_000_000, true_period_ns, 1_700_000_000_000_000_000, 3)
    spec = TimelineSpec.egm(0.004)
    ref = _oracle(spec, seq, recv)
    for step in (1, 7, 250, 20_000):
        assert np.array_equal(_chunked(spec, seq, recv, step)[0], ref), step
    assert np.all(np.diff(ref) > 0)
    assert np.all(ref <= recv)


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
    stream, tl = _chunked(spec, seq, recv, 1)
    assert np.array_equal(stream, _oracle(spec, seq, recv))
    assert np.array_equal(stream, timeline_batch(spec, seq, recv))
    assert tl.segments == 2
    assert np.all(np.diff(stream) > 0)


def test_clock_map_first_block_uses_the_running_minimum() -> None:
    s = np.arange(10, dtype=np.int64) * 1000
    r = s + np.array([50, 40, 60, 30, 30, 70, 20, 90, 90, 90], dtype=np.int64)
    m = ClockMap(1_000_000, 4)
    stream = np.concatenate([m.estimate(s[i:i + 1], r[i:i + 1]) for i in range(10)])
    assert stream.tolist() == (s + np.minimum.accumulate(r - s)).tolist()
    whole = ClockMap(1_000_000, 4).estimate(s, r)
    assert np.array_equal(stream, whole)


def test_without_alignment_the_receive_time_is_used() -> None:
    seq, recv, _ = _stream(1000, 4_000_000, 4_000_000, 10**18, 1)
    t = timeline_batch(TimelineSpec.egm(0.004, align=False), seq, recv)
    assert np.array_equal(t, np.maximum.accumulate(recv - np.arange(1000)) + np.arange(1000))


def test_the_net_ft_counter_over_months_does_not_overflow() -> None:
    spec = TimelineSpec.netft()
    n = np.array([0, 7000, 7000 * 86_400 * 60], dtype=np.int64)  # 60 days of 7 kHz counts
    assert spec.source_ns(n).tolist() == [0, 1_000_000_000, 86_400 * 60 * 1_000_000_000]
