"""``loadcomp replay``: a recording's raw streams → the node the live services run → a new MCAP.

The raw channels are read in log-time order (ties in file order) with ``mcap``, cut into windows
of log time (:func:`loadcomp.processing.offline.window_ns`) and fed to
:class:`~loadcomp.processing.node.ProcessingNode`; every raw channel is copied (same payload bytes
and log times) and each estimator's ``estimate/``, ``force/`` and ``peak/`` channels are added,
window by window in log-time order (:class:`~loadcomp.recording.writing.SessionWriter`), with
a ``replay`` metadata record (source, estimators, settings). No network, no wall clock: two
replays of a file write identical message data, and they equal what the live services published
from the same inputs.
"""

from __future__ import annotations

import json
from bisect import bisect_left
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from loadcomp.processing.estimation import EstimatorConfig
from loadcomp.processing.node import ProcessingNode
from loadcomp.processing.offline import run_windows, window_ns
from loadcomp.processing.settings import NodeSettings
from loadcomp.proto import loadcomp_pb2 as pb
from loadcomp.recording.mcapio import RecordingWriter
from loadcomp.recording.reading import (
    input_window,
    is_derived,
    settings_from_metadata,
    with_estimators,
)
from loadcomp.recording.stored import (
    PREFETCH_MIN_BYTES,
    RawColumns,
    by_first_appearance,
    iter_columns,
    iter_columns_prefetched,
    read_metadata,
    topics_of,
)
from loadcomp.recording.writing import SessionWriter, WriterProcess
from loadcomp.runtime.topics import POSE, relative


@dataclass
class ReplayResult:
    """What a replay did (for the CLI and the bench)."""

    source: str
    output: str
    estimators: list[str]
    samples: dict[str, int]
    duration_s: float
    late_forces: int
    peaks: dict[str, list[pb.Peak]] = field(default_factory=dict)
    stages_s: dict[str, float] = field(default_factory=dict)


PARALLEL_MIN_BYTES = PREFETCH_MIN_BYTES
"""Files this large (bytes) are read in a second process
(:func:`~loadcomp.recording.stored.iter_columns_prefetched`) and the replay written in a third
(:class:`~loadcomp.recording.writing.WriterProcess`) unless told otherwise. Measured on this
2-core machine, 4 estimators, in-process, reading alone in a second process: a 12.7 MB recording
(38 s of cell) replays in 1.91–1.98 s instead of 2.37–2.42 s, a 5 MB one in 1.09 s instead of
1.19–1.23 s; a 2.5 MB one gains nothing (0.62–0.68 against 0.63–0.66 s): the reading process's
start-up and first batch cost ≈ 0.08 s."""


ENCODE_THERE_MIN_BYTES = 64 << 20
"""Files this large (bytes, ≈ 5 min of cell) have the node's outputs encoded in the writing
process (:class:`~loadcomp.recording.writing.SessionWriter`'s ``encode_there``). Measured on this
2-core machine, 4 estimators, same-run pairs: a 121 MB recording (600 s of cell) replays in
29.2 s instead of 35.0 s; a 12.7 MB one (38 s) loses 0.16 s at the median of 6 (2.52 against
2.36 s): the writing process's first window waits for its imports and the last for its
encoding."""


def _windows(path: str | Path, width: int, prefetch: bool = False) -> Iterator[RawColumns]:
    """The file's raw messages (derived channels left out) in windows of log time
    (``prefetch``: read in a second process)."""
    raw = [t for t in topics_of(path) if not is_derived(t)]
    read = iter_columns_prefetched if prefetch else iter_columns
    return (by_first_appearance(w) for w in cut_windows(read(path, raw), width))


def cut_windows(batches: Iterable[RawColumns], width: int) -> Iterator[RawColumns]:
    """Batches of messages in log-time order (the same topics in each) cut into windows of
    ``width`` ns, the first starting at the first message; a window without messages between
    two others is given too, empty."""
    names: list[str] = []
    ids: list[int] = []
    times: list[int] = []
    data: list[bytes] = []
    end: int | None = None
    for names, b_ids, b_times, b_data in batches:
        if not b_times:
            continue
        if end is None:
            end = b_times[0] + width
        lo, n = 0, len(b_times)
        while True:
            hi = bisect_left(b_times, end, lo)  # [lo, hi): before the window's end
            ids += b_ids[lo:hi]
            times += b_times[lo:hi]
            data += b_data[lo:hi]
            if hi == n:
                break
            yield names, ids, times, data
            ids, times, data = [], [], []
            end += width
            while b_times[hi] >= end:
                yield names, [], [], []
                end += width
            lo = hi
    if times:
        yield names, ids, times, data


def cell_of(topics: Iterable[str]) -> str:
    """The cell prefix of a recording's topics (``cell1``)."""
    for t in topics:
        if relative(t) == POSE:
            return t.split("/", 1)[0]
    return next(iter(topics), "cell1/x").split("/", 1)[0]


def replay(source: str | Path, output: str | Path, *,
           estimators: Sequence[EstimatorConfig] | None = None,
           settings: NodeSettings | None = None, compression: str = "zstd",
           progress: Callable[[float], None] | None = None, parallel: bool | None = None
           ) -> ReplayResult:
    """Replay ``source`` into ``output`` (module docstring).

    ``estimators``: the estimators to run (default: those of the recording's configuration; one
    without a delay, or an ``arm`` without its mode, takes the run's calibration file's);
    ``settings``: a NodeSettings to use instead of the recording's; ``parallel``: read the
    file in a second process and write the new one in a third (the same bytes; worth their
    start-up from a few MB; None: when the file has :data:`PARALLEL_MIN_BYTES` or more).
    """
    if parallel is None:
        parallel = Path(source).stat().st_size >= PARALLEL_MIN_BYTES
    meta = read_metadata(source)
    st = settings if settings is not None else settings_from_metadata(meta)
    if estimators is not None:
        st = with_estimators(st, estimators, meta)
    topics = topics_of(source)
    node = ProcessingNode(st)
    counts = {"poses": 0, "wrenches": 0}
    span: list[int] = []  # first and last wrench receive time
    with (WriterProcess(output, compression=compression) if parallel
          else RecordingWriter(output, compression=compression)) as w:
        doc = {"source": str(source), "estimators": [e.describe() for e in st.estimators],
               "settings": st.describe()}
        for name, data in sorted(meta.items()):
            if name not in ("replay", "node"):
                w.metadata(name, data)
        w.metadata("replay", {"json": json.dumps(doc, sort_keys=True)})
        w.metadata("node", {"json": json.dumps(st.describe(), sort_keys=True)})
        sw = SessionWriter(w, cell_of(topics), encode_there=parallel and Path(
            source).stat().st_size >= ENCODE_THERE_MIN_BYTES)
        raw_windows: list[RawColumns] = []

        def inputs() -> Iterator[Any]:
            for win in _windows(source, window_ns(st), parallel):
                raw_windows.append(win)
                iw = input_window(win)
                if iw.pose is not None:
                    counts["poses"] += len(iw.pose)
                if iw.wrench is not None:
                    counts["wrenches"] += len(iw.wrench)
                    r = iw.wrench.recv_time_ns
                    span[:] = [int(r[0]) if not span else span[0], int(r[-1])]
                yield iw

        for outs in run_windows(node, inputs()):
            sw.write_columns(raw_windows.pop() if raw_windows else ([], [], [], []), outs)
            if progress is not None:
                progress(0.0)
    dur = (span[1] - span[0]) / 1e9 if span else 0.0
    late = sum(m.late for m in node.comp.matchers.values())
    return ReplayResult(str(source), str(output), [e.label for e in st.estimators], counts, dur,
                        late, sw.peaks)


__all__ = ["ReplayResult", "cell_of", "replay"]
