"""Delay matching: each force sample paired with the estimate for its own time.

A causal estimator fed up to pose time τ describes τ − D (D = its lag plus the residual offset
between the two streams' timelines, identified by :mod:`loadcomp.calibration.delay`). The force
sample taken at t is compensated with the estimate for t, interpolated linearly between the two
estimates bracketing τ = t + D::

    F_comp(t) = F_mes(t) + m_tool · a_est(t) · 10⁻³          (N; a in mm/s², up positive)

Which estimate a sample gets depends on timestamps only (so live and replay agree, however the
streams are cut into chunks): with r the sample's receive time and B the bound, the sample is
*covered* if the first estimate with τ ≥ t + D was received (its pose's receive time) by r + B;
otherwise it is *late* and gets the newest estimate received by r + B (0 if none). A sample is
decided once that first estimate exists, or once an estimate received after r + B exists, or —
when the estimates stall altogether — once a force sample received after r + 2B has come (then it
takes what is there).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from loadcomp.processing.arrays import Columns

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]


def interp(x: IntArray, xs: IntArray, ys: FloatArray) -> FloatArray:
    """Linear interpolation at integer ns ``x`` between samples (``xs`` strictly increasing):
    ys[0] before the first, the sample itself at an exact hit or after the last, else
    ys[j] + (ys[j+1] − ys[j])·((x − xs[j]) / (xs[j+1] − xs[j])) with integer differences."""
    n = len(xs)
    if n == 1:  # (every case below gives ys[0])
        return np.full(len(x), ys[0], dtype=np.float64)
    # (np.minimum/np.maximum, not np.clip: the same integers, several times cheaper on the few
    # samples a live call carries; n ≥ 2 and xs strictly increasing: no division by zero)
    j = xs.searchsorted(x, side="right") - 1
    jc = np.minimum(np.maximum(j, 0), n - 2)
    jn = jc + 1
    w = (x - xs[jc]).astype(np.float64) / (xs[jn] - xs[jc]).astype(np.float64)
    out = ys[jc] + (ys[jn] - ys[jc]) * w
    exact = (j >= n - 1) | (xs[jc] == x)
    jj = np.minimum(np.maximum(j, 0), n - 1)
    out = np.where(exact, ys[jj], out)
    return np.where(j < 0, ys[0], out)


def compensate(f_mes: FloatArray, a_mm_s2: FloatArray, m_kg: FloatArray) -> FloatArray:
    """F_comp = F_mes + a·10⁻³·m (N)."""
    return f_mes + a_mm_s2 * 1e-3 * m_kg


class DelayMatcher:
    """One estimator's estimates, and the decision for pending force samples (module docstring).

    ``stall``: False for a smoother whose estimates all come at the end of a replay.
    """

    def __init__(self, estimator: str, delay_ns: int, bound_ns: int, *, stall: bool = True
                 ) -> None:
        self.estimator = estimator
        self.delay_ns = int(delay_ns)
        self.bound_ns = int(bound_ns)
        self.stall = stall
        self._e = Columns({"tau": np.int64, "a": np.float64, "recv": np.int64,
                           "late": np.bool_})
        self.late = 0

    def add_estimates(self, tau: IntArray, a: FloatArray, recv: IntArray, late: BoolArray
                      ) -> None:
        """Estimates in increasing τ (one not newer than the last is ignored); ``late``: the
        estimate's own late flag (its compliance force did not come in time)."""
        if len(tau) == 0:
            return
        last = int(self._e.last("tau")) if len(self._e) else -(1 << 62)
        keep = tau > np.maximum.accumulate(np.concatenate(([last], tau[:-1])))
        if not keep.all():
            tau, a, recv, late = tau[keep], a[keep], recv[keep], late[keep]
        self._e.append({"tau": tau, "a": a, "recv": recv, "late": late})

    def can_decide(self, t0: int, recv0: int, newest_recv: int) -> bool:
        """Whether :meth:`decide` would decide the first pending sample (time ``t0``, receipt
        ``recv0``), i.e. at least one: the same rule on one sample, without arrays."""
        deadline = recv0 + self.bound_ns
        if len(self._e) and (int(self._e.last("tau")) >= t0 + self.delay_ns
                             or int(self._e.last("recv")) > deadline):
            return True
        return self.stall and newest_recv > deadline + self.bound_ns

    def decide(self, t: IntArray, recv: IntArray, newest_recv: int
               ) -> tuple[int, FloatArray, BoolArray, BoolArray]:
        """For pending samples (times ``t``, receive times ``recv``, in order): how many from the
        front are decided, their accelerations (mm/s²), late flags, and whether the estimate
        used was itself late. ``newest_recv``: receive time of the newest force sample seen (the
        stall rule)."""
        n = len(t)
        e_tau, e_a, e_recv = self._e.col("tau"), self._e.col("a"), self._e.col("recv")
        e_late = self._e.col("late")
        ne = len(e_tau)
        target = t + self.delay_ns
        deadline = recv + self.bound_ns
        k = np.searchsorted(e_tau, target, side="left")
        has = k < ne
        decided = has.copy()
        if ne:
            decided |= int(e_recv[-1]) > deadline
        if self.stall:
            decided |= newest_recv > deadline + self.bound_ns
        undecided = np.flatnonzero(~decided)
        m = int(undecided[0]) if len(undecided) else n
        if m == 0:
            return 0, np.zeros(0), np.zeros(0, dtype=bool), np.zeros(0, dtype=bool)
        kk, tg, dl = k[:m], target[:m], deadline[:m]
        if ne == 0:
            a = np.zeros(m)
            late = np.ones(m, dtype=bool)
            used_late = np.zeros(m, dtype=bool)
        else:
            kc = np.minimum(kk, ne - 1)
            covered = (kk < ne) & (e_recv[kc] <= dl)
            a = interp(tg, e_tau, e_a)
            used_late = e_late[kc] | e_late[np.maximum(kc - 1, 0)]
            if not covered.all():
                mi = np.searchsorted(e_recv, dl, side="right") - 1
                held = np.where(mi >= 0, e_a[np.maximum(mi, 0)], 0.0)
                a = np.where(covered, a, held)
                used_late = np.where(covered, used_late, False)
            late = ~covered
        self.late += int(late.sum())
        # forget estimates no later sample can need (targets and deadlines only grow)
        if ne > 4096:
            need = min(int(kk[-1]) - 1, int(np.searchsorted(e_recv, dl[-1], side="right")) - 1)
            if need > 2048:
                self._e.drop_front(need - 1)
        return m, a, late, used_late


__all__ = ["BoolArray", "DelayMatcher", "compensate", "interp"]
