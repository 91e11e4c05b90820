"""rws_supervisor's logic: one request per tick, refresh on a flag change, TestState changes."""

from __future__ import annotations

import pytest

from loadcomp.protocols.rws_client import RwsError
from loadcomp.protocols.supervision import ITEMS, Backoff, Poller, TestSnapshot, TestTracker


class FakeController:
    def __init__(self) -> None:
        self.values = {"running": "FALSE", "depth": "50", "rate": "100", "count": "60",
                       "step": "0", "exec": "running", "ctrl": "motoron"}
        self.reads: list[str] = []

    def read(self, item: str) -> str:
        self.reads.append(item)
        return self.values[item]


def test_steady_state_is_one_request_per_tick_and_every_item_is_refreshed() -> None:
    ctl = FakeController()
    p = Poller(ctl.read, refresh_every=4)
    p.poll()
    assert ctl.reads == ["running", *ITEMS]  # the first tick reads everything
    ctl.reads.clear()
    for _ in range(4 * len(ITEMS)):
        p.poll()
    assert len(ctl.reads) == 4 * len(ITEMS)  # one request per tick
    assert ctl.reads.count("running") == 3 * len(ITEMS)
    assert sorted(r for r in ctl.reads if r != "running") == sorted(ITEMS)


def test_a_flag_change_refreshes_all_parameters_at_once() -> None:
    ctl = FakeController()
    p = Poller(ctl.read, refresh_every=4)
    p.poll()
    ctl.values.update(running="TRUE", depth="80", step="2")
    ctl.reads.clear()
    snap = p.poll()  # tick 2: a flag tick
    assert ctl.reads == ["running", *ITEMS]
    assert (snap.running, snap.depth_mm, snap.step) == (True, 80.0, 2)


def test_a_bad_literal_keeps_the_last_good_value() -> None:
    ctl = FakeController()
    p = Poller(ctl.read, refresh_every=2)
    p.poll()
    ctl.values["depth"] = "not a number"
    with pytest.raises(RwsError):
        for _ in range(2 * len(ITEMS)):
            p.poll()
    assert p.snapshot.depth_mm == 50.0


def test_tracker_publishes_changes_only_with_a_run_id() -> None:
    t = TestTracker("cell1")
    idle = TestSnapshot(running=False, depth_mm=50)
    first = t.update(1_000_000_000, idle)
    assert first is not None and not first.running and first.reachable and first.run_id == ""
    assert t.update(2_000_000_000, idle) is None
    run = t.update(1_797_200_000_000_000_000, TestSnapshot(running=True, depth_mm=50))
    assert run is not None and run.run_id == "cell1-20261213T221320Z"
    lost = t.update(1_797_200_001_000_000_000, None)
    assert lost is not None and not lost.reachable and lost.running and lost.run_id == run.run_id
    assert t.update(1_797_200_002_000_000_000, None) is None
    end = t.update(1_797_200_003_000_000_000, TestSnapshot(running=False, depth_mm=50))
    assert end is not None and end.reachable and end.run_id == run.run_id


def test_backoff_doubles_to_the_cap() -> None:
    b = Backoff(base_s=0.1, cap_s=1.0)
    assert [b.next_delay() for _ in range(6)] == [0.1, 0.2, 0.4, 0.8, 1.0, 1.0]
    b.reset()
    assert b.next_delay() == 0.1


def test_a_new_step_refreshes_its_parameters_at_once() -> None:
    ctl = FakeController()
    p = Poller(ctl.read, refresh_every=2)
    p.poll()
    ctl.values.update(step="1", depth="70", rate="110", count="30")
    ctl.reads.clear()
    while "step" not in ctl.reads:
        snap = p.poll()
    assert ctl.reads[ctl.reads.index("step"):] == ["step", "depth", "rate", "count"]
    assert (snap.step, snap.depth_mm, snap.rate_cpm, snap.count) == (1, 70.0, 110.0, 30)
