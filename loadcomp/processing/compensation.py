"""Inertial compensation of the load-cell force and everything it needs to be right.

Signs and units: forces in N, compression positive; z and accelerations up positive, positions mm,
accelerations mm/s² on the bus (×10⁻³ for m/s²); masses kg; times integer ns on the common (host)
timeline of :mod:`loadcomp.processing.timeline`.

Reading model (what the Net F/T reports, compression axis, N)::

    y = LPF( G·(F_contact − m·(g + a)) + b ) + noise           G: static gain, b: offset

**1. Static calibration and filter inversion.** The box's first-order low-pass (cutoff f_c at the
RDT rate f_s, α = 1 − exp(−2π·f_c/f_s)) is inverted sample by sample (exact for the discrete
filter y_j = y_{j−1} + α·(x_j − y_{j−1})), then the static gain and offset from a reference scale
(``loadcomp spring-rate`` → loadcell_gain) are removed::

    x_j = (y_j − (1 − α)·y_{j−1}) / α          (after a gap of g samples: β = (1 − α)^{g+1},
                                                 x_j = (y_j − β·y_{j−1}) / (1 − β), held input)
    F_cal = (x − b) / G

Without the inversion the 8 Hz filter alone takes 2–4 % off a 2 Hz peak (16 N at 730 N).

**2. Tare.** At rest in free air F_cal = −m·g, so from a stationary free-air window before the
test start (``running`` rises at t0; window [t0 − margin − W, t0 − margin), pose z range and
force spread checked, never with the preload on)::

    F_rest = mean(F_cal),  m_tool = −F_rest / g,  F_mes = F_cal − F_rest = F_contact − m·a

It applies to samples from t0 + state_wait on (the test-state message may arrive that much after
the forces, and the robot is still at rest then), so the result depends on timestamps only.

**3. Compliance.** The contact force lifts the tool above the encoder position:
z_true = z_enc + δ(F), δ(F) = C·F (``compliance_mm_per_kgf``, ≈ 0.0117 mm/kgf from the static
test) or a piecewise-linear table (F, δ) from static tests at several loads. The estimators see
z_enc + δ(max(F_mes, 0)) with F_mes interpolated at the pose time (F_mes includes −m·a, tens of
N, i.e. < 0.06 mm: its effect on the estimated acceleration is below 0.1 %).

**4. Delay matching.** A causal estimator fed up to pose time τ describes τ − D (D = its lag
plus the residual offset between the two streams' timelines, identified by
:func:`identify_delay`). The force sample taken at t is compensated with the estimate for t,
interpolated linearly between the two estimates bracketing τ = t + D, and released as soon as an
estimate with τ ≥ t + D exists::

    F_comp(t) = F_mes(t) + m_tool · a_est(t) · 10⁻³

If none has come once a force sample ``bound`` later has arrived, the sample is released with the
newest estimate and flagged ``late``. Every step has a streaming form (live services) and a
vectorised form (replay) computing the same floats: identical operations in identical order.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

KGF_N = 9.80665


# --------------------------------------------------------------------------- calibration
@dataclass(frozen=True, slots=True)
class LoadCellCalibration:
    """Static gain/offset and the box's low-pass to invert (``filter_hz`` None: none)."""

    gain: float = 1.0
    offset_n: float = 0.0
    filter_hz: float | None = None
    rate_hz: float = 1000.0

    @property
    def alpha(self) -> float | None:
        """α of the first-order filter at the RDT rate (None: no filter to invert)."""
        if self.filter_hz is None:
            return None
        return 1.0 - math.exp(-2.0 * math.pi * self.filter_hz / self.rate_hz)


class Defilter:
    """Streaming inverse of the Net F/T first-order low-pass (module docstring, step 1)."""

    __slots__ = ("_alpha", "_beta", "_prev")

    def __init__(self, alpha: float | None) -> None:
        self._alpha = alpha
        self._beta = 1.0 - alpha if alpha is not None else 0.0
        self._prev: float | None = None

    def step(self, y: float, gap: int = 0) -> float:
        a = self._alpha
        prev = self._prev
        self._prev = y
        if a is None or prev is None:
            return y
        if gap == 0:
            return (y - self._beta * prev) / a
        bg = self._beta ** (gap + 1)
        return (y - bg * prev) / (1.0 - bg)


def defilter_batch(y: FloatArray, gap: IntArray, alpha: float | None) -> FloatArray:
    """:class:`Defilter` over arrays (same floats)."""
    y = np.asarray(y, dtype=np.float64)
    x = y.copy()
    if alpha is None or len(y) < 2:
        return x
    beta = 1.0 - alpha
    x[1:] = (y[1:] - beta * y[:-1]) / alpha
    for j in np.flatnonzero(np.asarray(gap)[1:] != 0).tolist():
        bg = beta ** (int(gap[j + 1]) + 1)
        x[j + 1] = (float(y[j + 1]) - bg * float(y[j])) / (1.0 - bg)
    return x


def calibrate(x: float, cal: LoadCellCalibration) -> float:
    """Reading (de-filtered) → force on the reference scale, N."""
    return (x - cal.offset_n) / cal.gain


def calibrate_batch(x: FloatArray, cal: LoadCellCalibration) -> FloatArray:
    return (x - cal.offset_n) / cal.gain


# --------------------------------------------------------------------------- compliance
@dataclass(frozen=True, slots=True)
class Compliance:
    """δ(F) in mm for a contact force F ≥ 0 N: piecewise linear through ``table`` (F ascending,
    starting at (0, 0)), extrapolated with the last segment's slope."""

    forces_n: tuple[float, ...]
    deflections_mm: tuple[float, ...]

    @classmethod
    def linear(cls, mm_per_kgf: float) -> Compliance:
        """δ = C·F with C in mm/kgf."""
        return cls((0.0, KGF_N), (0.0, mm_per_kgf))

    @classmethod
    def from_table(cls, points: Sequence[tuple[float, float]]) -> Compliance:
        pts = sorted((float(f), float(d)) for f, d in points)
        if not pts or pts[0][0] > 0.0:
            pts.insert(0, (0.0, 0.0))
        if len(pts) < 2:
            raise ValueError("a compliance table needs at least one point with F > 0")
        fs = tuple(p[0] for p in pts)
        if any(b <= a for a, b in zip(fs, fs[1:], strict=False)):
            raise ValueError("compliance table forces must be distinct")
        return cls(fs, tuple(p[1] for p in pts))

    def delta(self, f_n: float) -> float:
        fs, ds = self.forces_n, self.deflections_mm
        n = len(fs)
        j = 0
        while j < n - 2 and fs[j + 1] <= f_n:
            j += 1
        return ds[j] + (ds[j + 1] - ds[j]) * ((f_n - fs[j]) / (fs[j + 1] - fs[j]))

    def delta_batch(self, f_n: FloatArray) -> FloatArray:
        fs = np.asarray(self.forces_n)
        ds = np.asarray(self.deflections_mm)
        j = np.clip(np.searchsorted(fs, f_n, side="right") - 1, 0, len(fs) - 2)
        return ds[j] + (ds[j + 1] - ds[j]) * ((f_n - fs[j]) / (fs[j + 1] - fs[j]))


# --------------------------------------------------------------------------- interpolation
def interp_scalar(x: int, xs: Sequence[int], ys: Sequence[float], j: int) -> float:
    """Linear interpolation at x given j = last index with xs[j] ≤ x (−1: before the first).

    ys[0] before the first, ys[j] at an exact hit or after the last, else
    ys[j] + (ys[j+1] − ys[j])·((x − xs[j]) / (xs[j+1] − xs[j])) with integer differences.
    """
    if j < 0:
        return ys[0]
    if j >= len(xs) - 1 or xs[j] == x:
        return ys[j]
    return ys[j] + (ys[j + 1] - ys[j]) * (float(x - xs[j]) / float(xs[j + 1] - xs[j]))


def interp_batch(x: IntArray, xs: IntArray, ys: FloatArray) -> FloatArray:
    """:func:`interp_scalar` for many x (xs strictly increasing, integer ns)."""
    n = len(xs)
    j = np.searchsorted(xs, x, side="right") - 1
    jc = np.clip(j, 0, max(n - 2, 0))
    jn = np.minimum(jc + 1, n - 1)
    w = (x - xs[jc]).astype(np.float64) / (xs[jn] - xs[jc]).astype(np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):
        out = ys[jc] + (ys[jn] - ys[jc]) * w
    exact = (j >= n - 1) | (xs[jc] == x)
    jj = np.clip(j, 0, n - 1)
    out = np.where(exact, ys[jj], out)
    return np.where(j < 0, ys[0], out)


# --------------------------------------------------------------------------- tare
@dataclass(frozen=True, slots=True)
class TareSettings:
    window_ns: int = 1_000_000_000
    margin_ns: int = 100_000_000
    apply_after_ns: int = 100_000_000  # state_wait
    max_std_n: float = 1.0
    max_motion_mm: float = 0.05
    g_m_s2: float = 9.80665
    expected_mass_kg: float | None = None
    mass_tolerance_kg: float = 0.5
    min_samples: int = 10
    check_motion: bool = True  # False: no pose stream (force stationarity only)


@dataclass(frozen=True, slots=True)
class TareResult:
    t0_ns: int  # test start (running rose), host ns
    t_apply_ns: int  # applies to samples from this time on
    f_rest_n: float
    std_n: float
    samples: int
    motion_mm: float
    m_tool_kg: float
    ok: bool
    reason: str = ""

    def describe(self) -> str:
        if self.ok:
            return (f"tared: m_tool = {self.m_tool_kg:.4f} kg from {self.samples} samples "
                    f"(rest {self.f_rest_n:.3f} N, std {self.std_n:.3f} N, pose range "
                    f"{self.motion_mm:.4f} mm)")
        return f"tare refused: {self.reason}; forces are not compensated"


def evaluate_tare(t0_ns: int, forces: Sequence[float], poses_z: Sequence[float],
                  st: TareSettings) -> TareResult:
    """Tare from the window's calibrated forces and pose z (module docstring, step 2)."""
    t_apply = t0_ns + st.apply_after_ns
    n = len(forces)
    motion = (max(poses_z) - min(poses_z)) if len(poses_z) else math.inf
    if not st.check_motion:
        motion = 0.0
    if n < st.min_samples or (st.check_motion and len(poses_z) < 2):
        return TareResult(t0_ns, t_apply, 0.0, 0.0, n, motion, 0.0, False,
                          f"too few samples before the start ({n} forces, {len(poses_z)} poses)")
    vals = [float(v) for v in forces]
    mean = math.fsum(vals) / n
    std = math.sqrt(math.fsum((v - mean) ** 2 for v in vals) / (n - 1))
    m = -mean / st.g_m_s2

    def bad(reason: str) -> TareResult:
        return TareResult(t0_ns, t_apply, mean, std, n, motion, m, False, reason)

    if std > st.max_std_n:
        return bad(f"window not stationary: force std {std:.2f} N > {st.max_std_n:.2f} N")
    if motion > st.max_motion_mm:
        return bad(f"window not stationary: pose moved {motion:.3f} mm > {st.max_motion_mm} mm")
    if m <= 0:
        return bad(f"rest reading {mean:.2f} N implies a non-positive tool mass")
    if st.expected_mass_kg is not None and abs(m - st.expected_mass_kg) > st.mass_tolerance_kg:
        return bad(f"tared mass {m:.3f} kg is not {st.expected_mass_kg:g} ± "
                   f"{st.mass_tolerance_kg:g} kg (in contact? tool changed?)")
    return TareResult(t0_ns, t_apply, mean, std, n, motion, m, True)


class TareKeeper:
    """Streaming tare bookkeeping shared by the estimation and compensation nodes.

    Keeps recent (t, F_cal) and (t, z); a test start queues a request that is resolved once both
    streams have passed the window end (so the result depends on timestamps only).
    """

    def __init__(self, st: TareSettings) -> None:
        self.st = st
        self._f: deque[tuple[int, float]] = deque()
        self._z: deque[tuple[int, float]] = deque()
        self._f_last = -(1 << 62)
        self._z_last = -(1 << 62)
        self._pending: list[int] = []
        self.results: list[TareResult] = []
        self.events: list[str] = []
        self._events_taken = 0
        self._running = False
        self.late_states = 0
        self._keep = st.window_ns + st.margin_ns + 2 * st.apply_after_ns + 1_000_000_000

    def new_events(self) -> list[str]:
        """The events added since the previous call (the services log each one once)."""
        new = self.events[self._events_taken:]
        self._events_taken = len(self.events)
        return new

    def add_force(self, t: int, f: float) -> None:
        self._f.append((t, f))
        self._f_last = t
        while self._f[0][0] < t - self._keep:
            self._f.popleft()
        self._resolve()

    def add_pose(self, t: int, z: float) -> None:
        self._z.append((t, z))
        self._z_last = t
        while self._z[0][0] < t - self._keep:
            self._z.popleft()
        self._resolve()

    def on_running(self, t_ns: int, running: bool, horizon_ns: int) -> None:
        """The test state at host time ``t_ns``; ``horizon_ns``: newest force/pose time seen."""
        if running and not self._running:
            if horizon_ns >= t_ns + self.st.apply_after_ns:
                self.late_states += 1
                self.events.append("test-state message came later than state_wait: the tare "
                                   "switch-over point depends on arrival order")
            self._pending.append(t_ns)
            self._resolve()
        self._running = running

    def _resolve(self) -> None:
        while self._pending:
            t0 = self._pending[0]
            end = t0 - self.st.margin_ns
            if self._f_last < end or (self.st.check_motion and self._z_last < end):
                return
            start = end - self.st.window_ns
            fs = [f for t, f in self._f if start <= t < end]
            zs = [z for t, z in self._z if start <= t < end]
            res = evaluate_tare(t0, fs, zs, self.st)
            self.results.append(res)
            self.events.append(res.describe())
            self._pending.pop(0)

    def at(self, t_ns: int) -> TareResult | None:
        """The tare in force at ``t_ns`` (the newest with t_apply ≤ t), or None."""
        for res in reversed(self.results):
            if res.t_apply_ns <= t_ns:
                return res
        return None


def tares_batch(starts_ns: Sequence[int], t_f: IntArray, f_cal: FloatArray, t_z: IntArray,
                z: FloatArray, st: TareSettings) -> list[TareResult]:
    """The tares of the test starts ``starts_ns`` (same results as :class:`TareKeeper`)."""
    out = []
    for t0 in starts_ns:
        end = t0 - st.margin_ns
        start = end - st.window_ns
        fi = np.flatnonzero((t_f >= start) & (t_f < end))
        zi = np.flatnonzero((t_z >= start) & (t_z < end))
        out.append(evaluate_tare(int(t0), f_cal[fi].tolist(), z[zi].tolist(), st))
    return out


def tare_index(tares: Sequence[TareResult], t: IntArray) -> IntArray:
    """Index of the tare in force at each t (−1: none); tares in order of t_apply."""
    ta = np.array([r.t_apply_ns for r in tares], dtype=np.int64)
    return np.searchsorted(ta, t, side="right") - 1


# --------------------------------------------------------------------------- pairing
@dataclass(slots=True)
class PendingForce:
    t_ns: int
    ref: Any  # the caller's record of the sample


@dataclass
class DelayMatcher:
    """Pairs force samples with one estimator's estimates (module docstring, step 4).

    ``add_estimate(τ, a)`` in increasing τ; ``add_force(t, ref)`` in increasing t;
    ``ready(newest_force_t)`` releases ``(ref, t, a, late)`` in order (``newest_force_t`` None:
    called on a new estimate, no bound check).
    """

    estimator: str
    delay_ns: int
    bound_ns: int
    _tau: list[int] = field(default_factory=list)
    _a: list[float] = field(default_factory=list)
    _pending: deque[PendingForce] = field(default_factory=deque)
    late: int = 0

    def add_estimate(self, tau_ns: int, a_mm_s2: float) -> None:
        if self._tau and tau_ns <= self._tau[-1]:
            return  # not newer: ignore (duplicates / reordering upstream)
        self._tau.append(tau_ns)
        self._a.append(a_mm_s2)
        if len(self._tau) > 65_536 and not self._pending:  # no force stream: stay bounded
            del self._tau[:-1024]
            del self._a[:-1024]

    def add_force(self, t_ns: int, ref: Any) -> None:
        self._pending.append(PendingForce(t_ns, ref))

    def ready(self, newest_force_ns: int | None) -> list[tuple[Any, int, float, bool]]:
        out: list[tuple[Any, int, float, bool]] = []
        tau, av = self._tau, self._a
        while self._pending:
            p = self._pending[0]
            target = p.t_ns + self.delay_ns
            if tau and tau[-1] >= target:
                j = len(tau) - 1
                while j >= 0 and tau[j] > target:
                    j -= 1
                out.append((p.ref, p.t_ns, interp_scalar(target, tau, av, j), False))
                if j > 256:  # forget estimates no later target can need
                    del tau[:j]
                    del av[:j]
            elif newest_force_ns is not None and newest_force_ns - p.t_ns > self.bound_ns:
                self.late += 1
                out.append((p.ref, p.t_ns, av[-1] if av else 0.0, True))
            else:
                break
            self._pending.popleft()
        return out


def compensate(f_mes: float, a_mm_s2: float, m_kg: float) -> float:
    """F_comp = F_mes + a·10⁻³·m (N)."""
    return f_mes + a_mm_s2 * 1e-3 * m_kg


def compensate_batch(f_mes: FloatArray, a_mm_s2: FloatArray, m_kg: FloatArray) -> FloatArray:
    return f_mes + a_mm_s2 * 1e-3 * m_kg


# --------------------------------------------------------------------------- identification
@dataclass(frozen=True, slots=True)
class DelayFit:
    """Identified lag of one estimator: the estimate at pose time τ describes τ − delay."""

    estimator: str
    delay_s: float
    delay_samples: float
    rms_n: float  # residual of F_mes + m·a(t + delay), N
    samples: int


def identify_delay(name: str, t_f: IntArray, f_mes: FloatArray, m_kg: float, tau: IntArray,
                   a_mm_s2: FloatArray, ts_s: float, *, lo_samples: float = -5.0,
                   hi_samples: float = 40.0, step_samples: float = 0.05) -> DelayFit:
    """Fit D minimising Σ (F_mes(t) + m·a(t + D)·10⁻³)² over free-air force samples.

    In free air F_mes = −m·a_true exactly (no contact force), so the best D is the estimator's
    lag plus the residual offset between the two streams' timelines. Grid search over
    [lo, hi] samples, then a parabola through the best three grid points. The caller selects the
    samples (moving, in free air, compensated range).
    """
    if len(t_f) < 100:
        raise ValueError(f"{name}: too few free-air force samples to identify a delay")
    ts_ns = ts_s * 1e9
    grid = np.arange(lo_samples, hi_samples + 1e-9, step_samples)
    cost = np.empty(len(grid))
    for i, dsm in enumerate(grid):
        target = t_f + np.int64(round(dsm * ts_ns))
        a = interp_batch(target, tau, a_mm_s2)
        r = f_mes + a * 1e-3 * m_kg
        cost[i] = float(np.mean(r * r))
    k = int(np.argmin(cost))
    best = float(grid[k])
    if 0 < k < len(grid) - 1:
        c0, c1, c2 = cost[k - 1], cost[k], cost[k + 1]
        den = c0 - 2 * c1 + c2
        if den > 0:
            best += 0.5 * step_samples * (c0 - c2) / den
    return DelayFit(name, best * ts_s, best, math.sqrt(float(cost[k])), len(t_f))


__all__ = [
    "Compliance",
    "DelayFit",
    "DelayMatcher",
    "Defilter",
    "LoadCellCalibration",
    "TareKeeper",
    "TareResult",
    "TareSettings",
    "calibrate",
    "calibrate_batch",
    "compensate",
    "compensate_batch",
    "defilter_batch",
    "evaluate_tare",
    "identify_delay",
    "interp_batch",
    "interp_scalar",
    "tare_index",
    "tares_batch",
]
