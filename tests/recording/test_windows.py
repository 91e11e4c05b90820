"""A replay's windows: batches of columns cut by log time exactly as one message at a time."""

from __future__ import annotations

import random

from loadcomp.recording.replay import cut_windows
from loadcomp.recording.stored import RawColumns, Recorded, by_first_appearance, raw_columns

NAMES = ["cell1/ft/wrench", "cell1/robot/pose", "cell1/sim/truth", "cell1/test/state"]


def _one_at_a_time(msgs: list[Recorded], width: int) -> list[list[Recorded]]:
    """The definition: a window per ``width`` ns from the first message, empty ones included."""
    out: list[list[Recorded]] = []
    cur: list[Recorded] = []
    end: int | None = None
    for r in msgs:
        if end is None:
            end = r.log_time + width
        while r.log_time >= end:
            out.append(cur)
            cur = []
            end += width
        cur.append(r)
    if cur:
        out.append(cur)
    return out


def _batches(msgs: list[Recorded], sizes: list[int]) -> list[RawColumns]:
    out, i = [], 0
    for n in sizes:
        part = msgs[i:i + n]
        i += n
        out.append((NAMES, [NAMES.index(r.topic) for r in part], [r.log_time for r in part],
                    [r.data for r in part]))
    return out


def test_cut_windows_gives_the_windows_of_the_definition() -> None:
    rng = random.Random(3)
    for trial in range(60):
        t, msgs = 1_000, []
        for k in range(rng.randrange(0, 300)):
            t += rng.choice((0, 0, 1, 7, 50, 400, 2_500))  # ties, gaps of several windows
            msgs.append(Recorded(rng.choice(NAMES[:3 if trial % 2 else 4]), t, bytes([k % 256])))
        sizes, left = [], len(msgs)
        while left > 0:
            sizes.append(min(left, rng.choice((1, 3, 17, 64, 1000))))
            left -= sizes[-1]
        sizes += [0] * rng.randrange(2)  # an empty batch changes nothing
        width = rng.choice((10, 100, 1_000))
        got = [by_first_appearance(w) for w in cut_windows(_batches(msgs, sizes), width)]
        want = [raw_columns(w) for w in _one_at_a_time(msgs, width)]
        assert got == want, (trial, width)


def test_by_first_appearance_renumbers_like_raw_columns() -> None:
    msgs = [Recorded(NAMES[2], 5, b"a"), Recorded(NAMES[0], 6, b"b"), Recorded(NAMES[2], 7, b"c")]
    cols = (NAMES, [2, 0, 2], [5, 6, 7], [b"a", b"b", b"c"])
    assert by_first_appearance(cols) == raw_columns(msgs) == ([NAMES[2], NAMES[0]], [0, 1, 0],
                                                              [5, 6, 7], [b"a", b"b", b"c"])
