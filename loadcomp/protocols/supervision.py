"""Socket-free logic of rws_supervisor: what to read when, RAPID literals → TestState, backoff.

Request budget (the controller's session pool and CPU are shared with the cell's HMI): every poll
tick (``poll_hz``, default 20 Hz) issues exactly **one** RWS request on the one session:

- the running flag, on every tick except every ``refresh_every``-th (default 4);
- on that tick instead, the next of the other six items round-robin (depth, rate, count, step,
  RAPID execution state, controller state): each is at most 6·refresh_every ticks old (1.2 s);
- when the flag changes (test start/stop) and after every (re)connection: all six at once, right
  away, so the published state carries fresh parameters (6 extra requests per change); when the
  step number changes, depth, rate and count at once (3 extra requests per procedure step).

So the steady request rate is ``poll_hz`` requests/s (20/s at the default; the flag is sampled
at ¾ of that, 15 Hz, i.e. at most 100 ms between reads). Set ``poll_hz: 10`` to halve it.
No clock is read here; callers pass times in (ns).
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any, ClassVar

from loadcomp.proto import loadcomp_pb2 as pb
from loadcomp.protocols.rws_client import (
    RwsError,
    parse_rapid_bool,
    parse_rapid_int,
    parse_rapid_num,
)
from loadcomp.runtime.runs import run_id_for

ITEMS = ("depth", "rate", "count", "step", "exec", "ctrl")
"""What is refreshed round-robin besides the running flag."""
_STATE_WORD = re.compile(r"^[a-z][a-z0-9_\-]{0,39}$")


def parse_state_word(text: str) -> str:
    """An RWS state keyword (``running``, ``motoron``, ...), checked; RwsError otherwise."""
    word = text.strip().lower() if isinstance(text, str) else ""
    if not _STATE_WORD.match(word):
        raise RwsError(f"not an RWS state keyword: {text!r:.60}")
    return word


@dataclass(frozen=True)
class TestSnapshot:
    """The last good value of every polled item (units: mm, compressions/min)."""

    __test__: ClassVar[bool] = False  # not a pytest class

    running: bool = False
    depth_mm: float = 0.0
    rate_cpm: float = 0.0
    count: int = 0
    step: int = 0
    exec_state: str = ""
    ctrl_state: str = ""


_PARSERS: dict[str, tuple[str, Callable[[str], object]]] = {
    "running": ("running", parse_rapid_bool),
    "depth": ("depth_mm", parse_rapid_num),
    "rate": ("rate_cpm", parse_rapid_num),
    "count": ("count", parse_rapid_int),
    "step": ("step", parse_rapid_int),
    "exec": ("exec_state", parse_state_word),
    "ctrl": ("ctrl_state", parse_state_word),
}


@dataclass
class Poller:
    """Decides what each tick reads (see the module docstring) and keeps the last good values.

    ``read(item)`` fetches one item's literal text (item in ``running`` + :data:`ITEMS`) and may
    raise :class:`RwsError`; a literal that does not parse raises RwsError too and leaves the last
    good value in place (the caller counts it as malformed).
    """

    read: Callable[[str], str]
    refresh_every: int = 4
    snapshot: TestSnapshot = field(default_factory=TestSnapshot)
    complete: bool = False
    tick: int = 0
    _next_item: int = 0
    requests: int = 0

    def invalidate(self) -> None:
        """After an error or a reconnection: read everything on the next tick."""
        self.complete = False

    def _fetch(self, item: str) -> None:
        name, parse = _PARSERS[item]
        self.requests += 1
        value = parse(self.read(item))
        changes: dict[str, Any] = {name: value}
        self.snapshot = replace(self.snapshot, **changes)

    def _fetch_all(self) -> None:
        for item in ("running", *ITEMS):
            self._fetch(item)
        self.complete = True

    def poll(self) -> TestSnapshot:
        """One tick; returns the snapshot after it (RwsError propagates)."""
        self.tick += 1
        if not self.complete:
            self._fetch_all()
            return self.snapshot
        if self.refresh_every > 0 and self.tick % self.refresh_every == 0:
            item, step = ITEMS[self._next_item], self.snapshot.step
            self._next_item = (self._next_item + 1) % len(ITEMS)
            self._fetch(item)
            if item == "step" and self.snapshot.step != step:  # a new procedure step
                for other in ("depth", "rate", "count"):
                    self._fetch(other)
            return self.snapshot
        was = self.snapshot.running
        self._fetch("running")
        if self.snapshot.running != was:
            for item in ITEMS:
                self._fetch(item)
        return self.snapshot


@dataclass
class TestTracker:
    """Builds TestState messages; ``update`` returns one only when something changed.

    ``run_id`` is set when the running flag rises (``<cell>-<UTC start>``) and kept after the end.
    """

    __test__: ClassVar[bool] = False  # not a pytest class

    cell: str
    seq: int = 0
    run_id: str = ""
    last: TestSnapshot | None = None
    _key: tuple[object, ...] | None = None

    def update(self, now_ns: int, snap: TestSnapshot | None) -> pb.TestState | None:
        """``snap`` None: the controller is unreachable (the last values are repeated)."""
        self.seq += 1
        reachable = snap is not None
        if snap is not None:
            if snap.running and not (self.last is not None and self.last.running):
                self.run_id = run_id_for(now_ns, self.cell)
            self.last = snap
        shown = self.last if self.last is not None else TestSnapshot()
        key = (reachable, shown)
        if key == self._key:
            return None
        self._key = key
        return pb.TestState(
            seq=self.seq,
            source_time_ns=now_ns,
            recv_time_ns=now_ns,
            running=shown.running,
            depth_mm=shown.depth_mm,
            rate_cpm=shown.rate_cpm,
            count=shown.count,
            step=shown.step,
            run_id=self.run_id,
            exec_state=shown.exec_state,
            ctrl_state=shown.ctrl_state,
            reachable=reachable,
        )


@dataclass
class Backoff:
    """Exponential backoff with a cap, in seconds: base, 2·base, 4·base, ... ≤ cap."""

    base_s: float = 0.1
    cap_s: float = 5.0
    failures: int = field(default=0)

    def next_delay(self) -> float:
        self.failures += 1
        return min(self.cap_s, self.base_s * 2 ** min(self.failures - 1, 60))

    def reset(self) -> None:
        self.failures = 0
