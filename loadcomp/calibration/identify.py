"""Identification of the cell from its own streams: clocks, the load cell's low-pass, the arm.

Pure functions over arrays read from recordings (poses, wrenches); nothing here knows the
simulator. Each result carries its uncertainty and residual, so the calibration can say how
well each figure is known.

- :func:`stream_period` — the real period of a counted stream on the host clock: the EGM cycle
  (seqno vs receive time; an IRC5 runs at ≈ 4.032 ms, not the nominal 4 ms) or the box's tick
  (``ft_sequence`` vs receive time; its 7 kHz oscillator is good to ±0.5 %). Least squares of
  receive time on the counter, then again on the samples at or below that line (the fastest
  deliveries: the network's jitter only ever delays).
- :func:`loadcell_filter` — the box's low-pass from the noise of a stationary stretch: the gauges'
  noise is white before the filter, so the reading's power spectrum is the filter's |H(f)|²
  (aliased by the RDT decimation) over a white floor. Model: ``stages`` identical first-order
  sections on the box's 7 kHz ticks, the cascade −3 dB at ``cutoff_hz``. Grid over 1…4 stages
  and cutoffs 0.4…2.5 × the box's reported setting (the start, not the answer); least squares
  of log-spectra. The spectrum pins the structure well but the cutoff only to tens of %, so the
  reported setting is kept when it fits as well as the best cutoff (residual within 10 %: the
  ``u_cutoff_hz`` band); a box whose filter is elsewhere gets the fitted cutoff.
- :func:`stationary_stretch` — the longest stretch in which the pose stays still (the tare
  window, the calibration procedure's stationary holds); :func:`stationary_stretches` — all
  of them (the spring step's hold, :mod:`loadcomp.calibration.settling`).
- :func:`fit_arm_mode` — the arm's dominant mode between the motor side and the tool, from a
  free-air run: there F_mes = −m·a_tool, so the mode (f, ζ) and the matching delay D that make
  −m·a_model(t + D) fit the tared force best are the arm's. Nelder–Mead from a coarse grid.

Units: s, Hz, ns for times; forces N (compression positive); positions mm (up positive).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import cache

import numpy as np
from numpy.typing import NDArray

from loadcomp.processing.estimators.arm import arm_acceleration
from loadcomp.processing.loadcell import FT_CLOCK_HZ, stage_hz
from loadcomp.processing.pairing import interp

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@dataclass(frozen=True, slots=True)
class PeriodFit:
    """Period of a counted stream on the host clock: ``period_s`` ± ``u_period_s`` (1σ);
    ``residual_s``: RMS of the lower-envelope fit's residual; ``samples`` used."""

    period_s: float
    u_period_s: float
    residual_s: float
    samples: int


def stream_period(counter: IntArray, recv_ns: IntArray) -> PeriodFit:
    """The host-clock period of one count of ``counter`` (module docstring). Counters must
    increase (one segment, no restart)."""
    c = np.asarray(counter, dtype=np.float64)
    r = np.asarray(recv_ns, dtype=np.float64)
    if len(c) < 100:
        raise ValueError("too few samples to identify a stream's period (need ≥ 100)")
    if np.any(np.diff(c) <= 0):
        raise ValueError("the counter does not increase: split the stream at its restarts")
    c0, r0 = c[0], r[0]
    x, y = c - c0, r - r0
    slope, icpt = np.polyfit(x, y, 1)
    low = y - (slope * x + icpt) <= 0.0
    if low.sum() >= 50:
        x, y = x[low], y[low]
    coef, cov = np.polyfit(x, y, 1, cov=True)
    res = y - (coef[0] * x + coef[1])
    return PeriodFit(float(coef[0]) * 1e-9, math.sqrt(float(cov[0, 0])) * 1e-9,
                     float(np.sqrt(np.mean(res * res))) * 1e-9, int(len(x)))


def stationary_stretches(t_ns: IntArray, z_mm: FloatArray, *, max_range_mm: float = 0.05,
                         min_s: float = 0.5) -> list[tuple[int, int]]:
    """(t_start, t_end) ns of every run of poses, in time order, whose z stays within
    ``max_range_mm`` of its start, at least ``min_s`` long."""
    z = np.asarray(z_mm, dtype=np.float64)
    out: list[tuple[int, int]] = []
    i = 0
    n = len(z)
    while i < n:
        j = i
        lo = hi = z[i]
        while j + 1 < n:
            lo, hi = min(lo, z[j + 1]), max(hi, z[j + 1])
            if hi - lo > max_range_mm:
                break
            j += 1
        if int(t_ns[j]) - int(t_ns[i]) >= min_s * 1e9:
            out.append((int(t_ns[i]), int(t_ns[j])))
        i = j + 1
    return out


def stationary_stretch(t_ns: IntArray, z_mm: FloatArray, *, max_range_mm: float = 0.05,
                       min_s: float = 0.5) -> tuple[int, int]:
    """(t_start, t_end) ns of the longest run of poses whose z stays within ``max_range_mm``
    of its start (at least ``min_s`` long; ValueError if none)."""
    runs = stationary_stretches(t_ns, z_mm, max_range_mm=max_range_mm, min_s=min_s)
    if not runs:
        raise ValueError(f"no stationary stretch of {min_s:g} s in the poses")
    best = runs[0]
    for r in runs[1:]:
        if r[1] - r[0] > best[1] - best[0]:
            best = r
    return best


@dataclass(frozen=True, slots=True)
class FilterFit:
    """The box's low-pass: ``stages`` first-order sections, the cascade −3 dB at
    ``cutoff_hz`` (± ``u_cutoff_hz``: the cutoffs whose residual is within 10 % of the best);
    ``residual_db``: RMS log-spectrum residual; ``second_db``: the best other stage count's
    (how clearly the structure is told apart); ``reported_hz``: the box's setting."""

    stages: int
    cutoff_hz: float
    u_cutoff_hz: float
    residual_db: float
    second_db: float
    reported_hz: float
    samples: int


def _filter_power(f_hz: FloatArray, stages: int, cutoff_hz: float, decimation: int,
                  rate_hz: float) -> FloatArray:
    """|H|² of the cascade at the record rate, aliased over the decimation (relative)."""
    alpha = 1.0 - math.exp(-2.0 * math.pi * stage_hz(cutoff_hz, stages) / FT_CLOCK_HZ)
    out = np.zeros(len(f_hz))
    for k in range(-decimation, decimation + 1):
        th = 2.0 * math.pi * (f_hz + k * rate_hz) / FT_CLOCK_HZ
        h = alpha / (1.0 - (1.0 - alpha) * np.exp(-1j * th))
        out += np.abs(h) ** (2 * stages)
    return out


def loadcell_filter(force_n: FloatArray, rate_hz: float, reported_hz: float, *,
                    f_lo_hz: float = 3.0, max_stages: int = 4) -> FilterFit:
    """The load cell's low-pass from a stationary stretch's readings (module docstring)."""
    from scipy.signal import welch

    y = np.asarray(force_n, dtype=np.float64)
    nper = int(min(1024, 2 ** math.floor(math.log2(max(len(y) // 4, 16)))))
    if len(y) < 4 * 64:
        raise ValueError("too few stationary force samples to identify the filter")
    f, p = welch(y, fs=rate_hz, nperseg=nper, detrend="linear")
    sel = (f >= f_lo_hz) & (f <= 0.45 * rate_hz)
    f, p = f[sel], p[sel]
    lp = np.log(p)
    dec = max(1, round(FT_CLOCK_HZ / rate_hz))
    cutoffs = reported_hz * np.exp(np.linspace(math.log(0.4), math.log(2.5), 121))
    table = np.empty((max_stages, len(cutoffs)))
    for s in range(1, max_stages + 1):
        for i, fc in enumerate(cutoffs):
            g = _filter_power(f, s, float(fc), dec, rate_hz)
            table[s - 1, i] = _log_fit(g, p, lp)
    s_best, i_best = np.unravel_index(int(np.argmin(table)), table.shape)
    best = float(table[s_best, i_best])
    near = cutoffs[table[s_best] <= best * 1.1 + 1e-12]
    others = [float(table[s].min()) for s in range(max_stages) if s != s_best]
    to_db = 10.0 / math.log(10.0)
    cut = float(cutoffs[i_best])
    if near.min() <= reported_hz <= near.max():
        cut = reported_hz
    return FilterFit(int(s_best) + 1, cut, float(0.5 * (near.max() - near.min())),
                     best * to_db, min(others) * to_db if others else math.nan, reported_hz,
                     len(y))


def _log_fit(g: FloatArray, p: FloatArray, lp: FloatArray) -> float:
    """RMS log residual of p ≈ A·g + B (A, B ≥ 0 by non-negative least squares, weighted 1/p)."""
    from scipy.optimize import nnls

    m = np.column_stack([g / p, np.ones(len(p)) / p])
    coef, _ = nnls(m, np.ones(len(p)))
    model = m @ coef * p
    if not np.all(model > 0):
        return math.inf
    r = np.log(model) - lp
    return float(np.sqrt(np.mean(r * r)))


@dataclass(frozen=True, slots=True)
class ArmFit:
    """The arm's dominant mode between motor side and tool: ``f_hz``, ``zeta``; the matching
    delay ``delay_s``; ``rms_n``: residual of F_mes + m·a_model(t + D), N; ``rms_rigid_n``:
    the same with a rigid arm (a = the motor side's second difference), for comparison."""

    f_hz: float
    zeta: float
    delay_s: float
    rms_n: float
    rms_rigid_n: float
    samples: int


def fit_arm_mode(tau_ns: IntArray, y_mm: FloatArray, t_f_ns: IntArray, f_tared_n: FloatArray,
                 m_kg: float, ts_s: float, *, f_grid_hz: tuple[float, ...] = (3, 5, 8, 12, 18, 27),
                 zeta_grid: tuple[float, ...] = (0.05, 0.15, 0.4, 0.8)) -> ArmFit:
    """Fit the arm mode (module docstring) on a free-air run: poses (τ, y) — every pose of the
    run, for the filter's start — and the tared force samples to fit (t_f, F) within it."""
    from scipy.optimize import minimize

    tau = np.asarray(tau_ns, dtype=np.int64)
    y = np.asarray(y_mm, dtype=np.float64)
    tf = np.asarray(t_f_ns, dtype=np.int64)
    fm = np.asarray(f_tared_n, dtype=np.float64)
    if len(tf) < 100:
        raise ValueError("too few free-air force samples to identify the arm")

    def resid(a: FloatArray, d_s: float) -> float:
        r = fm + interp(tf + np.int64(round(d_s * 1e9)), tau, a) * 1e-3 * m_kg
        return float(np.mean(r * r))

    def cost(x: FloatArray) -> float:
        f_hz, zeta, d_s = float(x[0]), float(x[1]), float(x[2])
        if f_hz <= 0.5 or zeta <= 0.005 or zeta > 3.0 or abs(d_s) > 0.2:
            return math.inf
        return resid(arm_acceleration(y, ts_s, f_hz, zeta), d_s)

    rigid = arm_acceleration(y, ts_s, None, 0.0)
    d_rigid = _best_delay(lambda d: resid(rigid, d), ts_s)
    starts = []
    for f in f_grid_hz:
        for z in zeta_grid:
            a = arm_acceleration(y, ts_s, f, z)
            d = _best_delay(lambda dd, a=a: resid(a, dd), ts_s)  # type: ignore[misc]
            starts.append((resid(a, d), f, z, d))
    _, f0, z0, d0 = min(starts)
    sol = minimize(cost, np.array([f0, z0, d0]), method="Nelder-Mead",
                   options={"xatol": 1e-4, "fatol": 1e-6, "maxiter": 400})
    f_hz, zeta, d_s = (float(v) for v in sol.x)
    return ArmFit(f_hz, zeta, d_s, math.sqrt(float(sol.fun)),
                  math.sqrt(resid(rigid, d_rigid)), len(tf))


def _best_delay(c: Callable[[float], float], ts_s: float) -> float:
    """The delay (s) of least ``c`` on the grid −5 … 20 EGM samples by 0.1, searched coarse to
    fine (every fifth point: the cost is smooth over half a sample)."""
    grid = np.arange(-5.0, 20.0, 0.1) * ts_s
    return float(grid[grid_argmin(lambda i: c(float(grid[i])), len(grid), coarse=5)])


def grid_argmin(at: Callable[[int], float], n: int, *, coarse: int) -> int:
    """The index of the least of ``at(0) … at(n − 1)``, searched coarse to fine: every
    ``coarse``-th point, then every point around the best until the best is inside its
    neighbourhood (``at`` taken once per point). For a cost smooth over ``coarse`` points (one
    minimum at that scale) this is the fine grid's minimum."""
    cost = cache(at)
    k = min(range(0, n, coarse), key=cost)
    lo_i, hi_i = max(k - coarse, 0), min(k + coarse, n - 1)
    while True:
        k = min(range(lo_i, hi_i + 1), key=cost)
        if (k == lo_i and lo_i > 0) or (k == hi_i and hi_i < n - 1):
            lo_i, hi_i = max(k - coarse, 0), min(k + coarse, n - 1)
            continue
        return k


__all__ = ["ArmFit", "FilterFit", "PeriodFit", "fit_arm_mode", "grid_argmin", "loadcell_filter",
           "stationary_stretch", "stationary_stretches", "stream_period"]
