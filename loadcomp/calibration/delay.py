"""The matching delay of each estimator, fitted on a free-air run (``loadcomp identify-delay``).

In free air F_mes = −m·a_true exactly (no contact force), so the delay D minimising
Σ (F_mes(t) + m·a_est(t + D)·10⁻³)² over the moving part of a free-air test is the estimator's
lag plus the residual offset between the two streams' timelines. Forces N, accelerations mm/s²,
times ns, D in s and in EGM samples.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from loadcomp.calibration.identify import grid_argmin
from loadcomp.processing.offline import NodeResult
from loadcomp.processing.pairing import interp
from loadcomp.processing.peaks import detect_cycles

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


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
    """Fit D (module docstring): the minimum of the cost over the grid lo, lo + step, … ≤ hi
    samples, then a parabola through the best three grid points. The grid is searched coarse to
    fine (:func:`~loadcomp.calibration.identify.grid_argmin`, every tenth point): the cost is
    smooth over a coarse step (0.5 samples ≈ 2 ms, against a compression's ≈ 125 samples), so
    this finds the fine grid's minimum at a tenth of the evaluations. The caller selects the
    samples (moving, in free air, tared)."""
    if len(t_f) < 100:
        raise ValueError(f"{name}: too few free-air force samples to identify a delay")
    ts_ns = ts_s * 1e9
    grid = np.arange(lo_samples, hi_samples + 1e-9, step_samples)

    def at(i: int) -> float:
        target = t_f + np.int64(round(grid[i] * ts_ns))
        r = f_mes + interp(target, tau, a_mm_s2) * 1e-3 * m_kg
        return float(np.mean(r * r))

    k = grid_argmin(at, len(grid), coarse=10)
    best = float(grid[k])
    c1 = at(k)
    if 0 < k < len(grid) - 1:
        c0, c2 = at(k - 1), at(k + 1)
        den = c0 - 2 * c1 + c2
        if den > 0:
            best += 0.5 * step_samples * (c0 - c2) / den
    return DelayFit(name, best * ts_s, best, math.sqrt(c1), len(t_f))


def fit_delays(res: NodeResult, pose_z_mm: FloatArray) -> list[DelayFit]:
    """Every estimator's delay from a free-air run processed with zero delays: the tared force
    samples within the run's compressions (± 0.2 s)."""
    st = res.settings
    cycles = detect_cycles(res.pose_time_ns, pose_z_mm, st.peaks.hysteresis_mm,
                           st.peaks.close_after_ns)
    tare = next((t for t in res.tares if t.ok), None)
    if not cycles or tare is None:
        raise ValueError("no tared compressions to identify a delay from")
    lo = cycles[0].t_bottom - 200_000_000
    hi = cycles[-1].t_bottom + 200_000_000
    out = []
    for name, e in res.estimates.items():
        fc = res.forces[name]
        sel = (fc.time_ns >= lo) & (fc.time_ns <= hi) & fc.tared
        out.append(identify_delay(name, fc.time_ns[sel], fc.fz_mes_n[sel], tare.m_tool_kg,
                                  e.time_ns, e.a_mm_s2, st.ts_s))
    return out


__all__ = ["DelayFit", "fit_delays", "identify_delay"]
