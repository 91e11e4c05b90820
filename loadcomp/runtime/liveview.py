"""The live view of ``loadcomp run``: one row per service from its diag, fitted to the terminal.

- Counters are compact (``12.7k``, ``3.6M``) and the columns fit the console width: the service
  name is never cut, the last error takes what is left (one line, cut with "…"), and when even
  that does not fit, the least useful columns are dropped (received first, then restarts, …).
- "last error" is an error of the run: one the service still has (its state is not ``ok``), or
  one that appeared after every service was up. A connection attempt that failed while the
  pipeline was starting (the RWS server or the Net F/T box not up yet) and then succeeded is not
  shown; it stays in the service's log and its recorded diag.
"""

from __future__ import annotations

from dataclasses import dataclass

from rich import box
from rich.table import Table

from loadcomp.proto import loadcomp_pb2 as pb

STARTUP_GRACE_NS = 1_500_000_000
"""An error first seen this soon after the pipeline came up happened while it was starting (a
service publishes its counters once a second, so its diag can tell an older error that late)."""
ERROR_MIN_WIDTH = 12  # "last error" narrower than this: drop another column instead
DROP_ORDER = ("recv", "rst", "msg/s", "pub", "gaps", "drops")  # first dropped first


def compact(n: float) -> str:
    """A counter in at most 5 characters: 9999, 12.7k, 127k, 3.6M, 1.2G."""
    n = int(n)
    if n < 10_000:
        return str(n)
    for unit, scale in (("k", 1e3), ("M", 1e6), ("G", 1e9)):
        v = n / scale
        if v < 100:
            return f"{v:.1f}{unit}"
        if v < 1000 or unit == "G":
            return f"{v:.0f}{unit}"
    return str(n)  # unreachable


@dataclass
class ServiceView:
    """What the live view knows about one service, from its diag messages."""

    last: pb.Diag | None = None
    prev_published: int = 0
    prev_t: int = 0
    rate: float = 0.0
    error: str = ""  # the last_error text last seen
    error_seen_ns: int = 0  # when that text first showed (the launcher's monotonic clock, ns)

    def update(self, d: pb.Diag, now_ns: int) -> None:
        """Take a new diag message, received at ``now_ns`` (monotonic ns)."""
        if self.last is not None and d.source_time_ns > self.prev_t:
            dt = (d.source_time_ns - self.prev_t) / 1e9
            self.rate = (d.published - self.prev_published) / dt if dt > 0 else 0.0
        self.prev_published, self.prev_t = d.published, d.source_time_ns
        if d.last_error != self.error:
            self.error, self.error_seen_ns = d.last_error, now_ns
        self.last = d

    def shown_error(self, up_ns: int | None) -> str:
        """The error to show, given when the pipeline came up (``None``: still starting)."""
        d = self.last
        if d is None or not self.error:
            return ""
        if d.state != "ok":
            return self.error
        if up_ns is None or self.error_seen_ns <= up_ns + STARTUP_GRACE_NS:
            return ""  # a start-up attempt that resolved
        return self.error


@dataclass(frozen=True)
class Row:
    """One service's row, as text."""

    service: str
    state: str
    cells: dict[str, str]  # column → text, for the optional columns
    error: str


COLUMNS = ("msg/s", "recv", "pub", "bad", "gaps", "drops", "rst")


def row_for(name: str, state: str, v: ServiceView, restarts: int, up_ns: int | None) -> Row:
    d = v.last
    cells = {
        "msg/s": f"{v.rate:.0f}",
        "recv": compact(d.received if d else 0),
        "pub": compact(d.published if d else 0),
        "bad": compact((d.malformed + d.rejected) if d else 0),
        "gaps": compact(d.gaps if d else 0),
        "drops": compact(d.dropped if d else 0),
        "rst": str(restarts),
    }
    return Row(name, state, cells, v.shown_error(up_ns))


def fit_columns(rows: list[Row], width: int) -> list[str]:
    """The optional columns that fit ``width`` beside the service, the state and at least
    :data:`ERROR_MIN_WIDTH` of last error, dropped in :data:`DROP_ORDER`."""
    cols = list(COLUMNS)
    drop = [c for c in DROP_ORDER if c in cols]
    while cols and _used(rows, cols) + ERROR_MIN_WIDTH > width:
        cols.remove(drop.pop(0) if drop else cols[-1])
    return cols


def render(rows: list[Row], width: int, title: str, caption: str | None) -> Table:
    """The table of ``rows`` for a console ``width`` characters wide."""
    cols = fit_columns(rows, width)
    t = Table(title=title, caption=caption, box=box.SIMPLE_HEAD, padding=(0, 0),
              pad_edge=False, collapse_padding=True, show_edge=False, expand=False,
              title_justify="left", caption_justify="left")
    t.add_column("service", no_wrap=True)
    t.add_column("state", no_wrap=True)
    for c in cols:
        t.add_column(c, justify="right", no_wrap=True)
    t.add_column("last error", no_wrap=True, overflow="ellipsis",
                 max_width=max(ERROR_MIN_WIDTH, width - _used(rows, cols)))
    for r in rows:
        t.add_row(r.service, r.state, *(r.cells[c] for c in cols), r.error)
    return t


def _used(rows: list[Row], cols: list[str]) -> int:
    """Characters taken by every column but the last error, with the one-space separators."""
    name = max([len("service")] + [len(r.service) for r in rows])
    state = max([len("state")] + [len(r.state) for r in rows])
    nums = sum(max([len(c)] + [len(r.cells[c]) for r in rows]) for c in cols)
    return name + state + nums + len(cols) + 2
