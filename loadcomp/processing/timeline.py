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
compensator identifies from the signals (:mod:`loadcomp.calibration.delay`).

Counters wrap at 2³²; a step backwards or a forward jump larger than ``max_jump`` starts a new
segment with a fresh fit (a controller or box restart). :class:`StreamTimeline` maps chunks of any
length (one sample live, thousands in replay) to the same integers: the result never depends on
how a stream is cut into chunks.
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

    def offsets(self, s: IntArray) -> IntArray:
        """The offsets at source times ``s`` (ns); half-way cases round to even, like ``round``."""
        rel = (s - self.s_ref).astype(np.float64)
        return self.d_ref + np.rint(self.slope * rel).astype(np.int64)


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
    """Minimum-delay map of one segment (module docstring, steps 1, 2 and 4)."""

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

    def estimate(self, s: IntArray, r: IntArray) -> IntArray:
        """Host-time estimates of samples with source times ``s`` (non-decreasing, continuing the
        previous call's) received at ``r`` — before the ``≤ r`` clamp and monotonicity."""
        n = len(s)
        out = np.empty(n, dtype=np.int64)
        if n == 0:
            return out
        d = r - s
        if self._s0 is None:
            self._s0 = int(s[0])
            self._cur_b, self._cur_d, self._cur_s = 0, int(d[0]), int(s[0])
        b = (s - self._s0) // self.block_ns
        if b[0] == b[-1]:  # b never decreases: one block throughout (the common case)
            bounds = [0, n]
        else:
            bounds = [0, *(np.flatnonzero(b[1:] != b[:-1]) + 1).tolist(), n]
        for a, e in zip(bounds[:-1], bounds[1:], strict=True):
            bb = int(b[a])
            if bb > self._cur_b:  # a new block: the finished one's minimum joins the fit
                self._points.append((self._cur_s, self._cur_d))
                self.line = lower_hull_line(self._points)
                self._cur_b, self._cur_d, self._cur_s = bb, int(d[a]), int(s[a])
            db = d[a:e]
            if self.line is None:  # first block: the running minimum so far
                out[a:e] = s[a:e] + np.minimum(np.minimum.accumulate(db), self._cur_d)
            else:
                out[a:e] = s[a:e] + self.line.offsets(s[a:e])
            k = int(np.argmin(db))
            if int(db[k]) < self._cur_d:
                self._cur_d, self._cur_s = int(db[k]), int(s[a + k])
        return out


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

    def source_ns(self, n: IntArray) -> IntArray:
        """Source time (ns) of count ``n`` since the segment start, ``n·num // den`` without
        overflowing int64 for counts of months."""
        q, rem = np.divmod(n, self.den)
        return q * self.num + (rem * self.num) // self.den


class StreamTimeline:
    """(counter, recv ns) of successive samples → strictly increasing host ns, chunk by chunk."""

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

    def map(self, counter: IntArray, recv_ns: IntArray) -> IntArray:
        """Host-timeline ns of the next samples (module docstring)."""
        counter = np.asarray(counter, dtype=np.int64)
        recv = np.asarray(recv_ns, dtype=np.int64)
        n = len(recv)
        if n == 0:
            return recv.copy()
        t = recv.copy() if not self.spec.align else self._aligned(counter, recv)
        last = self._last_t if self._last_t is not None else int(t[0]) - 1
        if int(t[0]) > last and (n == 1 or bool(np.all(t[1:] > t[:-1]))):
            out = t  # already strictly increasing (the common case)
        else:
            idx = np.arange(n + 1, dtype=np.int64)
            out = np.maximum.accumulate(np.concatenate(([last], t)) - idx)[1:] + idx[1:]
        self._last_t = int(out[-1])
        return out

    def _aligned(self, counter: IntArray, recv: IntArray) -> IntArray:
        sp = self.spec
        n = len(counter)
        first = self._last_c is None
        delta = np.empty(n, dtype=np.int64)
        delta[0] = int(counter[0]) - (int(counter[0]) if self._last_c is None else self._last_c)
        delta[1:] = counter[1:] - counter[:-1]
        delta %= WRAP32
        self._last_c = int(counter[-1])
        brk = delta > sp.max_jump
        if first:
            brk[0] = True
        if not first and not brk.any():  # one segment, continuing (the common case)
            bounds = [0, n]
        else:
            delta[brk] = 0
            bounds = sorted({0, *np.flatnonzero(brk).tolist(), n})
        t = np.empty(n, dtype=np.int64)
        for a, e in zip(bounds[:-1], bounds[1:], strict=True):
            if brk[a]:  # a new segment: a fresh count and a fresh fit
                self._n = 0
                self._map = ClockMap(sp.block_ns, sp.window_blocks)
                self.segments += 1
            cnt = self._n + np.cumsum(delta[a:e])
            self._n = int(cnt[-1])
            t[a:e] = np.minimum(recv[a:e], self._map.estimate(sp.source_ns(cnt), recv[a:e]))
        return t


__all__ = [
    "FT_CLOCK_HZ",
    "NS_PER_S",
    "ClockLine",
    "ClockMap",
    "StreamTimeline",
    "TimelineSpec",
    "lower_hull_line",
]
