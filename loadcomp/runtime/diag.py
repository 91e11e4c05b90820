"""Per-service counters, published as ``<cell>/diag/<service>`` once a second."""

from __future__ import annotations

from dataclasses import dataclass, field

from loadcomp.proto import loadcomp_pb2 as pb


@dataclass(slots=True)
class DiagCounters:
    """Monotonic counters of one service (what it received, published, rejected, ...)."""

    received: int = 0
    published: int = 0
    rejected: int = 0
    malformed: int = 0
    gaps: int = 0
    duplicates: int = 0
    reordered: int = 0
    stale_periods: int = 0
    dropped: int = 0
    state: str = "ok"
    last_error: str = ""
    extra: dict[str, float] = field(default_factory=dict)

    def error(self, text: str) -> None:
        self.last_error = text

    def to_message(self, service: str, seq: int, now_ns: int) -> pb.Diag:
        m = pb.Diag(
            service=service,
            seq=seq,
            source_time_ns=now_ns,
            recv_time_ns=now_ns,
            state=self.state,
            received=self.received,
            published=self.published,
            rejected=self.rejected,
            malformed=self.malformed,
            gaps=self.gaps,
            duplicates=self.duplicates,
            reordered=self.reordered,
            stale_periods=self.stale_periods,
            dropped=self.dropped,
            last_error=self.last_error,
        )
        for k, v in self.extra.items():
            m.extra[k] = float(v)
        return m
