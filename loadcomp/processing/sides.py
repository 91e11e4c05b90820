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
has a sample at or after τ, or has been received past the pose's deadline (receive time r +
``bound`` B); a pose decided without its side samples is flagged late — for the estimators that
take that stream only. So what an estimator sees depends on timestamps only, not on how the
streams were cut or interleaved.

A stream that is *out* holds no pose back: a non-force stream is out for the pose received at r
when it received nothing in (r − 2B, r − B] — silent for a whole bound, judged on what is
surely here when the pose is (what the node holds was received by r − B, the bound's own
premise) — and the poses began before r − 2B (the first 2B of poses wait as before: a stream
that starts with the poses is not out at its start). The estimates of its estimators for that
pose are flagged late; the other estimators go on at once. So an accelerometer that never
comes, or stops, costs the EGM-only estimators only the first 2B of the outage: those poses
wait for it, and the compensator's own stall rule flags the forces that needed them.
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
MAX_HISTORY = 100_000
"""Samples a side stream keeps while no pose takes them (no robot stream: ≥ 1000 s at 100 Hz)."""


class SideStream:
    """One side stream's samples (t, recv, v) in time order, how far it was given out, and the
    receive times of the last ones (whether it is out, module docstring)."""

    __slots__ = ("buf", "given_t", "recv")

    def __init__(self) -> None:
        self.buf = Columns({"t": np.int64, "recv": np.int64, "v": np.float64})
        self.given_t = NEVER
        self.recv = Columns({"r": np.int64})

    def add(self, t: IntArray, recv: IntArray, v: FloatArray) -> None:
        self.buf.append({"t": t, "recv": recv, "v": v})
        last = int(self.recv.last("r")) if len(self.recv) else NEVER
        self.recv.append({"r": np.maximum.accumulate(np.maximum(recv, last))})
        for c in (self.buf, self.recv):
            if len(c) > MAX_HISTORY:
                c.drop_front(len(c) - MAX_HISTORY)

    def out(self, recv: IntArray, bound_ns: int, first_ns: int) -> BoolArray:
        """Per pose received at ``recv``: nothing of this stream received in (r − 2B, r − B],
        and the first pose received (``first_ns``) before r − 2B."""
        r = self.recv.col("r")
        began = recv - 2 * bound_ns > first_ns
        if len(r) == 0:
            return began
        j = np.searchsorted(r, recv - bound_ns, side="right") - 1
        return began & ((j < 0) | (r[np.maximum(j, 0)] <= recv - 2 * bound_ns))

    def forget_before(self, recv_ns: int) -> None:
        """Drop the receive times no pose received at or after ``recv_ns`` + 2B can need
        (``recv_ns``: the oldest such pose's r − 2B)."""
        r = self.recv.col("r")
        k = int(np.searchsorted(r, recv_ns, side="right")) - 1
        if k > 1024:
            self.recv.drop_front(k)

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
        self.takes = {n: tuple(e.side_inputs) for n, e in bank.estimators.items()
                      if e.causal}
        """Per causal estimator, the side streams it takes."""
        self.events: list[str] = []
        self._events_taken = 0
        self._out = dict.fromkeys(self.streams, False)

    @property
    def active(self) -> bool:
        return self.needs_force or bool(self.streams)

    def add(self, name: str, t: IntArray, recv: IntArray, v: FloatArray) -> None:
        """Samples of side stream ``name`` (ignored when no estimator needs it)."""
        s = self.streams.get(name)
        if s is not None and len(t):
            s.add(t, recv, v)

    def known(self, tau: IntArray, recv: IntArray, bound_ns: int, first_ns: int
              ) -> tuple[BoolArray, dict[str, BoolArray], dict[str, BoolArray]]:
        """Per pose (τ, receive time): whether no non-force side stream holds it back (each has
        its samples up to τ, or is out); per stream, whether it has them, and whether it is out
        (module docstring; ``first_ns``: the first pose's receive time)."""
        ok = np.ones(len(tau), dtype=bool)
        have: dict[str, BoolArray] = {}
        out: dict[str, BoolArray] = {}
        for name, s in self.streams.items():
            have[name] = s.known(tau, recv + bound_ns)
            out[name] = s.out(recv, bound_ns, first_ns)
            ok &= have[name] | out[name]
        return ok, have, out

    def late_per_estimator(self, late: BoolArray, stream_late: dict[str, BoolArray]
                           ) -> dict[str, BoolArray]:
        """Per causal estimator: ``late`` or late on any side stream it takes."""
        res = {}
        for name, takes in self.takes.items():
            x = late
            for s in takes:
                if s in stream_late:
                    x = x | stream_late[s]
            res[name] = x
        return res

    def forget_before(self, recv_ns: int) -> None:
        for s in self.streams.values():
            s.forget_before(recv_ns)

    def note_out(self, out: dict[str, BoolArray]) -> None:
        """The decided poses' out flags, in order: an event each time a stream goes out or
        comes back."""
        for name, o in out.items():
            flips = np.flatnonzero(np.diff(np.concatenate(([self._out[name]], o)).astype(int)))
            for k in flips:
                went = bool(o[k])
                users = [e for e, takes in self.takes.items() if name in takes]
                self.events.append(
                    f"side stream {name} out (nothing received for a bound): the estimates of "
                    f"{', '.join(users)} flagged late, the others go on" if went else
                    f"side stream {name} back: {', '.join(users)} no longer flagged for it")
            if len(o):
                self._out[name] = bool(o[-1])

    def new_events(self) -> list[str]:
        """The events added since the previous call (the services log each one once)."""
        new = self.events[self._events_taken:]
        self._events_taken = len(self.events)
        return new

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
