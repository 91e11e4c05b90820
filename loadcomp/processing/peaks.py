"""Per-compression peaks: cycle detection on the pose, peak forces, depth, reference, statistics.

Units: times integer ns on the common timeline (:mod:`loadcomp.processing.timeline`), z mm up
positive,
forces N compression positive, 1 kgf = 9.80665 N.

**Cycles** (:class:`CycleDetector`, pose stream only): alternating extrema of z with hysteresis
h (``hysteresis_mm``). A top is confirmed when z falls h below the running maximum, a bottom when
z rises h above the running minimum; a compression cycle is (top₀, bottom, top₁), closed when
top₁ is confirmed, or when z has not exceeded top₁ for ``close_after_s`` (the last compression of
a step, followed by a retract or a pause). Its depth reference is z_ref = min(z(top₀), z(top₁)),
the contact zero point (the first compression starts from the approach, the last ends in the
retract: both higher). The approach and the retract are single moves with no bottom, so they
never make a cycle.

**Peaks** (:func:`peak_of_cycle`): within [top₀, top₁] the largest sample, then a least-squares
parabola through the samples within ±``fit_half_window_s`` of it; its vertex is the peak (the
sample maximum if the vertex falls outside the fit window). This is unbiased for a smooth peak
to O(w⁴) and averages the noise of ≈ 50 samples (a plain maximum is biased up by ≈ 2.5 σ).
The same estimator is applied to the raw force (F_mes: tared, uncompensated), to the
compensated one and to the reference (the simulator's true contact force, 250 Hz), so their
biases cancel. **Free air** (reference peak below ``free_air_threshold_n``, or no contact): the
reference is 0 N and the "peak" is the force at the bottom of the stroke (parabola through the
pose z near its minimum for the bottom time, parabola through the force samples around it for the
value) — the residual inertial error. **Depth**: z_ref − z(t_peak) − δ(F_peak) (true depth:
encoder depth minus the arm deflection). Without truth, a known spring gives the reference
F_ref = preload + k·(depth_enc − δ(F_ref)) (three fixed-point steps), and a run declared in free
air (``free_air_run``: nothing under the tool) the reference 0 N.

**Counting**: compressions are numbered within their test (from the running flag) and their
procedure step (TestState ``step``); a step of ``count`` compressions counts its last
``count_last`` (default 30 of 60), or, with no count, those after ``skip_first``.

**Statistics** (:func:`summarize`): over the n counted compressions, deviation e_i = peak_i −
ref_i; mean ē, standard deviation s; combined standard uncertainty of the mean
u = √(s²/n + (u_rel·F̄_ref)²) (type A plus the reference's relative standard uncertainty),
expanded U = 2·u (k = 2). Pass: |ē| ≤ tolerance (0.4 kgf); ``pass_guarded`` also requires
|ē| + U ≤ tolerance (guard-banded acceptance).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from loadcomp.processing.compliance import Compliance

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
KGF_N = 9.80665


@dataclass(frozen=True, slots=True)
class PeakParams:
    """Numbers of the peak stage (from ``PeakSettings``), ns and N."""

    hysteresis_mm: float = 5.0
    close_after_ns: int = 300_000_000
    fit_half_ns: int = 25_000_000
    count_last: int = 30
    skip_first: int = 30
    free_air_threshold_n: float = 2.0
    spring_rate_n_mm: float | None = None
    preload_n: float = 0.0
    free_air_run: bool = False  # nothing under the tool: reference 0 N when none is recorded


# --------------------------------------------------------------------------- cycles
@dataclass(frozen=True, slots=True)
class Cycle:
    """One compression: the maximum before, the minimum, the maximum after (host ns, mm)."""

    t_top0: int
    z_top0: float
    t_bottom: int
    z_bottom: float
    t_top1: int
    z_top1: float

    @property
    def z_ref(self) -> float:
        return min(self.z_top0, self.z_top1)


class CycleDetector:
    """Streaming cycle detection on (t, z) pose samples (module docstring)."""

    __slots__ = ("_bottom", "_hi", "_lo", "_top0", "_up", "close_ns", "h")

    def __init__(self, hysteresis_mm: float, close_after_ns: int) -> None:
        self.h = float(hysteresis_mm)
        self.close_ns = int(close_after_ns)
        self._up = True
        self._hi: tuple[int, float] | None = None
        self._lo: tuple[int, float] = (0, 0.0)
        self._top0: tuple[int, float] | None = None
        self._bottom: tuple[int, float] | None = None

    def update(self, t: int, z: float) -> Cycle | None:
        if self._hi is None:
            self._hi = (t, z)
            return None
        if self._up:
            hi = self._hi
            if z > hi[1]:
                self._hi = hi = (t, z)
            bottom = self._bottom
            if z < hi[1] - self.h:
                self._up = False
                self._lo = (t, z)
                top0 = self._top0
                self._top0 = hi
                self._bottom = None
                if bottom is not None and top0 is not None:
                    return Cycle(top0[0], top0[1], bottom[0], bottom[1], hi[0], hi[1])
            elif bottom is not None and t - hi[0] >= self.close_ns and self._top0 is not None:
                top0 = self._top0
                self._top0 = hi
                self._bottom = None
                return Cycle(top0[0], top0[1], bottom[0], bottom[1], hi[0], hi[1])
            return None
        lo = self._lo
        if z < lo[1]:
            self._lo = lo = (t, z)
        if z > lo[1] + self.h:
            self._up = True
            self._bottom = lo
            self._hi = (t, z)
        return None


def detect_cycles(t: IntArray, z: FloatArray, hysteresis_mm: float, close_after_ns: int
                  ) -> list[Cycle]:
    """Every cycle of a whole pose stream (the streaming detector, run over the arrays)."""
    det = CycleDetector(hysteresis_mm, close_after_ns)
    out = []
    for ti, zi in zip(t.tolist(), z.tolist(), strict=True):
        c = det.update(ti, zi)
        if c is not None:
            out.append(c)
    return out


# --------------------------------------------------------------------------- fits
def _parabola(x: FloatArray, y: FloatArray) -> tuple[float, float, float] | None:
    """Least-squares y ≈ c0 + c1·x + c2·x² (None if degenerate).

    Normal equations with exactly rounded sums (``math.fsum``) and Cramer's rule, so the result
    depends only on the sample values, not on array layout: the streaming node and the batch
    engine compute the same floats.
    """
    if len(x) < 3:
        return None
    xl = x.tolist()
    yl = y.tolist()
    x2 = [v * v for v in xl]
    s0 = float(len(xl))
    s1 = math.fsum(xl)
    s2 = math.fsum(x2)
    s3 = math.fsum([a * b for a, b in zip(x2, xl, strict=True)])
    s4 = math.fsum([a * a for a in x2])
    t0 = math.fsum(yl)
    t1 = math.fsum([a * b for a, b in zip(xl, yl, strict=True)])
    t2 = math.fsum([a * b for a, b in zip(x2, yl, strict=True)])
    det = s0 * (s2 * s4 - s3 * s3) - s1 * (s1 * s4 - s3 * s2) + s2 * (s1 * s3 - s2 * s2)
    if det == 0.0 or not math.isfinite(det):
        return None
    c0 = (t0 * (s2 * s4 - s3 * s3) - s1 * (t1 * s4 - s3 * t2) + s2 * (t1 * s3 - s2 * t2)) / det
    c1 = (s0 * (t1 * s4 - s3 * t2) - t0 * (s1 * s4 - s3 * s2) + s2 * (s1 * t2 - t1 * s2)) / det
    c2 = (s0 * (s2 * t2 - t1 * s3) - s1 * (s1 * t2 - t1 * s2) + t0 * (s1 * s3 - s2 * s2)) / det
    return c0, c1, c2


def fit_max(t: IntArray, f: FloatArray, lo: int, hi: int, half_ns: int
            ) -> tuple[int, float] | None:
    """(time, value) of the peak of f within [lo, hi] (module docstring); None if no samples."""
    a = int(np.searchsorted(t, lo, side="left"))
    b = int(np.searchsorted(t, hi, side="right"))
    if b <= a:
        return None
    k = a + int(np.argmax(f[a:b]))
    tk = int(t[k])
    i0 = int(np.searchsorted(t, tk - half_ns, side="left"))
    i1 = int(np.searchsorted(t, tk + half_ns, side="right"))
    x = (t[i0:i1] - tk).astype(np.float64) * 1e-9
    c = _parabola(x, f[i0:i1])
    if c is None or c[2] >= 0.0:
        return tk, float(f[k])
    xv = -c[1] / (2.0 * c[2])
    if not (x[0] <= xv <= x[-1]):
        return tk, float(f[k])
    return tk + round(xv * 1e9), c[0] + c[1] * xv + c[2] * xv * xv


def fit_at(t: IntArray, f: FloatArray, t_eval: int, half_ns: int) -> float | None:
    """Value at ``t_eval`` of the parabola through the samples within ±half of it."""
    i0 = int(np.searchsorted(t, t_eval - half_ns, side="left"))
    i1 = int(np.searchsorted(t, t_eval + half_ns, side="right"))
    if i1 - i0 < 3:
        return None
    x = (t[i0:i1] - t_eval).astype(np.float64) * 1e-9
    c = _parabola(x, f[i0:i1])
    return None if c is None else c[0]


def fit_min_time(t: IntArray, z: FloatArray, t_near: int, half_ns: int) -> int:
    """Sub-sample time of the minimum of z near ``t_near`` (parabola vertex, else t_near)."""
    i0 = int(np.searchsorted(t, t_near - half_ns, side="left"))
    i1 = int(np.searchsorted(t, t_near + half_ns, side="right"))
    x = (t[i0:i1] - t_near).astype(np.float64) * 1e-9
    c = _parabola(x, z[i0:i1]) if i1 - i0 >= 3 else None
    if c is None or c[2] <= 0.0:
        return t_near
    xv = -c[1] / (2.0 * c[2])
    if not (x[0] <= xv <= x[-1]):
        return t_near
    return t_near + round(xv * 1e9)


# --------------------------------------------------------------------------- one cycle
@dataclass(frozen=True, slots=True)
class PeakValues:
    """What a cycle's peak is, before numbering: forces N, depth mm, times host ns."""

    t_peak: int
    raw_peak_n: float
    peak_n: float
    depth_mm: float
    reference_n: float | None
    free_air: bool


def _interp_z(t: IntArray, z: FloatArray, x: int) -> float:
    j = int(np.searchsorted(t, x, side="right")) - 1
    if j < 0:
        return float(z[0])
    if j >= len(t) - 1 or int(t[j]) == x:
        return float(z[j])
    w = float(x - int(t[j])) / float(int(t[j + 1]) - int(t[j]))
    return float(z[j]) + (float(z[j + 1]) - float(z[j])) * w


def peak_of_cycle(c: Cycle, p: PeakParams, compliance: Compliance | None,
                  t_f: IntArray, f_mes: FloatArray, f_comp: FloatArray,
                  t_z: IntArray, z: FloatArray,
                  t_ref: IntArray | None, f_ref: FloatArray | None,
                  cache: dict[str, Any] | None = None) -> PeakValues | None:
    """The peak of cycle ``c`` from force, pose and (optional) reference samples around it.

    ``cache``: a dict kept per cycle by a caller that evaluates several streams of the same
    samples (the reference and raw results do not depend on the estimator)."""
    lo, hi, half = c.t_top0, c.t_top1, p.fit_half_ns
    cache = {} if cache is None else cache
    if "ref" not in cache:
        ref_v: float | None = None
        if t_ref is not None and f_ref is not None and len(t_ref):
            rp = fit_max(t_ref, f_ref, lo, hi, half)
            ref_v = rp[1] if rp is not None else None
        cache["ref"] = ref_v
    ref: float | None = cache["ref"]
    if ref is None and p.free_air_run:
        ref = 0.0
    free = ref is not None and ref < p.free_air_threshold_n
    if free:
        if "tb" not in cache:
            cache["tb"] = fit_min_time(t_z, z, c.t_bottom, half)
        tb = cache["tb"]
        if "raw_b" not in cache:
            cache["raw_b"] = fit_at(t_f, f_mes, tb, half)
        raw = cache["raw_b"]
        comp = fit_at(t_f, f_comp, tb, half)
        if raw is None or comp is None:
            return None
        depth = c.z_ref - _interp_z(t_z, z, tb)
        return PeakValues(tb, raw, comp, depth, 0.0, True)
    cp = fit_max(t_f, f_comp, lo, hi, half)
    if "raw" not in cache:
        cache["raw"] = fit_max(t_f, f_mes, lo, hi, half)
    rw = cache["raw"]
    if cp is None or rw is None:
        return None
    t_pk, comp = cp
    depth_enc = c.z_ref - _interp_z(t_z, z, t_pk)

    def dl(f: float) -> float:
        return compliance.delta_at(max(f, 0.0)) if compliance is not None else 0.0

    depth = depth_enc - dl(comp)
    if ref is None and p.spring_rate_n_mm is not None:
        ref = p.preload_n + p.spring_rate_n_mm * depth_enc
        for _ in range(3):
            ref = p.preload_n + p.spring_rate_n_mm * (depth_enc - dl(ref))
    return PeakValues(t_pk, rw[1], comp, depth, ref, False)


def is_counted(cycle_in_step: int, count: int, p: PeakParams) -> bool:
    """Settling compressions are not counted (module docstring, Counting)."""
    if count > 0:
        return cycle_in_step > count - p.count_last
    return cycle_in_step > p.skip_first


# --------------------------------------------------------------------------- statistics
@dataclass(frozen=True, slots=True)
class PeakSummary:
    """Mean peak deviation of one stream over the counted compressions (module docstring)."""

    n: int
    mean_dev_n: float | None
    mean_dev_kgf: float | None
    mean_dev_pct: float | None
    u95_n: float | None
    u95_kgf: float | None
    max_abs_dev_kgf: float | None
    mean_reference_n: float | None
    passed: bool | None
    passed_guarded: bool | None

    def to_dict(self) -> dict[str, float | int | bool | None]:
        return {"n": self.n, "mean_dev_n": self.mean_dev_n, "mean_dev_kgf": self.mean_dev_kgf,
                "mean_dev_pct": self.mean_dev_pct, "u95_n": self.u95_n,
                "u95_kgf": self.u95_kgf, "max_abs_dev_kgf": self.max_abs_dev_kgf,
                "mean_reference_n": self.mean_reference_n, "pass": self.passed,
                "pass_guarded": self.passed_guarded}


def summarize(values: Sequence[float], references: Sequence[float], *, free_air: bool,
              tolerance_kgf: float = 0.4, reference_u_rel: float = 0.0) -> PeakSummary:
    """Statistics of peak − reference over counted compressions (N in, N and kgf out)."""
    v = np.asarray(values, dtype=np.float64)
    r = np.asarray(references, dtype=np.float64)
    n = len(v)
    if n == 0:
        return PeakSummary(0, None, None, None, None, None, None, None, None, None)
    e = v - r
    mean = float(np.mean(e))
    s = float(np.std(e, ddof=1)) if n > 1 else 0.0
    r_mean = float(np.mean(r))
    u = math.sqrt(s * s / n + (reference_u_rel * r_mean) ** 2)
    u95 = 2.0 * u
    pct = None if free_air or np.any(r <= 0) else float(np.mean(e / r) * 100.0)
    tol = tolerance_kgf * KGF_N
    return PeakSummary(n, mean, mean / KGF_N, pct, u95, u95 / KGF_N,
                       float(np.max(np.abs(e))) / KGF_N, r_mean, abs(mean) <= tol,
                       abs(mean) + u95 <= tol)


__all__ = [
    "Cycle",
    "CycleDetector",
    "PeakParams",
    "PeakSummary",
    "PeakValues",
    "detect_cycles",
    "fit_at",
    "fit_max",
    "fit_min_time",
    "is_counted",
    "peak_of_cycle",
    "summarize",
]
