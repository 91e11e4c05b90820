"""Is a sample that parsed the cell's data? The ingest's plausibility checks (pure, no clock read).

A datagram can be well-formed and still not be the robot's or the box's: random bytes that happen
to parse, a stale copy re-sent, a forged sequence number, a flipped bit in a number. Each sample is
judged against what the cell can do and against the stream's own recent history; an implausible
one is counted by reason and dropped: never published, and it never moves the stream's state.

Reasons, counted in ``diag.extra['implausible_<reason>']`` (total in ``extra['implausible']``):

- ``size``: an EGM datagram larger than ``max_datagram_bytes`` (not parsed: bounded work);
- ``count``: an RDT datagram whose record count is not the streaming mode's (real-time: 1,
  buffered: ``comrdtbsiz``; not unpacked: bounded work);
- ``value``: a number that is not finite;
- ``range``: an EGM position outside the workspace box; an RDT force or torque beyond
  ``rating_factor`` × the transducer's rating (netftapi2.xml ``cfgmr``; else ``max_force_n`` /
  ``max_torque_nm``);
- ``sequence``: a sequence number that does not continue the stream: behind the newest one and not
  one of a recent gap, more than ``max_jump`` ahead, or the first record of an RDT session that is
  not among its first ``first_window`` numbers (a session starts at 1);
- ``clock``: the source clock disagrees with the sequence number (EGM header ``tm`` must advance
  ``cycle_ms`` per seqno, RDT ``ft_sequence`` 7000/comrdtrate per record, within the tolerances),
  or the sample claims to be newer than the host clock allows: more than ``max_ahead`` beyond the
  time elapsed (kernel arrival times) since the newest accepted sample (real samples, even in a
  burst after a stalled sender, each step one period from the one before); the first record of a
  new RDT session must carry the box's clock where the last session left it plus the time elapsed
  (``ft_sequence`` runs on across sessions) within 0.5 s (a backlog the box sends after a stall,
  an anchor that was itself late);
- ``step``: an EGM position change beyond the TCP speed or acceleration limit for the cycles
  elapsed.

Exact copies of the newest accepted sample are ``duplicates`` (not a reason: the stream's own
counter). The stream's state — the :class:`SequenceTracker` and the *anchor*, the newest accepted
sample — moves only on accepted samples, so no bogus datagram resets it, opens a gap, or makes a
real sample look like a duplicate. The anchor outlives a silence: a stream that resumes (a stalled
sender, a restarted simulator on its timeline, records lost) continues it, sequence number and
clock advanced alike. Only after ``forget_after`` of silence — a controller or box that rebooted,
whose numbers start over — is it dropped, and the next sample that passes the stateless checks
anchors the stream again (a forged one could, then: the real samples would fail the checks, the
stream fall silent again and re-anchor ``forget_after`` later).

What this cannot tell: EGM and RDT carry no authentication. A sender who reproduces the stream —
the next sequence number, a consistent clock, a plausible value — and beats the real sample to the
ingest is indistinguishable from it; the point-to-point cell network and the RDT ingest's connected
socket (only the box's address and port get through) are what keep such senders out.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from loadcomp.protocols.sequence import WRAP, SequenceTracker
from loadcomp.runtime.config import EgmLimits
from loadcomp.runtime.diag import DiagCounters

SIZE, COUNT, VALUE, RANGE, SEQUENCE, CLOCK, STEP = (
    "size", "count", "value", "range", "sequence", "clock", "step")
REASONS = (SIZE, COUNT, VALUE, RANGE, SEQUENCE, CLOCK, STEP)
DUPLICATE = "duplicate"
"""Verdict of :meth:`SequenceGate.judge` for a copy of the newest accepted sample (not a reason)."""


def init_counters(diag: DiagCounters) -> None:
    """Put every implausibility counter in ``diag.extra`` at 0 (so each is always published)."""
    diag.extra.setdefault("implausible", 0)
    for r in REASONS:
        diag.extra.setdefault(f"implausible_{r}", 0)


def count_implausible(diag: DiagCounters, reason: str, text: str) -> None:
    """Count one implausible sample (or datagram, for ``size``/``count``) and say why."""
    diag.extra["implausible"] += 1
    diag.extra[f"implausible_{reason}"] += 1
    diag.error(f"implausible ({reason}): {text}")


@dataclass(frozen=True, slots=True)
class ClockRule:
    """How a stream's source clock advances with its sequence number.

    ``ticks_per_seq``: clock ticks per sequence number (EGM: ``cycle_ms`` of the ms clock ``tm``;
    RDT: 7000/comrdtrate ticks of the 7 kHz ``ft_sequence``). ``tick_ns``: ns per tick.
    A step of ``d`` sequence numbers must move the clock by ``d·ticks_per_seq`` within
    ``abs_tol_ticks + rel_tol·|d·ticks_per_seq|``, and may claim at most ``max_ahead_ns`` more
    time than the host saw pass (``elapsed_ns``, arrival to arrival). ``clock_wrap``: the clock's
    modulus. ``continuity_ns``: see :meth:`continuous`.
    """

    ticks_per_seq: float
    tick_ns: float
    rel_tol: float
    abs_tol_ticks: float
    max_ahead_ns: int
    clock_wrap: int = WRAP
    continuity_ns: int = 500_000_000

    def plausible(self, delta_seq: int, clock_delta: int | None, elapsed_ns: int) -> bool:
        """``clock_delta``: signed clock ticks since the anchor (None: the source sent no clock)."""
        expect = delta_seq * self.ticks_per_seq
        if clock_delta is None:
            clock_delta = round(expect)
        elif abs(clock_delta - expect) > self.abs_tol_ticks + self.rel_tol * abs(expect):
            return False
        return clock_delta * self.tick_ns - elapsed_ns <= self.max_ahead_ns

    def continuous(self, clock_delta: int, elapsed_ns: int) -> bool:
        """Did the source clock advance by the host time elapsed, within ``continuity_ns`` (a
        backlog after a stall, an anchor that was late itself) plus ``rel_tol`` of it? For a new
        session of a source whose clock runs on: a stale copy is further behind."""
        return abs(clock_delta * self.tick_ns - elapsed_ns) <= (
            self.continuity_ns + self.rel_tol * elapsed_ns)

    def signed_delta(self, clock: int, anchor_clock: int) -> int:
        """``clock - anchor_clock`` across the wrap, in ``[-wrap/2, wrap/2)``."""
        d = (clock - anchor_clock) % self.clock_wrap
        return d - self.clock_wrap if d >= self.clock_wrap // 2 else d


@dataclass(slots=True)
class Anchor:
    """The newest accepted sample: sequence number, source clock (None: none sent), host arrival."""

    seq: int
    clock: int | None
    mono_ns: int


class SequenceGate:
    """Judges each sample's (sequence number, source clock, arrival) against the anchor.

    ``tracker`` does the counting (gaps, late arrivals, restarts) of accepted samples only.
    After :meth:`expect_session` (RDT: we sent a start command) a new session may begin: a sample
    that does not continue the anchor is its first if its number lies within ``first_window`` of
    the session's first number and its clock has run on from the anchor's (the previous
    session's newest) by the host time elapsed; the old session may still go on meanwhile.
    """

    def __init__(self, tracker: SequenceTracker, rule: ClockRule, *,
                 first_window: int = 1024) -> None:
        self.tracker = tracker
        self.rule = rule
        self.first_window = first_window
        self.anchor: Anchor | None = None
        self.session_first: int | None = None
        self._new: int | None = None

    def unanchor(self) -> None:
        """Forget the anchor (after a long silence): the next plausible sample anchors the
        stream."""
        self.anchor = None

    def expect_session(self, first: int) -> None:
        """A new session of the source may start, numbered from ``first``."""
        self.session_first = first

    def judge(self, seq: int, clock: int | None, mono_ns: int) -> tuple[str | None, int]:
        """``(verdict, delta)``: verdict None (plausible), :data:`DUPLICATE`, :data:`SEQUENCE` or
        :data:`CLOCK`; ``delta`` the signed step in sequence numbers from the anchor (0: none)."""
        a, first = self.anchor, self.session_first
        self._new = None
        verdict, delta = self._continues(a, seq, clock, mono_ns) if a is not None else (None, 0)
        if first is None or (a is not None and verdict in (None, DUPLICATE)):
            return verdict, delta
        if (seq - first) % WRAP >= self.first_window:
            return verdict or SEQUENCE, 0
        if a is not None and clock is not None and a.clock is not None and not (
                self.rule.continuous(self.rule.signed_delta(clock, a.clock), mono_ns - a.mono_ns)):
            return CLOCK, 0
        self._new = seq % WRAP
        return None, 0

    def _continues(self, a: Anchor, seq: int, clock: int | None,
                   mono_ns: int) -> tuple[str | None, int]:
        t = self.tracker
        d = (seq - a.seq) % WRAP
        if d == 0:
            return DUPLICATE, 0
        if d <= t.max_jump:
            delta = d
        elif d >= WRAP - t.reorder_window and t.is_missing(seq):
            delta = d - WRAP  # a number of a recent gap, arriving late
        else:
            return SEQUENCE, 0
        cd = None if clock is None or a.clock is None else self.rule.signed_delta(clock, a.clock)
        if not self.rule.plausible(delta, cd, mono_ns - a.mono_ns):
            return CLOCK, delta
        return None, delta

    def accept(self, seq: int, clock: int | None, mono_ns: int) -> tuple[str, int]:
        """Take the sample just judged plausible: the tracker's ``(kind, missing)``; the anchor
        moves to it unless it is a late arrival (or, unanchored, a copy of the tracker's newest).
        The first sample of a new session starts the tracker afresh."""
        if self._new is not None and self._new == seq % WRAP:
            self.tracker.reset(expect_first=self.session_first)
            self.session_first = None
        self._new = None
        kind, missing = self.tracker.observe(seq)
        if kind not in ("late", "duplicate"):
            self.anchor = Anchor(seq % WRAP, clock, mono_ns)
        return kind, missing


class MotionCheck:
    """EGM feedback positions against an IRB 6620's workspace and TCP speed/acceleration.

    Positions in mm (robot base frame), time from sequence steps × ``cycle_ms``. Over ``dt`` the
    TCP moves at most ``v·dt`` and departs from the straight-line prediction (the anchor's position
    plus its mean velocity since the sample before, ``dt_prev`` earlier) by at most
    ``a·dt·(dt + dt_prev)/2``; both with ``step_margin_mm`` of noise allowance.
    """

    def __init__(self, limits: EgmLimits) -> None:
        self.lo = limits.workspace_min_mm
        self.hi = limits.workspace_max_mm
        self.v = limits.max_speed_mm_s
        self.a = limits.max_accel_mm_s2
        self.margin = limits.step_margin_mm
        self.cycle_s = limits.cycle_ms / 1000.0
        self._p: tuple[float, float, float] | None = None
        self._vel: tuple[float, float, float] | None = None
        self._dt_prev = 0.0

    def forget(self) -> None:
        self._p = self._vel = None

    def in_workspace(self, p: tuple[float, float, float]) -> bool:
        lo, hi = self.lo, self.hi
        return lo[0] <= p[0] <= hi[0] and lo[1] <= p[1] <= hi[1] and lo[2] <= p[2] <= hi[2]

    def plausible_step(self, delta_seq: int, p: tuple[float, float, float]) -> bool:
        """Is ``p``, ``delta_seq`` cycles after the anchor (negative: a late one), reachable?"""
        if self._p is None or delta_seq == 0:
            return True
        dt = abs(delta_seq) * self.cycle_s
        q = self._p
        dx, dy, dz = p[0] - q[0], p[1] - q[1], p[2] - q[2]
        reach = self.v * dt + self.margin
        if dx * dx + dy * dy + dz * dz > reach * reach:
            return False
        if delta_seq < 0 or self._vel is None:
            return True
        vx, vy, vz = self._vel
        ex, ey, ez = dx - vx * dt, dy - vy * dt, dz - vz * dt
        dev = 0.5 * self.a * dt * (dt + self._dt_prev) + 2.0 * self.margin
        return ex * ex + ey * ey + ez * ez <= dev * dev

    def accepted(self, delta_seq: int, p: tuple[float, float, float]) -> None:
        """The sample was published: it becomes the reference (late ones do not)."""
        if delta_seq < 0:
            return
        if self._p is not None and delta_seq > 0:
            dt = delta_seq * self.cycle_s
            q = self._p
            self._vel = ((p[0] - q[0]) / dt, (p[1] - q[1]) / dt, (p[2] - q[2]) / dt)
            self._dt_prev = dt
        else:
            self._vel = None
        self._p = p


def finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


def within(counts: Sequence[int], limits: Sequence[float]) -> bool:
    """Every ``|counts[i]| <= limits[i]``."""
    for c, lim in zip(counts, limits, strict=True):
        if c > lim or -c > lim:
            return False
    return True
