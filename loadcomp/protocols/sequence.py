"""Sequence-number bookkeeping for streams whose counters wrap (EGM seqno, RDT rdt_sequence).

Each arriving uint32 ``seq`` is compared with the newest one seen, ``last``, modulo 2^32:
``delta = (seq - last) mod 2^32``.

- ``delta == 1``: in order.
- ``delta == 0``: duplicate (dropped by the ingest, counted).
- ``2 <= delta <= max_jump``: ``delta - 1`` numbers are missing (a gap, counted in ``gaps``:
  the number of samples never received, unless one of them turns up late).
- a step backwards onto a number of a recent gap (at most ``reorder_window`` back): that sample
  arriving late (``reordered``; still delivered; ``gaps`` drops by one, it was not lost).
- anything else (any other step backwards, or a jump forward beyond ``max_jump``): the source
  started a new session (controller or box restart, EGM seqno back to 0); counted in
  ``restarts``, delivered, and taken as the new reference. ``max_jump`` defaults to 2^20 numbers
  (70 min of EGM at 250 Hz, 17 min of RDT at 1 kHz): a longer silence is a new session, not a
  gap. A stale copy of an old datagram would also land here (and cost one false gap afterwards):
  on a point-to-point cell network copies arrive back to back (``delta == 0``), so losing no
  data wins.

Everything is integer arithmetic on the numbers themselves: no clock.
"""

from __future__ import annotations

from dataclasses import dataclass, field

WRAP = 1 << 32
HALF = 1 << 31


@dataclass(slots=True)
class SequenceTracker:
    """Classifies each incoming uint32 sequence number; see the module docstring for the rules.

    ``reorder_window``: how far back (in numbers) a late arrival may be before it counts as a new
    session. ``max_jump``: the largest forward jump taken as a gap.
    """

    reorder_window: int = 1024
    max_jump: int = 1 << 20
    last: int | None = None
    gaps: int = 0
    duplicates: int = 0
    reordered: int = 0
    restarts: int = 0
    _missing: set[int] = field(default_factory=set)
    _expect_first: int | None = None

    def reset(self, expect_first: int | None = None) -> None:
        """Start over (a new session of the source).

        ``expect_first``: the number the new session must start with (RDT: 1 after each start
        command), so numbers skipped at its very beginning count as a gap too; None: accept the
        next number as is.
        """
        self.last = None
        self._missing.clear()
        self._expect_first = expect_first

    @property
    def expect_first(self) -> int | None:
        """The number a new session must start with (None: any), until its first number."""
        return self._expect_first

    def is_missing(self, seq: int) -> bool:
        """True if ``seq`` is a number of a recent gap (it may still arrive late)."""
        return seq % WRAP in self._missing

    def observe(self, seq: int) -> tuple[str, int]:
        """Return ``(kind, missing)``, kind in ``first|ok|gap|duplicate|late|restart``.

        ``missing`` is the number of sequence numbers skipped right before ``seq`` (gap only).
        """
        seq %= WRAP
        if self.last is None:
            self.last = seq
            expect, self._expect_first = self._expect_first, None
            if expect is not None:
                delta = (seq - expect) % WRAP
                if 0 < delta <= min(self.max_jump, self.reorder_window * 64):
                    self._note_missing(expect, delta)
                    return "gap", delta
            return "first", 0
        delta = (seq - self.last) % WRAP
        if delta == 1:
            self.last = seq
            return "ok", 0
        if delta == 0:
            self.duplicates += 1
            return "duplicate", 0
        if delta <= self.max_jump:
            self._note_missing((self.last + 1) % WRAP, delta - 1)
            self.last = seq
            return "gap", delta - 1
        if delta >= WRAP - self.reorder_window and seq in self._missing:
            self._missing.discard(seq)
            self.reordered += 1
            self.gaps -= 1
            return "late", 0
        self.restarts += 1
        self.last = seq
        self._missing.clear()
        return "restart", 0

    def _note_missing(self, start: int, count: int) -> None:
        """Remember the numbers of a gap (only the last ``reorder_window`` can still arrive)."""
        self.gaps += count
        keep = min(count, self.reorder_window)
        first = (start + count - keep) % WRAP
        self._missing.update((first + i) % WRAP for i in range(keep))
        if len(self._missing) > 4 * self.reorder_window:  # forget numbers too old to come back
            newest = (start + count - 1) % WRAP
            self._missing = {
                s for s in self._missing if (newest - s) % WRAP < self.reorder_window
            }
