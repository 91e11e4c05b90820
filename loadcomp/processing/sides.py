"""Side inputs of the estimators: streams besides the pose that some estimators also take.

An estimator declares the streams it needs in ``side_inputs`` (e.g. ``("force",)``); before it
takes the pose at τ it observes every sample of those streams with τ_prev < t ≤ τ, in time order
(:meth:`~loadcomp.processing.estimators.base.Estimator.observe`; nothing before the first
pose). The streams, all on the common timeline (integer ns):

- ``force``: the calibrated, de-filtered load-cell force F_cal, N, compression positive, *not*
  tared (free air at rest: −m·g) — the estimation node's own force front;
- ``accel``: the tool accelerometer's specific force along the tool axis, mm/s², up positive
  (free air at rest: +g), fed by whoever ingests the accelerometer (:meth:`SideFeed.add`).

Determinism as for the force the compliance needs: a pose waits until each side stream it needs
has a sample at or after τ, or has been received past the pose's deadline (receive time +
``bound``); a pose decided without its side samples is flagged late. So what an estimator sees
depends on timestamps only, not on how the streams were cut or interleaved.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from loadcomp.processing.arrays import Columns
from loadcomp.processing.estimation import EstimatorBank

IntArray = NDArray[np.int64]
FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

NEVER = -(1 << 62)
SIDE_STREAMS = ("force", "accel")


class SideStream:
    """One side stream's samples (t, recv, v) in time order, and how far it was given out."""

    __slots__ = ("buf", "given_t")

    def __init__(self) -> None:
        self.buf = Columns({"t": np.int64, "recv": np.int64, "v": np.float64})
        self.given_t = NEVER

    def add(self, t: IntArray, recv: IntArray, v: FloatArray) -> None:
        self.buf.append({"t": t, "recv": recv, "v": v})

    def known(self, tau: IntArray, deadline: IntArray) -> BoolArray:
        """Per pose: every sample up to τ is here (a later one came, or the stream was
        received past the pose's deadline)."""
        t, r = self.buf.col("t"), self.buf.col("recv")
        if len(t) == 0:
            return np.zeros(len(tau), dtype=bool)
        return (np.searchsorted(t, tau, side="left") < len(t)) | (int(r[-1]) > deadline)

    def upto(self, tau: IntArray) -> IntArray:
        """Per pose: the buffer index one past its last sample with t ≤ τ."""
        return np.searchsorted(self.buf.col("t"), tau, side="right")

    def first_new(self) -> int:
        """Buffer index of the first sample not given out yet."""
        return int(np.searchsorted(self.buf.col("t"), self.given_t, side="right"))


class SideFeed:
    """The side streams a bank's estimators need, fed to them pose by pose (module docstring).

    The ``force`` stream's samples live in the estimation node's force buffer; the feed keeps
    only how far it was given out (``force_given_t``) and the other streams themselves.
    """

    def __init__(self, bank: EstimatorBank) -> None:
        names = bank.side_inputs
        unknown = sorted(set(names) - set(SIDE_STREAMS))
        if unknown:
            raise ValueError(f"unknown side input(s) {unknown}; known: {list(SIDE_STREAMS)}")
        self.bank = bank
        self.needs_force = "force" in names
        self.streams = {n: SideStream() for n in names if n != "force"}
        self.force_given_t = NEVER

    @property
    def active(self) -> bool:
        return self.needs_force or bool(self.streams)

    def add(self, name: str, t: IntArray, recv: IntArray, v: FloatArray) -> None:
        """Samples of side stream ``name`` (ignored when no estimator needs it)."""
        s = self.streams.get(name)
        if s is not None and len(t):
            s.add(t, recv, v)

    def known(self, tau: IntArray, deadline: IntArray) -> BoolArray:
        """Per pose: every non-force side stream has its samples up to τ."""
        ok = np.ones(len(tau), dtype=bool)
        for s in self.streams.values():
            ok &= s.known(tau, deadline)
        return ok

    def feed(self, tau: IntArray, z: FloatArray, wt: IntArray, wf: FloatArray
             ) -> list[list[tuple[str, float, float, float]]]:
        """Run the bank over poses (τ, z): before each pose its side samples (forces from the
        node's buffer ``wt``/``wf``); per pose the bank's outputs. The first pose gets none:
        the side streams start with the pose stream."""
        if len(tau) and self.force_given_t == NEVER:
            self.force_given_t = int(tau[0])
            for s in self.streams.values():
                s.given_t = int(tau[0])
        srcs: list[tuple[str, list[int], list[float], IntArray]] = []
        if self.needs_force:
            a = int(np.searchsorted(wt, self.force_given_t, side="right"))
            srcs.append(("force", wt[a:].tolist(), wf[a:].tolist(),
                         np.searchsorted(wt[a:], tau, side="right")))
        for name, s in self.streams.items():
            a = s.first_new()
            t = s.buf.col("t")[a:]
            srcs.append((name, t.tolist(), s.buf.col("v")[a:].tolist(),
                         np.searchsorted(t, tau, side="right")))
        starts = [0] * len(srcs)
        observe, update = self.bank.observe, self.bank.update
        out = []
        for i, (ti, zi) in enumerate(zip(tau.tolist(), z.tolist(), strict=True)):
            for j, (name, ts, vs, ends) in enumerate(srcs):
                e = int(ends[i])
                for k in range(starts[j], e):
                    observe(name, ts[k], vs[k])
                starts[j] = e
            out.append(update(ti, zi))
        if len(tau):
            last = int(tau[-1])
            self.force_given_t = max(self.force_given_t, last)
            for s in self.streams.values():
                s.given_t = max(s.given_t, last)
                s.buf.drop_front(s.first_new())
        return out


__all__ = ["SIDE_STREAMS", "SideFeed", "SideStream"]
