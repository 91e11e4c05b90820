"""Socket-free logic of rws_supervisor: RAPID literals → TestState, change detection, backoff."""

from __future__ import annotations

from dataclasses import dataclass, field
from datetime import UTC, datetime

from loadcomp.proto import loadcomp_pb2 as pb
from loadcomp.rws_client import parse_rapid_bool, parse_rapid_num


def run_id_for(start_ns: int, cell: str) -> str:
    """Identifier of a test run, e.g. ``cell1-20261213T184512Z`` (UTC start time)."""
    return f"{cell}-{datetime.fromtimestamp(start_ns / 1e9, UTC):%Y%m%dT%H%M%SZ}"


@dataclass
class TestTracker:
    """Builds TestState messages; ``update`` returns one only when something changed."""

    cell: str
    seq: int = 0
    run_id: str = ""
    _last: tuple[object, ...] | None = None

    def update(
        self,
        now_ns: int,
        literals: dict[str, str] | None,
        exec_state: str = "",
        ctrl_state: str = "",
    ) -> pb.TestState | None:
        """``literals`` keys: running, depth, rate, count, step (None: controller unreachable)."""
        self.seq += 1
        if literals is None:
            key: tuple[object, ...] = ("unreachable",)
            msg = pb.TestState(reachable=False, run_id=self.run_id)
        else:
            running = parse_rapid_bool(literals["running"])
            was_running = self._last is not None and len(self._last) > 1 and bool(self._last[0])
            if running and not was_running:
                self.run_id = run_id_for(now_ns, self.cell)
            msg = pb.TestState(
                running=running,
                depth_mm=parse_rapid_num(literals["depth"]),
                rate_cpm=parse_rapid_num(literals["rate"]),
                count=int(parse_rapid_num(literals["count"])),
                step=int(parse_rapid_num(literals["step"])),
                run_id=self.run_id,
                exec_state=exec_state,
                ctrl_state=ctrl_state,
                reachable=True,
            )
            key = (running, msg.depth_mm, msg.rate_cpm, msg.count, msg.step, exec_state, ctrl_state)
        if key == self._last:
            return None
        self._last = key
        msg.seq = self.seq
        msg.source_time_ns = msg.recv_time_ns = now_ns
        return msg


@dataclass
class Backoff:
    """Exponential backoff with a cap, in seconds."""

    base_s: float = 0.1
    cap_s: float = 5.0
    failures: int = field(default=0)

    def next_delay(self) -> float:
        self.failures += 1
        return min(self.cap_s, self.base_s * 2 ** (self.failures - 1))

    def reset(self) -> None:
        self.failures = 0
