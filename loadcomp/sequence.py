"""Sequence-number bookkeeping for streams whose counters wrap (EGM seqno, RDT rdt_sequence: uint32)."""

from __future__ import annotations

from dataclasses import dataclass

WRAP = 1 << 32
HALF = 1 << 31


@dataclass(slots=True)
class SequenceTracker:
    """Classifies each incoming sequence number against the newest one seen.

    ``delta = (seq - last) mod 2^32``: 1 in order; 0 duplicate; 2 .. 2^31-1 a gap of ``delta - 1``
    missing numbers (counted in ``gaps``, which is therefore the number of samples never received
    unless one turns up late); 2^31 .. 2^32-1 an older number arriving late (``reordered``; it is
    still delivered, and ``gaps`` is reduced by one because the sample was not lost after all).
    """

    last: int | None = None
    gaps: int = 0
    duplicates: int = 0
    reordered: int = 0

    def reset(self) -> None:
        """Start over (a new session of the source): the next number is accepted as is."""
        self.last = None

    def observe(self, seq: int) -> tuple[str, int]:
        """Return ``(kind, missing)`` with kind in ``first|ok|gap|duplicate|late``."""
        if self.last is None:
            self.last = seq
            return "first", 0
        delta = (seq - self.last) % WRAP
        if delta == 1:
            self.last = seq
            return "ok", 0
        if delta == 0:
            self.duplicates += 1
            return "duplicate", 0
        if delta < HALF:
            self.last = seq
            self.gaps += delta - 1
            return "gap", delta - 1
        self.reordered += 1
        self.gaps = max(0, self.gaps - 1)
        return "late", 0
