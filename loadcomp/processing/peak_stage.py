"""The peak stage: cycles on the poses, test numbering, and per estimator one Peak per cycle.

Poses go through the :class:`~loadcomp.processing.peaks.CycleDetector`; each cycle is numbered
within its test and procedure step from the test states (:class:`TestBook`). Each estimator's
released forces are kept; once they reach a cycle's end (+ the fit half-window) — and the
reference samples too, or a second more has passed without them — the cycle's peak is computed
(:func:`~loadcomp.processing.peaks.peak_of_cycle`) and published.

**Completeness.** A cycle whose window holds a force or pose gap (sequence numbers missing, a
stale stream, a time gap), a late pairing or a late estimate, a saturated or erroneous reading,
or forces without a valid tare is *incomplete*: its Peak says so (``incomplete`` and the reasons)
and is never counted, whatever its place in the step.

**Free-air reference.** With one (:class:`~loadcomp.processing.free_air.FreeAirReference`,
``peaks.free_air_reference``), each Peak also carries its forces less the reference's mean
deviation for the step's programmed motion (depth and rate from the test state); a peak whose
motion the reference lacks carries none and is counted in :attr:`PeakStage.uncorrected`.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from loadcomp.processing.arrays import Columns
from loadcomp.processing.compliance import Compliance
from loadcomp.processing.free_air import RAW, FreeAirReference
from loadcomp.processing.peaks import (
    Cycle,
    CycleDetector,
    PeakParams,
    PeakValues,
    is_counted,
    peak_of_cycle,
)
from loadcomp.proto import loadcomp_pb2 as pb

IntArray = NDArray[np.int64]
FloatArray = NDArray[np.float64]

TRUTH_WAIT_NS = 1_000_000_000
"""How long past a cycle the stage waits for reference samples before going on without them."""
MAX_HALF_CYCLE_NS = 2_000_000_000
"""A peak window extends at most this far either side of the bottom."""
PEAK_MARGIN_NS = 200_000_000
"""Samples kept either side of a cycle's fit windows when its peak is computed."""
FORCE_GAP_NS = 20_000_000
"""Two successive force samples further apart than this make a gap (≥ 20 records at 1 kHz)."""
POSE_GAP_NS = 20_000_000
"""Two successive poses further apart than this make a gap (5 EGM cycles)."""

# per-sample flags (bit mask) the compensation stage attaches to every force sample
LATE = 1
"""The pairing ran out of its bound (no estimate for the sample's time in time)."""
UNTARED = 2
"""No valid tare: the force is not compensated."""
GAP = 4
"""Records were missing right before this wrench, or its stream had gone stale."""
SATURATED = 8
"""The box flagged saturation or an error on this record."""
LATE_ESTIMATE = 16
"""The estimate used came from a pose whose compliance force did not arrive in time."""
POSE_GAP = 32
"""Poses were missing right before this pose, or the EGM stream had gone stale or restarted."""
CONFIG = 64
"""The Net F/T runs otherwise than the configuration (or calibration) says: not compensated."""

REASONS = ((LATE, "late pairing"), (UNTARED, "not tared"), (GAP, "force gap"),
           (SATURATED, "saturated reading"), (LATE_ESTIMATE, "late estimate"),
           (POSE_GAP, "pose gap"), (CONFIG, "Net F/T settings differ from the configuration"))


def describe_flags(mask: int) -> str:
    """``"force gap; late pairing"``-style text of a flag mask ("" when clean)."""
    return "; ".join(text for bit, text in REASONS if mask & bit)


@dataclass(frozen=True, slots=True)
class Annotated:
    """A cycle with its test numbering and its step's programmed motion (mm, cpm)."""

    cycle: Cycle
    number: int
    step: int
    cycle_in_step: int
    counted: bool
    depth_mm: float = 0.0
    rate_cpm: float = 0.0


class TestBook:
    """Test-state history → numbering of cycles (per test, per procedure step)."""

    def __init__(self, p: PeakParams) -> None:
        self.p = p
        # (t, running, step, count, programmed depth mm, programmed rate cpm)
        self.states: list[tuple[int, bool, int, int, float, float]] = []
        self._test_start: int | None = None
        self._number = 0
        self._step: int | None = None
        self._in_step = 0

    def add(self, t: int, running: bool, step: int, count: int, depth_mm: float = 0.0,
            rate_cpm: float = 0.0) -> None:
        self.states.append((t, running, step, count, depth_mm, rate_cpm))

    def annotate(self, c: Cycle) -> Annotated | None:
        t = c.t_bottom
        cur = None
        start = None
        prev_running = False
        for s in self.states:
            if s[0] > t:
                break
            if s[1] and not prev_running:
                start = s[0]
            prev_running = s[1]
            cur = s
        if cur is None or not cur[1] or start is None:
            return None
        if start != self._test_start:
            self._test_start = start
            self._number = 0
            self._step = None
            self._in_step = 0
        self._number += 1
        if cur[2] >= 0:  # step -1: before the first step (approach); the count carries on
            if self._step is not None and cur[2] != self._step:
                self._in_step = 0
            self._step = cur[2]
        self._in_step += 1
        return Annotated(_clip(c), self._number, cur[2], self._in_step,
                         is_counted(self._in_step, cur[3], self.p), cur[4], cur[5])


def _clip(c: Cycle) -> Cycle:
    lo = max(c.t_top0, c.t_bottom - MAX_HALF_CYCLE_NS)
    hi = min(c.t_top1, c.t_bottom + MAX_HALF_CYCLE_NS)
    return replace(c, t_top0=lo, t_top1=hi)


def _inside(t: IntArray, lo: int, hi: int) -> slice:
    return slice(int(np.searchsorted(t, lo, side="left")), int(np.searchsorted(t, hi, "right")))


def _peak_message(name: str, causal: bool, a: Annotated, v: PeakValues, src: int, recv: int,
                  flags: int, free_air: FreeAirReference | None) -> pb.Peak:
    m = pb.Peak(estimator=name, cycle=a.number, source_time_ns=src, recv_time_ns=recv,
                raw_peak_force_n=v.raw_peak_n, peak_force_n=v.peak_n, depth_mm=v.depth_mm,
                counted=a.counted and not flags, time_ns=v.t_peak, free_air=v.free_air,
                step=a.step, cycle_in_step=a.cycle_in_step, causal=causal,
                incomplete=bool(flags), incomplete_reason=describe_flags(flags))
    if v.reference_n is not None:
        m.reference_force_n = v.reference_n
    if free_air is not None:
        f = free_air.corrected(name, a.depth_mm, a.rate_cpm, v.peak_n)
        raw = free_air.corrected(RAW, a.depth_mm, a.rate_cpm, v.raw_peak_n)
        if f is not None:
            m.free_air_corrected_force_n = f
        if raw is not None:
            m.free_air_corrected_raw_force_n = raw
    return m


FORCE_COLUMNS = {"t": np.int64, "f_mes": np.float64, "f_comp": np.float64, "src": np.int64,
                 "recv": np.int64, "flags": np.int64}


class _Estimator:
    """One estimator's released forces and the cycles waiting for them."""

    def __init__(self, name: str, causal: bool) -> None:
        self.name = name
        self.causal = causal
        self.f = Columns(FORCE_COLUMNS)
        self.cycles: deque[Annotated] = deque()


class PeakStage:
    """Poses, test states, reference samples and released forces → Peak messages."""

    def __init__(self, p: PeakParams, compliance: Compliance | None,
                 estimators: dict[str, bool], free_air: FreeAirReference | None = None) -> None:
        self.p = p
        self.compliance = compliance
        self.free_air = free_air
        self.detector = CycleDetector(p.hysteresis_mm, p.close_after_ns)
        self.book = TestBook(p)
        self.stages = {n: _Estimator(n, c) for n, c in estimators.items()}
        self._z = Columns({"t": np.int64, "z": np.float64, "flags": np.int64})
        self._r = Columns({"t": np.int64, "f": np.float64})
        self._p_last = -(1 << 62)
        self._calls = 0
        self.peaks = 0
        self.uncorrected = 0
        """Peaks a free-air reference could not correct: it has no run of their motion (or of their
        estimator)."""

    # -- inputs ----------------------------------------------------------------------------
    def add_poses(self, t: IntArray, z: FloatArray, flags: IntArray) -> list[pb.Peak]:
        if len(t) == 0:
            return []
        self._z.append({"t": t, "z": z, "flags": flags})
        self._p_last = int(t[-1])
        for ti, zi in zip(t.tolist(), z.tolist(), strict=True):
            c = self.detector.update(ti, zi)
            if c is not None:
                a = self.book.annotate(c)
                if a is not None:
                    for s in self.stages.values():
                        s.cycles.append(a)
        return self.ready()

    def add_state(self, s: pb.TestState) -> None:
        self.book.add(s.recv_time_ns, s.running, s.step, s.count, s.depth_mm, s.rate_cpm)

    def add_reference(self, t: IntArray, f: FloatArray) -> list[pb.Peak]:
        """Reference force samples (the simulator's truth), N, at host ns ``t``."""
        if len(t) == 0:
            return []
        last = int(self._r.last("t")) if len(self._r) else -(1 << 62)
        keep = t > np.maximum.accumulate(np.concatenate(([last], t[:-1])))
        self._r.append({"t": t[keep], "f": f[keep]})
        return self.ready()

    def add_forces(self, name: str, cols: dict[str, NDArray[np.generic]]) -> list[pb.Peak]:
        """Released forces of estimator ``name``: columns of :data:`FORCE_COLUMNS`."""
        self.stages[name].f.append(cols)
        return self.ready()

    # -- peaks -----------------------------------------------------------------------------
    def ready(self) -> list[pb.Peak]:
        out: list[pb.Peak] = []
        half = self.p.fit_half_ns
        rt = self._r.col("t")
        for s in self.stages.values():
            while s.cycles and len(s.f):
                a = s.cycles[0]
                end = a.cycle.t_top1 + half
                wm = int(s.f.last("t"))
                if wm < end:
                    break
                use_ref = len(rt) > 0
                if use_ref and int(rt[-1]) < end:
                    if wm <= end + TRUTH_WAIT_NS:
                        break
                    use_ref = False
                s.cycles.popleft()
                msg = self._peak(s, a, use_ref)
                if msg is not None:
                    out.append(msg)
        self.peaks += len(out)
        self._trim()
        return out

    def _peak(self, s: _Estimator, a: Annotated, use_ref: bool) -> pb.Peak | None:
        lo = a.cycle.t_top0 - self.p.fit_half_ns - PEAK_MARGIN_NS
        hi = a.cycle.t_top1 + self.p.fit_half_ns + PEAK_MARGIN_NS
        ft, zt, rt = s.f.col("t"), self._z.col("t"), self._r.col("t")
        f, z, r = _inside(ft, lo, hi), _inside(zt, lo, hi), _inside(rt, lo, hi)
        v = peak_of_cycle(
            a.cycle, self.p, self.compliance, ft[f], s.f.col("f_mes")[f], s.f.col("f_comp")[f],
            zt[z], self._z.col("z")[z], rt[r] if use_ref else None,
            self._r.col("f")[r] if use_ref else None)
        if v is None:
            return None
        flags = self._flags(s, a.cycle)
        k = min(int(np.searchsorted(ft, v.t_peak)), len(ft) - 1)
        msg = _peak_message(s.name, s.causal, a, v, int(s.f.col("src")[k]),
                            int(s.f.col("recv")[k]), flags, self.free_air)
        if self.free_air is not None and not msg.HasField("free_air_corrected_force_n"):
            self.uncorrected += 1
        return msg

    def _flags(self, s: _Estimator, c: Cycle) -> int:
        """What makes the cycle incomplete (module docstring), as a flag mask."""
        ft = s.f.col("t")
        f = _inside(ft, c.t_top0, c.t_top1)
        zt = self._z.col("t")
        z = _inside(zt, c.t_top0, c.t_top1)
        mask = int(np.bitwise_or.reduce(s.f.col("flags")[f])) if f.stop > f.start else GAP
        mask |= int(np.bitwise_or.reduce(self._z.col("flags")[z])) if z.stop > z.start \
            else POSE_GAP
        tw = ft[max(f.start - 1, 0):f.stop + 1]
        if len(tw) > 1 and int(np.max(np.diff(tw))) > FORCE_GAP_NS:
            mask |= GAP
        tz = zt[max(z.start - 1, 0):z.stop + 1]
        if len(tz) > 1 and int(np.max(np.diff(tz))) > POSE_GAP_NS:
            mask |= POSE_GAP
        return mask

    def _trim(self) -> None:
        self._calls += 1
        if self._calls % 64:
            return  # the buffers are trimmed in halves: looking every few calls is enough
        keep = self._earliest() - MAX_HALF_CYCLE_NS - 2 * self.p.fit_half_ns
        oldest = keep
        for s in self.stages.values():
            ks = keep if not s.cycles else min(keep, s.cycles[0].cycle.t_top0 - self.p.fit_half_ns)
            oldest = min(oldest, ks)
            _trim_half(s.f, ks - PEAK_MARGIN_NS)
        oldest -= self.p.fit_half_ns + 1_000_000_000
        _trim_half(self._z, oldest)
        _trim_half(self._r, oldest)

    def _earliest(self) -> int:
        """Earliest time a cycle still to be detected could have its bottom."""
        d = self.detector
        cands = [self._p_last]
        if d._bottom is not None:
            cands.append(d._bottom[0])
        if not d._up:
            cands.append(d._lo[0])
        return min(cands)


def _trim_half(buf: Columns, keep_from: int) -> None:
    t = buf.col("t")
    if len(t) < 4096 or int(t[len(t) // 2]) >= keep_from:
        return
    buf.drop_front(int(np.searchsorted(t, keep_from, side="left")))


__all__ = ["FORCE_COLUMNS", "REASONS", "Annotated", "PeakStage", "TestBook", "describe_flags"]

