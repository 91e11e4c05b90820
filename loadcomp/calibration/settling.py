"""The load cell's settling and creep identified from the calibration procedure's spring step.

The step (``loadcomp simulate --case calibration-step``; on the real cell the same RAPID row: a
rapid press into the static test's spring, a hold, the release) gives a load that is constant
while the robot holds still, once the arm has settled. The gauges' relaxation
(:class:`~loadcomp.processing.loadcell.Settling`: the reading responds at once and then loses
the fraction ρ of the change with the time constant τ, and a further fraction ρ_c with the
creep's τ_c of minutes) is then the only thing that still moves the reading.
:func:`identify_settling`:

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
3. **The fit**: for trial terms the inverse (the very ``Settling`` the processing runs) is
   applied to the box's readings from 1 s before the press (at rest: taken as settled; its
   state then carries the press's whole history), and the result must be constant over the fit
   window: residual = 0.1 s block means of it − (c + d·t), c and d by linear least squares (d
   takes a slow drift: a creep too slow for the hold, a thermal drift), the terms' (ρ, ln τ) by
   ``scipy.optimize.least_squares``. Past the arm's ringing the inverse is fed the blocks' means
   (:func:`_decimated`: exact for a held load, and ≈ 100× fewer records). First the settling
   alone (three starts τ = 0.3, 1, 3 s) over the hold, or, if the hold lasts
   ``CREEP_HOLD_MIN_S`` (120 s) past the arm, over its first ``FIRST_FIT_S`` (18 s); then, for
   such a hold, settling and creep together over all of it (from that result and τ_c = a tenth
   and a third of the hold; the settling's τ below ``CREEP_SPLIT_S``, the creep's above). The
   readings are the box's filtered ones: the inverse and the box's low-pass are both linear and
   time-invariant, so they commute, and the low-pass's transient is long over by the window.
   Uncertainty (1σ): the covariance of the block-mean fit (blocks ≫ the filter's correlation
   time, so nearly independent) combined with the spread over the fits from later starts. The
   release's check fits the settling alone, with the hold's creep inverted as found.

Units: N (compression positive), s on the box's clock (``ft_sequence`` / 7000 Hz), mm.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from loadcomp.calibration.identify import stationary_stretches
from loadcomp.processing.loadcell import FT_CLOCK_HZ, Settling, step_ticks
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
FIRST_FIT_S = 18.0
"""On a hold long enough for the creep, the settling alone is fitted first over this much of it
(the start of the joint fit), s."""
CREEP_HOLD_MIN_S = 120.0
"""The creep is fitted when the hold lasts this long after the arm has settled (shorter: only
its onset shows, taken by the drift d)."""
CREEP_SPLIT_S = 10.0
"""Time constants below this are the settling, above it the creep (both fitted: bounds), s."""


@dataclass(frozen=True, slots=True)
class WindowFit:
    """One fit window's result: the settling ρ ± u, τ ± u (s); the creep likewise (None: not
    fitted in this window); drift d (N/s), block residual RMS with the fitted terms and without
    any (N), blocks used, window start/end after the stretch's start (s)."""

    fraction: float
    u_fraction: float
    time_s: float
    u_time_s: float
    creep_fraction: float | None
    u_creep_fraction: float | None
    creep_time_s: float | None
    u_creep_time_s: float | None
    drift_n_s: float
    rms_n: float
    rms_none_n: float
    blocks: int
    start_s: float
    end_s: float

    @property
    def terms(self) -> tuple[tuple[float, float], ...]:
        """(ρ, τ) of the settling, then of the creep if fitted (:class:`Settling`'s order)."""
        out = [(self.fraction, self.time_s)]
        if self.creep_fraction is not None and self.creep_time_s is not None:
            out.append((self.creep_fraction, self.creep_time_s))
        return tuple(out)

    def describe(self) -> dict[str, Any]:
        return {k: getattr(self, k) for k in self.__slots__}


@dataclass(frozen=True, slots=True)
class SettlingFit:
    """The settling (module docstring): ``fraction`` ± ``u_fraction``, ``time_s`` ±
    ``u_time_s`` (statistical and fit-start spread combined); the creep the same way (None: the
    hold does not resolve it); ``hold``: the main fit, ``later``: the fits from later starts,
    ``release``: the check on the release (None: no stretch after the hold); ``step_n``: the
    reading's step into the hold (N); ``depth_mm``: the hold's depth below the pose before the
    press."""

    fraction: float
    u_fraction: float
    time_s: float
    u_time_s: float
    creep_fraction: float | None
    u_creep_fraction: float | None
    creep_time_s: float | None
    u_creep_time_s: float | None
    hold: WindowFit
    later: tuple[WindowFit, ...]
    release: WindowFit | None
    step_n: float
    depth_mm: float

    def describe(self) -> dict[str, Any]:
        """JSON-able summary (figures, uncertainties, residuals, windows)."""
        return {"fraction": self.fraction, "u_fraction": self.u_fraction,
                "time_s": self.time_s, "u_time_s": self.u_time_s,
                "creep_fraction": self.creep_fraction, "u_creep_fraction": self.u_creep_fraction,
                "creep_time_s": self.creep_time_s, "u_creep_time_s": self.u_creep_time_s,
                "step_n": self.step_n, "depth_mm": self.depth_mm,
                "hold": self.hold.describe(), "later_starts": [w.describe() for w in self.later],
                "release_check": None if self.release is None else self.release.describe(),
                "method": "calibration.settling.identify_settling: the Settling inverse made "
                          "constant over the hold (0.1 s blocks, c + d·t), arm settling "
                          "excluded; creep fitted when the hold is "
                          f"≥ {CREEP_HOLD_MIN_S:g} s after the arm"}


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
    order = np.argsort(k, kind="stable")  # each block's samples in their order, as a mask has
    bounds = np.searchsorted(k[order], np.arange(n + 1))
    for i in range(n):
        m = order[bounds[i]:bounds[i + 1]]
        if len(m) >= 5:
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


def _decimated(y: FloatArray, seq: IntArray, k: IntArray, n: int, i0: int
               ) -> tuple[FloatArray, IntArray]:
    """The readings as the fit feeds them to the inverse: every record before index ``i0`` (the
    press and the arm's ringing), then one per block — its mean, at the box tick of the block's
    middle record. The inverse is exact for a load held between two records whatever the ticks
    between them, and the window's load is held (only noise and the slow terms move it): the
    result on block means and the block means of the full-rate result differ by far less than
    the noise (a 300 s hold goes from 0.3 M records to 3 000 per trial)."""
    idx = np.flatnonzero(k >= 0)
    kk = k[idx]
    first = np.full(n, -1, dtype=np.int64)
    last = np.full(n, -1, dtype=np.int64)
    first[kk[::-1]] = idx[::-1]  # the first and last record of each block
    last[kk] = idx
    if (last < 0).any():
        raise ValueError("a fit block of the hold has no record (a gap in the recording)")
    means = _block_means(y, k, n)
    return (np.concatenate((y[:i0], means)),
            np.concatenate((seq[:i0], seq[(first + last) // 2])))


def fit_window(y: FloatArray, seq: IntArray, t: FloatArray, a: float, b: float,
               start_s: float, *, starts: Sequence[Sequence[float]],
               fixed: Sequence[tuple[float, float]] = ()) -> WindowFit:
    """The terms that make the inverse of the readings ``y`` (N, at box ticks ``seq``, box
    time ``t`` s) constant from ``a + start_s`` to ``b`` (s) (module docstring, 3).

    ``starts``: the fit's starting points, each (ρ, τ s) for the settling alone or
    (ρ, τ, ρ_c, τ_c s) with the creep; ``fixed``: terms taken as known, inverted after the
    fitted ones (the hold's creep, for the release's check)."""
    from scipy.optimize import least_squares

    end = int(np.searchsorted(t, b, side="right"))
    y, seq, t = y[:end], seq[:end], t[:end]
    k, n = _blocks(t, a + start_s, b)
    if n < 10:
        raise ValueError("the hold is too short for a settling fit (< 1 s after the arm)")
    tb = np.asarray(a + start_s + (np.arange(n) + 0.5) * BLOCK_S, dtype=np.float64)
    yd, sd = _decimated(y, seq, k, n, int(np.searchsorted(t, a + start_s)))
    creep = len(starts[0]) == 4
    lo, hi = [0.0, math.log(0.02)], [0.2, math.log(CREEP_SPLIT_S if creep else 60.0)]
    if creep:
        lo, hi = lo + [0.0, math.log(CREEP_SPLIT_S)], hi + [0.2, math.log(3600.0)]

    def terms(p: FloatArray) -> list[tuple[float, float]]:
        return [(float(p[i]), math.exp(float(p[i + 1]))) for i in range(0, len(p), 2)]

    def inverse(p: FloatArray) -> FloatArray:
        return Settling(terms(p) + list(fixed)).run(yd, sd)[-n:]

    def res(p: FloatArray) -> FloatArray:
        return _profile(inverse(p), tb)[0]

    none = _profile(Settling(list(fixed)).run(yd, sd)[-n:], tb)[0]
    best = None
    for x0 in starts:
        p0 = np.array([v if i % 2 == 0 else math.log(v) for i, v in enumerate(x0)])
        r = least_squares(res, np.clip(p0, np.array(lo) + 1e-12, np.array(hi) - 1e-12),
                          bounds=(lo, hi), x_scale=np.array([1e-3, 1.0] * (len(p0) // 2)))
        if best is None or r.cost < best.cost:
            best = r
    assert best is not None
    r = best.fun
    dof = max(1, n - 2 - len(best.x))
    s2 = float(r @ r) / dof
    J = best.jac
    try:
        u = np.sqrt(np.maximum(np.diag(np.linalg.inv(J.T @ J) * s2), 0.0))
    except np.linalg.LinAlgError:
        u = np.full(len(best.x), math.inf)
    (rho, tau), *rest = terms(best.x)
    _, coef = _profile(inverse(best.x), tb)
    c_rho, c_tau = rest[0] if rest else (None, None)
    return WindowFit(rho, float(u[0]), tau, tau * float(u[1]), c_rho,
                     None if not rest else float(u[2]),
                     c_tau, None if c_tau is None else c_tau * float(u[3]), float(coef[1]),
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
    pb = box_span(runs[before[-1]])
    pre = y[(t >= pb[1] - 1.0) & (t <= pb[1])]
    post = y[(t >= b - 1.0) & (t <= b)]
    after = box_span(runs[h + 1]) if h + 1 < len(runs) else None
    i0 = int(np.searchsorted(t, pb[1] - 1.0))  # at rest before the press: taken as settled
    fy, fseq, ft = y[i0:], seq[i0:], t[i0:]  # what the fits run over
    q = _quiet_start(ft, fy, a, b)
    alone = [(0.003, tau0) for tau0 in (0.3, 1.0, 3.0)]
    long = b - a - q >= CREEP_HOLD_MIN_S
    hold = fit_window(fy, fseq, ft, a, min(b, a + q + FIRST_FIT_S) if long else b, q,
                      starts=alone)
    if long:
        span = b - a - q
        hold = fit_window(fy, fseq, ft, a, b, q, starts=[
            (hold.fraction, hold.time_s, 0.3 * hold.fraction, tc) for tc in (span / 10, span / 3)])
    again = [tuple(v for term in hold.terms for v in term)] if hold.creep_fraction is not None \
        else alone
    later = tuple(fit_window(fy, fseq, ft, a, b, q + d, starts=again) for d in LATER_STARTS_S)
    rel = None
    if after is not None:
        ra, rb = after
        try:
            rel = fit_window(fy, fseq, ft, ra, rb, _quiet_start(ft, fy, ra, rb), starts=alone,
                             fixed=hold.terms[1:])
        except ValueError:
            rel = None

    def spread(name: str) -> float | None:
        """The hold's 1σ of ``name`` combined with the later starts' spread (None: not fitted)."""
        v0, u = getattr(hold, name), getattr(hold, "u_" + name)
        if v0 is None or u is None:
            return None
        return math.hypot(u, max([abs(v - v0) for v in (getattr(x, name) for x in later)
                                  if v is not None], default=0.0))

    return SettlingFit(hold.fraction, float(spread("fraction") or 0.0), hold.time_s,
                       float(spread("time_s") or 0.0), hold.creep_fraction,
                       spread("creep_fraction"), hold.creep_time_s, spread("creep_time_s"),
                       hold, later, rel, float(np.mean(post) - np.mean(pre)), depth)

__all__ = ["SettlingFit", "WindowFit", "box_time_s", "fit_window", "identify_settling"]
