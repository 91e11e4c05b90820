"""The load cell's settling identified from the calibration procedure's spring step.

The step (``loadcomp simulate --case calibration-step``; on the real cell the same RAPID row: a
rapid press into the static test's spring, a hold, the release) gives a load that is constant
while the robot holds still, once the arm has settled. The gauges' relaxation
(:class:`~loadcomp.processing.loadcell.Settle`: the reading responds at once and then loses the
fraction ρ of the change with the time constant τ) is then the only thing that still moves the
reading. :func:`identify_settling`:

1. **The hold**: the deepest stationary stretch of the EGM poses (z within 0.05 mm, ≥ 5 s); the
   release's check: the next stationary stretch after it (≥ 3 s), if any.
2. **The arm's own settling is excluded, not modelled**: EGM is the motor side, so the tool
   rings on the arm's modes (and the spring's friction) for a while after the robot stops. The
   fit starts at the first 0.1 s block from which the reading's in-block spread (linear trend
   removed) stays, for 0.5 s, within 3 × its median over the hold's second half (the noise
   floor): a ringing left then is a few noise σ, oscillating, and nearly orthogonal to a slow
   decay. A slow, non-oscillating settling of the arm would not be seen by this test: the fit's
   start is moved 0.25 s and 0.5 s later and the spread of the results is part of the
   uncertainty.
3. **The fit**: for a trial (ρ, τ) the inverse (the very ``Settle`` the processing runs) is
   applied to the box's readings from the start of the recording (its state carries the press's
   whole history; the recording starts at rest, taken as settled), and the result must be
   constant over the fit window: residual = 0.1 s block means of it − (c + d·t), c and d by
   linear least squares (d takes a slow drift, e.g. the gauges' creep, which an 18 s hold does
   not resolve), (ρ, ln τ) by ``scipy.optimize.least_squares`` from three starts. The readings
   are the box's filtered ones: the inverse and the box's low-pass are both linear and
   time-invariant, so they commute, and the low-pass's transient is long over by the window.
   Uncertainty (1σ): the covariance of the block-mean fit (blocks ≫ the filter's correlation
   time, so nearly independent) combined with the spread over the three fit starts.

Units: N (compression positive), s on the box's clock (``ft_sequence`` / 7000 Hz), mm.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from loadcomp.calibration.identify import stationary_stretches
from loadcomp.processing.loadcell import FT_CLOCK_HZ, Settle, step_ticks
from loadcomp.processing.offline import NodeInputs

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

BLOCK_S = 0.1
"""Block length of the fit's means and of the arm-settling test, s."""
HOLD_MIN_S = 5.0
RELEASE_MIN_S = 3.0
QUIET_FACTOR = 3.0
QUIET_FOR_S = 0.5
LATER_STARTS_S = (0.25, 0.5)


@dataclass(frozen=True, slots=True)
class WindowFit:
    """One fit window's result: ρ ± u, τ ± u (s), drift d (N/s), block residual RMS with the
    fitted settling and without any (N), blocks used, window start/end after the stretch's
    start (s)."""

    fraction: float
    u_fraction: float
    time_s: float
    u_time_s: float
    drift_n_s: float
    rms_n: float
    rms_none_n: float
    blocks: int
    start_s: float
    end_s: float

    def describe(self) -> dict[str, Any]:
        return {k: getattr(self, k) for k in self.__slots__}


@dataclass(frozen=True, slots=True)
class SettlingFit:
    """The settling (module docstring): ``fraction`` ± ``u_fraction``, ``time_s`` ±
    ``u_time_s`` (statistical and fit-start spread combined); ``hold``: the main fit, ``later``:
    the fits from later starts, ``release``: the check on the release (None: no stretch after
    the hold); ``step_n``: the reading's step into the hold (N); ``depth_mm``: the hold's depth
    below the pose before the press."""

    fraction: float
    u_fraction: float
    time_s: float
    u_time_s: float
    hold: WindowFit
    later: tuple[WindowFit, ...]
    release: WindowFit | None
    step_n: float
    depth_mm: float

    def describe(self) -> dict[str, Any]:
        """JSON-able summary (figures, uncertainties, residuals, windows)."""
        return {"fraction": self.fraction, "u_fraction": self.u_fraction,
                "time_s": self.time_s, "u_time_s": self.u_time_s,
                "step_n": self.step_n, "depth_mm": self.depth_mm,
                "hold": self.hold.describe(), "later_starts": [w.describe() for w in self.later],
                "release_check": None if self.release is None else self.release.describe(),
                "method": "calibration.settling.identify_settling: the Settle inverse made "
                          "constant over the hold (0.1 s blocks, c + d·t), arm settling excluded"}


def box_time_s(ft_sequence: IntArray) -> FloatArray:
    """Seconds on the box's clock from the first record (its counter unwrapped; a restart
    continues from the previous record)."""
    ticks = step_ticks(np.asarray(ft_sequence, dtype=np.int64), None)
    return np.cumsum(ticks).astype(np.float64) / FT_CLOCK_HZ


def _blocks(t: FloatArray, a: float, b: float) -> tuple[IntArray, int]:
    """Block index (−1: outside) of every sample for blocks of BLOCK_S from a to b."""
    n = int((b - a) // BLOCK_S)
    k = np.floor((t - a) / BLOCK_S).astype(np.int64)
    k[(t < a) | (k >= n)] = -1
    return k, n


def _block_means(x: FloatArray, k: IntArray, n: int) -> FloatArray:
    use = k >= 0
    s = np.bincount(k[use], weights=x[use], minlength=n)
    c = np.bincount(k[use], minlength=n)
    return np.asarray(s / np.maximum(c, 1), dtype=np.float64)


def _quiet_start(t: FloatArray, y: FloatArray, a: float, b: float) -> float:
    """Where the arm has settled (module docstring, 2): seconds after ``a``."""
    k, n = _blocks(t, a, b)
    spread = np.full(n, np.inf)
    for i in range(n):
        m = k == i
        if m.sum() >= 5:
            tt, yy = t[m], y[m]
            c = np.polyfit(tt - tt.mean(), yy, 1)
            spread[i] = float(np.std(yy - np.polyval(c, tt - tt.mean())))
    floor = float(np.median(spread[n // 2:]))
    run = max(1, round(QUIET_FOR_S / BLOCK_S))
    quiet = spread <= QUIET_FACTOR * floor
    for i in range(n - run):
        if quiet[i:i + run].all():
            return i * BLOCK_S
    raise ValueError("the reading does not settle within the hold: no settling fit possible")


def _profile(s: FloatArray, tb: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Residual of block means ``s`` after c + d·t (least squares) and (c, d)."""
    A = np.column_stack([np.ones_like(tb), tb - tb.mean()])
    coef, *_ = np.linalg.lstsq(A, s, rcond=None)
    return s - A @ coef, coef


def fit_window(y: FloatArray, seq: IntArray, t: FloatArray, a: float, b: float,
               start_s: float) -> WindowFit:
    """(ρ, τ) that make the inverse of the readings ``y`` (N, at box ticks ``seq``, box time
    ``t`` s) constant from ``a + start_s`` to ``b`` (s) (module docstring, 3)."""
    from scipy.optimize import least_squares

    end = int(np.searchsorted(t, b, side="right"))
    y, seq, t = y[:end], seq[:end], t[:end]
    k, n = _blocks(t, a + start_s, b)
    if n < 10:
        raise ValueError("the hold is too short for a settling fit (< 1 s after the arm)")
    tb = np.asarray(a + start_s + (np.arange(n) + 0.5) * BLOCK_S, dtype=np.float64)

    def res(p: FloatArray) -> FloatArray:
        rho, tau = float(p[0]), math.exp(float(p[1]))
        s = Settle(rho, tau).run(y, seq)
        return _profile(_block_means(s, k, n), tb)[0]

    none = res(np.array([0.0, 0.0]))
    best = None
    for tau0 in (0.3, 1.0, 3.0):
        r = least_squares(res, np.array([0.003, math.log(tau0)]),
                          bounds=([0.0, math.log(0.02)], [0.2, math.log(60.0)]),
                          x_scale=np.array([1e-3, 1.0]))
        if best is None or r.cost < best.cost:
            best = r
    assert best is not None
    rho, tau = float(best.x[0]), math.exp(float(best.x[1]))
    r = best.fun
    dof = max(1, n - 4)
    s2 = float(r @ r) / dof
    J = best.jac
    try:
        cov = np.linalg.inv(J.T @ J) * s2
        u_rho, u_ln = math.sqrt(max(cov[0, 0], 0.0)), math.sqrt(max(cov[1, 1], 0.0))
    except np.linalg.LinAlgError:
        u_rho = u_ln = math.inf
    s = Settle(rho, tau).run(y, seq)
    _, coef = _profile(_block_means(s, k, n), tb)
    return WindowFit(rho, u_rho, tau, tau * u_ln, float(coef[1]),
                     float(np.sqrt(np.mean(r * r))), float(np.sqrt(np.mean(none * none))), n,
                     start_s, b - a)


def identify_settling(inp: NodeInputs) -> SettlingFit:
    """The settling from a spring-step recording (module docstring). ValueError if it has no
    hold at depth or the reading does not settle."""
    p, w = inp.pose, inp.wrench
    runs = [r for r in stationary_stretches(p.recv_time_ns, p.z_mm, min_s=RELEASE_MIN_S)]
    if not runs:
        raise ValueError("the step recording has no stationary stretch (the hold)")
    zmean = [float(np.mean(p.z_mm[(p.recv_time_ns >= a) & (p.recv_time_ns <= b)]))
             for a, b in runs]
    holds = [i for i, r in enumerate(runs) if r[1] - r[0] >= HOLD_MIN_S * 1e9]
    if not holds:
        raise ValueError(f"the step recording has no hold of {HOLD_MIN_S:g} s")
    h = min(holds, key=lambda i: zmean[i])
    before = [i for i in range(h) if zmean[i] > zmean[h] + 5.0]
    if not before:
        raise ValueError("no stationary stretch above the hold: not a step from rest")
    depth = zmean[before[-1]] - zmean[h]
    seq = np.asarray(w.ft_sequence, dtype=np.int64)
    y = np.asarray(w.force_n, dtype=np.float64)
    t = box_time_s(seq)
    recv = w.recv_time_ns

    def box_span(r: tuple[int, int]) -> tuple[float, float]:
        i0, i1 = np.searchsorted(recv, [r[0], r[1]])
        return float(t[min(i0, len(t) - 1)]), float(t[max(i1 - 1, 0)])

    a, b = box_span(runs[h])
    q = _quiet_start(t, y, a, b)
    hold = fit_window(y, seq, t, a, b, q)
    later = tuple(fit_window(y, seq, t, a, b, q + d) for d in LATER_STARTS_S)
    rel = None
    if h + 1 < len(runs):
        ra, rb = box_span(runs[h + 1])
        try:
            rel = fit_window(y, seq, t, ra, rb, _quiet_start(t, y, ra, rb))
        except ValueError:
            rel = None
    fr = [hold.fraction] + [x.fraction for x in later]
    ta = [hold.time_s] + [x.time_s for x in later]
    u_fr = math.hypot(hold.u_fraction, max(abs(f - hold.fraction) for f in fr))
    u_ta = math.hypot(hold.u_time_s, max(abs(x - hold.time_s) for x in ta))
    pb = box_span(runs[before[-1]])
    pre = y[(t >= pb[1] - 1.0) & (t <= pb[1])]
    post = y[(t >= b - 1.0) & (t <= b)]
    return SettlingFit(hold.fraction, u_fr, hold.time_s, u_ta, hold, later, rel,
                       float(np.mean(post) - np.mean(pre)), depth)


__all__ = ["SettlingFit", "WindowFit", "box_time_s", "fit_window", "identify_settling"]
