"""Side inputs of the estimators: streams besides the pose that some estimators also take.

An estimator declares the streams it needs in ``side_inputs`` (e.g. ``("force",)``); before it
takes the pose at τ it observes every sample of those streams with τ_prev < t ≤ τ, in time order
(:meth:`~loadcomp.processing.estimators.base.Estimator.observe`; nothing before the first
pose). The streams, all on the common timeline (integer ns):

- ``force``: the calibrated, de-filtered load-cell force F_cal, N, compression positive, *not*
  tared (free air at rest: −m·g) — the estimation node's own force front;
- ``accel``: the tool accelerometer's specific force along the tool axis, mm/s², up positive
  (free air at rest: +g), fed by whoever ingests the accelerometer (:meth:`SideFeed.add`).

The causal estimators are fed in groups, by the non-force streams they take (the EGM-only ones
in one group, the accelerometer's in another): each group as far as its own streams allow, so
a stream that is late holds back only the estimators that take it.

Determinism as for the force the compliance needs: a group's pose waits until each side stream
the group takes has a sample at or after τ, or has been received past the pose's deadline
(receive time r + ``bound`` B); a pose decided without its side samples is flagged late for that
group. So what an estimator sees depends on timestamps only, not on how the streams were cut
or interleaved.

A stream that is *out* holds no pose back: a non-force stream is out for the pose received at r
when it received nothing in (r − 2B, r − B] — silent for a whole bound, judged on what is
surely here when the pose is (what the node holds was received by r − B, the bound's own
premise) — and the poses began before r − 2B (the first 2B of poses wait as before: a stream
that starts with the poses is not out at its start). Its estimators' estimates for that pose are
flagged late. So an accelerometer that never comes, or stops, costs the estimators that do not
take it nothing, and those that do wait only through the outage's first 2B.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from loadcomp.processing.arrays import Columns
from loadcomp.processing.estimation import EstimatorBank
from loadcomp.processing.estimators.base import Estimator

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
        """Forget (once there are many) the receive times at or before ``recv_ns`` but the last:
        pass the oldest pose still to decide's r − 2B, and :meth:`out` needs none of them."""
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


class SideGroup:
    """The causal estimators that take the same non-force side streams: fed together, pose by
    pose, each group as far as its own streams allow (``taken``: poses given so far)."""

    def __init__(self, bank: EstimatorBank, names: list[str], streams: tuple[str, ...]) -> None:
        self.names = tuple(names)
        self.streams = streams
        self.ests = [bank.estimators[n] for n in names]
        self.takes_force = any("force" in e.side_inputs for e in self.ests)
        self.takers = {s: [e for e in self.ests if s in e.side_inputs]
                       for s in (*streams, "force")}
        self.force_given_t = NEVER
        self.taken = 0

    @property
    def plain(self) -> bool:
        """No side input at all: each pose is one update of each estimator."""
        return not self.streams and not self.takes_force

    def update(self, t_ns: int, z_mm: float) -> list[tuple[str, float, float, float]]:
        return [(n, *e.update(t_ns, z_mm)) for n, e in zip(self.names, self.ests, strict=True)]


class SideFeed:
    """The side streams a bank's estimators need, fed to them pose by pose (module docstring).

    The causal estimators are grouped by the non-force streams they take (:class:`SideGroup`;
    the EGM-only ones first): a group waits for its own streams only. The ``force`` stream's
    samples live in the estimation node's force buffer; a group keeps only how far it gave
    them out (``force_given_t``); the feed keeps the other streams themselves.
    """

    def __init__(self, bank: EstimatorBank) -> None:
        names = bank.side_inputs
        unknown = sorted(set(names) - set(SIDE_STREAMS))
        if unknown:
            raise ValueError(f"unknown side input(s) {unknown}; known: {list(SIDE_STREAMS)}")
        self.streams = {n: SideStream() for n in names if n != "force"}
        by: dict[tuple[str, ...], list[str]] = {}
        for n, e in bank.estimators.items():
            if e.causal:
                by.setdefault(tuple(sorted(set(e.side_inputs) - {"force"})), []).append(n)
        self.groups = [SideGroup(bank, by[k], k) for k in sorted(by, key=lambda k: (len(k), k))]
        self.events: list[str] = []
        self._events_taken = 0
        self._out = dict.fromkeys(self.streams, False)

    @property
    def needs_force(self) -> bool:
        return any(g.takes_force for g in self.groups)

    @property
    def force_given_t(self) -> int:
        """How far every group that takes the force has been given it (NEVER: not started)."""
        return min((g.force_given_t for g in self.groups if g.takes_force), default=NEVER)

    def add(self, name: str, t: IntArray, recv: IntArray, v: FloatArray) -> None:
        """Samples of side stream ``name`` (ignored when no estimator needs it)."""
        s = self.streams.get(name)
        if s is not None and len(t):
            s.add(t, recv, v)

    def known(self, tau: IntArray, recv: IntArray, bound_ns: int, first_ns: int
              ) -> tuple[dict[str, BoolArray], dict[str, BoolArray]]:
        """Per non-force stream and pose (τ, receive time): whether it has its samples up to τ,
        and whether it is out (module docstring; ``first_ns``: the first pose's receive
        time)."""
        have = {n: s.known(tau, recv + bound_ns) for n, s in self.streams.items()}
        out = {n: s.out(recv, bound_ns, first_ns) for n, s in self.streams.items()}
        return have, out

    def forget_before(self, recv_ns: int) -> None:
        for s in self.streams.values():
            s.forget_before(recv_ns)

    def note_out(self, name: str, out: BoolArray) -> None:
        """The decided poses' out flags of stream ``name``, in order: an event each time it
        goes out or comes back."""
        if not len(out):
            return
        flips = np.flatnonzero(np.diff(np.concatenate(([self._out[name]], out)).astype(int)))
        users = [n for g in self.groups if name in g.streams for n in g.names] if len(flips) else []
        for k in flips:
            self.events.append(
                f"side stream {name} out (nothing received for a bound): the estimates of "
                f"{', '.join(users)} flagged late, the others go on" if out[k] else
                f"side stream {name} back: {', '.join(users)} no longer flagged for it")
        self._out[name] = bool(out[-1])

    def new_events(self) -> list[str]:
        """The events added since the previous call (the services log each one once)."""
        new = self.events[self._events_taken:]
        self._events_taken = len(self.events)
        return new

    def feed(self, g: SideGroup, tau: IntArray, z: FloatArray, wt: IntArray, wf: FloatArray
             ) -> list[list[tuple[str, float, float, float]]]:
        """Run group ``g`` over poses (τ, z): before each pose its side samples (forces from the
        node's buffer ``wt``/``wf``); per pose its estimators' outputs. The first pose gets
        none: the side streams start with the pose stream."""
        if g.plain:
            return [g.update(ti, zi) for ti, zi in zip(tau.tolist(), z.tolist(), strict=True)]
        if len(tau) and g.force_given_t == NEVER:
            g.force_given_t = int(tau[0])
            for name in g.streams:
                self.streams[name].given_t = int(tau[0])
        srcs: list[tuple[list[Estimator], list[int], list[float], IntArray]] = []
        if g.takes_force:
            a = int(np.searchsorted(wt, g.force_given_t, side="right"))
            srcs.append((g.takers["force"], wt[a:].tolist(), wf[a:].tolist(),
                         np.searchsorted(wt[a:], tau, side="right")))
        for name in g.streams:
            s = self.streams[name]
            a = s.first_new()
            t = s.buf.col("t")[a:]
            srcs.append((g.takers[name], t.tolist(), s.buf.col("v")[a:].tolist(),
                         np.searchsorted(t, tau, side="right")))
        names = ["force", *g.streams] if g.takes_force else list(g.streams)
        starts = [0] * len(srcs)
        out = []
        for i, (ti, zi) in enumerate(zip(tau.tolist(), z.tolist(), strict=True)):
            for j, (takers, ts, vs, ends) in enumerate(srcs):
                e = int(ends[i])
                stream = names[j]
                for k in range(starts[j], e):
                    for est in takers:
                        est.observe(stream, ts[k], vs[k])
                starts[j] = e
            out.append(g.update(ti, zi))
        if len(tau):
            last = int(tau[-1])
            g.force_given_t = max(g.force_given_t, last)
            for name in g.streams:
                st = self.streams[name]
                st.given_t = max(st.given_t, last)
                st.buf.drop_front(st.first_new())
        return out


__all__ = ["SIDE_STREAMS", "SideFeed", "SideGroup", "SideStream"]
