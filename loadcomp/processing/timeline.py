"""Clock handling: the EGM and Net F/T samples on one timeline, the host's.

Both streams arrive on the host with a latency and a jitter; each carries its own source clock:

- EGM: the header ``seqno`` counts controller cycles, so sample k was taken at ``k·T_egm`` on the
  robot's timeline (``T_egm`` nominal 4 ms; a real IRC5 runs 4.032 ms: the fit's slope absorbs
  it). The feedback time (µs) and the header ``tm`` (1 ms) are coarser or carry the controller's
  send jitter, the host arrival time carries the network's.
- Net F/T: ``ft_sequence`` counts the box's 7 kHz internal cycles (``n·10⁹/7000`` ns).

For each stream a map source → host is estimated from the timestamps alone (deterministic, no
wall clock), a minimum-delay fit (Moon, Skelly & Towsley, "Estimation and removal of clock skew
from network delay measurements", INFOCOM 1999). With ``s`` the source time and ``r`` the host
receive time (integer ns), the one-way "delay" ``d = r − s = offset + latency ≥ offset`` is bounded
below by the clock offset line; jitter only ever adds. So:

1. the samples are cut into blocks of ``block_ns`` source time; each block keeps its minimum
   ``(s_b, d_b)`` (first occurrence);
2. over the last ``K`` completed blocks the line ``d = d_a + β·(s − s_a)`` that lies below every
   block minimum and is closest to them on average — the lower convex hull edge that spans the
   mean source time of the points (the LP solution of Moon et al.) — is the current map;
3. a sample is mapped to ``t = min(r, s + d_a + round(β·(s − s_a)))`` (it cannot have been
   produced after it was received), and made strictly increasing (``t ≥ t_prev + 1`` ns);
4. in the first block (no line yet): ``t = s + min(d)`` over the samples so far.

The mapped time estimates when the sample was taken, on the host clock, plus the stream's
*minimum* latency. The difference of the two streams' minimum latencies (and anything the
controller adds before sending) is not observable from timestamps; it is part of the delay the
compensator identifies from the signals (:func:`loadcomp.processing.compensation.identify_delay`).

Counters wrap at 2³²; a step backwards or a forward jump larger than ``max_jump`` starts a new
segment with a fresh fit (a controller or box restart). Every function here has a streaming form
(one sample at a time, for the live services) and a vectorised ``batch`` form (replay) that gives
the same integers.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

IntArray = NDArray[np.int64]

NS_PER_S = 1_000_000_000
WRAP32 = 1 << 32
FT_CLOCK_HZ = 7000
"""Net F/T internal clock counted by ``ft_sequence``, Hz."""
DEFAULT_MAX_JUMP = 1 << 20


@dataclass(frozen=True, slots=True)
class ClockLine:
    """``offset(s) = d_ref + round(slope·(s − s_ref))`` (ns): host time − source time at ``s``."""

    s_ref: int
    d_ref: int
    slope: float

    def offset(self, s: int) -> int:
        return self.d_ref + round(self.slope * float(s - self.s_ref))


def _cross(o: tuple[int, int], a: tuple[int, int], b: tuple[int, int]) -> int:
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def lower_hull_line(points: Sequence[tuple[int, int]]) -> ClockLine:
    """The minimum-delay line below ``points`` ((s, d) in ns, s increasing), Moon et al.'s LP.

    Minimise Σ (d_i − α − β·s_i) subject to d_i ≥ α + β·s_i: the optimum is the edge of the lower
    convex hull that spans the mean s̄ (it maximises the line's value at s̄). One point: slope 0.
    Integer arithmetic except the slope.
    """
    pts = list(points)
    if len(pts) == 1:
        return ClockLine(pts[0][0], pts[0][1], 0.0)
    hull: list[tuple[int, int]] = []
    for p in pts:
        while len(hull) >= 2 and _cross(hull[-2], hull[-1], p) <= 0:
            hull.pop()
        hull.append(p)
    n = len(pts)
    sum_s = sum(p[0] for p in pts)
    i = 0
    while i < len(hull) - 2 and n * hull[i + 1][0] < sum_s:
        i += 1
    (s1, d1), (s2, d2) = hull[i], hull[i + 1]
    return ClockLine(s1, d1, (d2 - d1) / (s2 - s1))


class ClockMap:
    """Streaming minimum-delay map of one segment (see the module docstring, steps 1–4)."""

    __slots__ = ("_cur_b", "_cur_d", "_cur_s", "_points", "_s0", "block_ns", "line")

    def __init__(self, block_ns: int, window_blocks: int) -> None:
        if block_ns <= 0 or window_blocks < 1:
            raise ValueError("block_ns must be > 0 and window_blocks >= 1")
        self.block_ns = int(block_ns)
        self._points: deque[tuple[int, int]] = deque(maxlen=int(window_blocks))
        self._s0: int | None = None
        self._cur_b = 0
        self._cur_d = 0
        self._cur_s = 0
        self.line: ClockLine | None = None

    def estimate(self, s: int, r: int) -> int:
        """Host-time estimate of a sample (before the ``≤ r`` clamp and monotonicity)."""
        d = r - s
        if self._s0 is None:
            self._s0 = s
            self._cur_b, self._cur_d, self._cur_s = 0, d, s
        else:
            b = (s - self._s0) // self.block_ns
            if b > self._cur_b:
                self._points.append((self._cur_s, self._cur_d))
                self.line = lower_hull_line(self._points)
                self._cur_b, self._cur_d, self._cur_s = b, d, s
            elif d < self._cur_d:
                self._cur_d, self._cur_s = d, s
        line = self.line
        if line is None:
            return s + self._cur_d
        return s + line.d_ref + round(line.slope * float(s - line.s_ref))


def clock_map_batch(s: IntArray, r: IntArray, block_ns: int, window_blocks: int) -> IntArray:
    """:meth:`ClockMap.estimate` over one segment's arrays (same integers)."""
    n = len(s)
    est = np.empty(n, dtype=np.int64)
    if n == 0:
        return est
    d = r - s
    b = np.maximum.accumulate((s - s[0]) // block_ns)
    starts = np.flatnonzero(np.r_[True, b[1:] != b[:-1]])
    ends = np.r_[starts[1:], n]
    points: deque[tuple[int, int]] = deque(maxlen=window_blocks)
    line: ClockLine | None = None
    for a, e in zip(starts.tolist(), ends.tolist(), strict=True):
        sb, db = s[a:e], d[a:e]
        if line is None:
            est[a:e] = sb + np.minimum.accumulate(db)
        else:
            rel = (sb - line.s_ref).astype(np.float64)
            est[a:e] = sb + line.d_ref + np.rint(line.slope * rel).astype(np.int64)
        k = int(np.argmin(db))
        points.append((int(sb[k]), int(db[k])))
        line = lower_hull_line(points)
    return est


@dataclass(frozen=True, slots=True)
class TimelineSpec:
    """How a stream's counter becomes source ns: ``n·num // den`` for n counts since the segment
    start; ``align``: False = use the host receive time as is (no clock fit)."""

    num: int
    den: int
    align: bool = True
    block_ns: int = NS_PER_S
    window_blocks: int = 30
    max_jump: int = DEFAULT_MAX_JUMP

    @classmethod
    def egm(cls, cycle_s: float, *, align: bool = True, block_s: float = 1.0,
            window_blocks: int = 30) -> TimelineSpec:
        """EGM: seqno × the controller cycle (``cycle_s``, s)."""
        return cls(round(cycle_s * NS_PER_S), 1, align, round(block_s * NS_PER_S), window_blocks)

    @classmethod
    def netft(cls, *, align: bool = True, block_s: float = 1.0,
              window_blocks: int = 30) -> TimelineSpec:
        """Net F/T: ft_sequence at 7 kHz."""
        return cls(NS_PER_S, FT_CLOCK_HZ, align, round(block_s * NS_PER_S), window_blocks)


class StreamTimeline:
    """Streaming: (counter, recv ns) of successive samples → strictly increasing host ns."""

    __slots__ = ("_last_c", "_last_t", "_map", "_n", "segments", "spec")

    def __init__(self, spec: TimelineSpec) -> None:
        self.spec = spec
        self._last_c: int | None = None
        self._n = 0
        self._map = ClockMap(spec.block_ns, spec.window_blocks)
        self._last_t: int | None = None
        self.segments = 0

    @property
    def line(self) -> ClockLine | None:
        """The current fit (None before the first block is complete or without alignment)."""
        return self._map.line

    def map(self, counter: int, recv_ns: int) -> int:
        sp = self.spec
        if not sp.align:
            t = recv_ns
        else:
            if self._last_c is None:
                self._n = 0
                self.segments = 1
            else:
                delta = (counter - self._last_c) % WRAP32
                if delta > sp.max_jump:
                    self._n = 0
                    self._map = ClockMap(sp.block_ns, sp.window_blocks)
                    self.segments += 1
                else:
                    self._n += delta
            self._last_c = counter
            s = self._n * sp.num // sp.den
            t = min(recv_ns, self._map.estimate(s, recv_ns))
        last = self._last_t
        if last is not None and t <= last:
            t = last + 1
        self._last_t = t
        return t


def timeline_batch(spec: TimelineSpec, counter: IntArray, recv_ns: IntArray) -> IntArray:
    """:class:`StreamTimeline` over whole arrays (same integers)."""
    counter = np.asarray(counter, dtype=np.int64)
    recv = np.asarray(recv_ns, dtype=np.int64)
    n = len(recv)
    if n == 0:
        return recv.copy()
    if not spec.align:
        t = recv.copy()
    else:
        delta = np.zeros(n, dtype=np.int64)
        delta[1:] = (counter[1:] - counter[:-1]) % WRAP32
        brk = np.flatnonzero(delta > spec.max_jump)
        delta[brk] = 0
        starts = np.r_[0, brk]
        ends = np.r_[brk, n]
        t = np.empty(n, dtype=np.int64)
        for a, e in zip(starts.tolist(), ends.tolist(), strict=True):
            cnt = np.cumsum(delta[a:e])
            cnt -= cnt[0]
            s = cnt * spec.num // spec.den
            t[a:e] = np.minimum(recv[a:e], clock_map_batch(s, recv[a:e], spec.block_ns,
                                                          spec.window_blocks))
    idx = np.arange(n, dtype=np.int64)
    return np.maximum.accumulate(t - idx) + idx


__all__ = [
    "FT_CLOCK_HZ",
    "NS_PER_S",
    "ClockLine",
    "ClockMap",
    "StreamTimeline",
    "TimelineSpec",
    "clock_map_batch",
    "lower_hull_line",
    "timeline_batch",
]
