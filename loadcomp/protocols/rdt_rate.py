"""The Net F/T stream's own record rate, from its two counters (no host clock).

``rdt_sequence`` counts records, ``ft_sequence`` the box's internal 7 kHz clock, so over a run of
records one sequence number apart the rate is ``records / ft ticks × 7000`` Hz — what the box
really streams, whatever its page (``comrdtrate``) says. A run ends (and the rate is updated) after
:attr:`RateProbe.run` records (64: short enough to complete between the restarts of a stream that
is being refused) or one second of box time; a gap, a step back or a foreign record
breaks it (the next one starts over), so lost or forged records never bias the figure.
"""

from __future__ import annotations

from loadcomp.protocols.rdt import FT_CLOCK_HZ
from loadcomp.protocols.sequence import WRAP


class RateProbe:
    """Measures the RDT record rate from (rdt_sequence, ft_sequence) pairs in arrival order.

    ``rate_hz``: the last completed run's rate (0.0: none yet); ``runs``: runs completed.
    """

    def __init__(self, run: int = 64) -> None:
        self.run = run
        self.rate_hz = 0.0
        self.runs = 0
        self._last: tuple[int, int] | None = None
        self._n = 0
        self._ticks = 0
        self._run_ticks = 0

    def reset(self) -> None:
        """A new session (start command): the next record starts a run; ``rate_hz`` is kept."""
        self._last = None
        self._n = self._ticks = 0

    def add(self, rdt_sequence: int, ft_sequence: int) -> None:
        last, self._last = self._last, (rdt_sequence, ft_sequence)
        if last is None:
            return
        dseq = (rdt_sequence - last[0]) % WRAP
        dft = (ft_sequence - last[1]) % WRAP
        if dseq != 1 or not 0 < dft <= FT_CLOCK_HZ:
            self._n = self._ticks = 0
            return
        self._n += 1
        self._ticks += dft
        if self._n >= self.run or self._ticks >= FT_CLOCK_HZ:
            self.rate_hz = self._n * FT_CLOCK_HZ / self._ticks
            self._run_ticks = self._ticks
            self.runs += 1
            self._n = self._ticks = 0

    def mismatch(self, rate_hz: float, tolerance: float) -> bool:
        """The measured rate differs from ``rate_hz`` by more than ``tolerance`` (a fraction) and
        the run's resolution (one ft tick)."""
        if self.rate_hz <= 0:
            return False
        return abs(self.rate_hz - rate_hz) > (tolerance + 1 / self._run_ticks) * rate_hz
