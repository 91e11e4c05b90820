"""SequenceTracker: gaps, duplicates, late arrivals and restarts across the 32-bit wrap."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from loadcomp.protocols.sequence import WRAP, SequenceTracker

starts = st.one_of(st.integers(0, WRAP - 1), st.integers(WRAP - 300, WRAP - 1))


@settings(max_examples=150, deadline=None)
@given(start=starts, n=st.integers(2, 400), data=st.data())
def test_gaps_equal_the_numbers_never_received(start: int, n: int, data: st.DataObject) -> None:
    sent = [(start + i) % WRAP for i in range(n)]
    kept = [s for s in sent if not data.draw(st.booleans(), label=f"drop {s}")] or sent[:1]
    t = SequenceTracker()
    kinds = [t.observe(s) for s in kept]
    first, last = sent.index(kept[0]), sent.index(kept[-1])
    assert t.gaps == (last - first + 1) - len(kept)  # the drops between first and last received
    assert sum(m for _, m in kinds) == t.gaps
    assert t.duplicates == t.reordered == t.restarts == 0
    assert {k for k, _ in kinds} <= {"first", "ok", "gap"}


@settings(max_examples=100, deadline=None)
@given(start=starts, n=st.integers(3, 200), data=st.data())
def test_a_swapped_pair_is_late_not_lost(start: int, n: int, data: st.DataObject) -> None:
    seqs = [(start + i) % WRAP for i in range(n)]
    i = data.draw(st.integers(1, n - 2))
    seqs[i], seqs[i + 1] = seqs[i + 1], seqs[i]
    t = SequenceTracker()
    kinds = [t.observe(s)[0] for s in seqs]
    assert kinds.count("late") == 1 and t.reordered == 1
    assert t.gaps == 0 and t.duplicates == 0


def test_duplicates_are_counted_and_flagged() -> None:
    t = SequenceTracker()
    assert [t.observe(s)[0] for s in (WRAP - 1, WRAP - 1, 0, 0, 1)] == [
        "first", "duplicate", "ok", "duplicate", "ok"]
    assert t.duplicates == 2 and t.gaps == 0


def test_a_gap_across_the_wrap() -> None:
    t = SequenceTracker()
    t.observe(WRAP - 2)
    assert t.observe(3) == ("gap", 4)  # 2^32-1, 0, 1, 2 missing
    assert t.gaps == 4


def test_a_jump_back_is_a_restart_not_a_flood_of_duplicates() -> None:
    t = SequenceTracker()
    for s in range(500, 510):
        t.observe(s)
    assert t.observe(0) == ("restart", 0)  # controller restarted: seqno back to 0
    assert [t.observe(s)[0] for s in (1, 2, 3)] == ["ok", "ok", "ok"]
    assert t.restarts == 1 and t.duplicates == 0 and t.gaps == 0


def test_a_jump_forward_beyond_max_jump_is_a_restart() -> None:
    t = SequenceTracker(max_jump=1000)
    t.observe(10)
    assert t.observe(10 + 1001)[0] == "restart"
    assert t.observe(10 + 1001 + 1000)[0] == "gap"
    assert t.gaps == 999 and t.restarts == 1


def test_expected_first_number_counts_a_missing_head() -> None:
    t = SequenceTracker()
    t.reset(expect_first=1)
    assert t.observe(4) == ("gap", 3)  # records 1..3 of the new stream never came
    t.reset(expect_first=1)
    assert t.observe(1) == ("first", 0)
    assert t.gaps == 3
