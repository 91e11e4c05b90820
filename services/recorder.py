"""recorder: every ``<cell>/**`` message → MCAP (protobuf, complete schemas embedded, chunked,
compressed, indexed, with a summary).

Files
  - ``recorder.split_runs: false`` (default): one file per recorder session, ``--output FILE``
    (what ``loadcomp run`` passes) or ``<recorder.directory>/<cell>-<UTC start>.mcap``.
  - ``recorder.split_runs: true``: one file per test run, ``<run_id>.mcap`` beside the session
    file (``run_id`` comes from ``<cell>/test/state`` when ``running`` rises and carries the run's
    UTC start, e.g. ``cell1-20261213T184512Z``). A run file starts with the last ``preroll_s`` of
    data (the compensator's tare window) and ends with the TestState where ``running`` falls.
    What happens between runs goes to the session file when ``idle_files: true`` (every
    TestState goes there too) and is not recorded otherwise.
  - An existing non-empty file is never overwritten: a restarted recorder (or a retry after a
    write error) continues in ``<stem>.1.mcap``, ``<stem>.2.mcap``, …; ``--manifest FILE`` (what
    ``loadcomp run`` passes) gets one line per file opened, so the launcher can name them all.
  - Every file is self-contained: it starts with the pipeline (secrets redacted), the calibration
    status, and the last message of each latched topic (:data:`loadcomp.runtime.topics.LATCHED`:
    the test state, the simulators' epoch) at its original times. A restarted recorder asks their
    publishers for them (:func:`loadcomp.runtime.service.request_latest`).

Times: ``log_time`` = ``publish_time`` = the message's own ``recv_time_ns`` (``foxglove.Log``: its
timestamp); see :mod:`loadcomp.recording.mcapio`.

Crash safety: every ``flush_s`` the open chunk is closed, written and fsynced, so SIGKILL or power
loss loses at most the last ``flush_s`` (``loadcomp recover`` rewrites the rest into a valid
file); SIGTERM/SIGINT finish every file (summary, indexes).

Never slows the live path: Zenoh callbacks only enqueue into a bounded queue (``queue_max``); what
does not fit is dropped and counted. A write error (disk full, unwritable folder) marks the file
broken, sets ``diag.state = "error"`` and ``diag.last_error``, counts what could not be written,
and retries a new file every ``retry_s``; the recorder itself keeps running.
"""

from __future__ import annotations

import argparse
import logging
import sys
import time
from collections import deque
from collections.abc import Callable
from pathlib import Path

from loadcomp.recording.recorder import (
    DRAIN_BATCH,
    LATCH_QUERY_S,
    STOP_DRAIN_S,
    Recorder,
    default_output,
)
from loadcomp.runtime.preflight import calibration_gap, real_devices
from loadcomp.runtime.service import (
    Service,
    request_latest,
    run_service,
    service_argparser,
    wall_ns,
)

log = logging.getLogger("loadcomp")


def _manifest_writer(path: str | None) -> Callable[[Path], None] | None:
    """``--manifest FILE``: append each file opened, one per line (flushed at once)."""
    if not path:
        return None

    def add(p: Path) -> None:
        try:
            with open(path, "a") as f:
                f.write(f"{p}\n")
        except OSError as err:
            log.warning("cannot append to the file list %s: %s", path, err.strerror or err)

    return add


def body(svc: Service) -> None:
    cfg = svc.cfg
    out = Path(svc.args.output) if svc.args.output else default_output(cfg, wall_ns())
    rec = Recorder(cfg, out, svc.diag, on_file=_manifest_writer(svc.args.manifest),
                   run_uncalibrated=svc.args.uncalibrated)
    inbox = svc.inbox(["**"], maxsize=cfg.recorder.queue_max)
    answers: deque[tuple[str, bytes]] = deque()  # latched topics, from their publishers
    if rec.session is not None:
        rec.session.open()  # an unusable folder shows on diag at once; the service still comes up
    svc.ready()
    if rec.session is None:
        where = "no session file (recorder.idle_files: false)"
    else:  # the file it really writes: a continuation after a restart, or none yet
        where = f"session file {rec.session.current or f'{out} (not writable yet)'}"
    log.info("recorder up: %s%s", where,
             f", one file per run in {rec.run_dir}" if rec.split else "")
    gap = calibration_gap(cfg.compensator)
    if gap and real_devices(cfg):
        log.warning("recording an UNCALIBRATED compensator on a real cell: %s", gap)
    t0 = time.monotonic()
    queries = list(LATCH_QUERY_S)
    stop_deadline: float | None = None
    try:
        while True:
            if queries and time.monotonic() - t0 >= queries[0]:
                queries.pop(0)
                for key in rec.missing_latched():
                    request_latest(svc.session, key, lambda k, b: answers.append((k, b)))
            while answers:
                rec.on_message(*answers.popleft())
            r = inbox.get(timeout=0.1)
            n = 0
            while r is not None:  # what queued meanwhile, then the bookkeeping once
                rec.on_message(r.key, r.payload)
                n += 1
                r = inbox.get_nowait() if n < DRAIN_BATCH else None
            if svc.stopping:
                if stop_deadline is None:
                    stop_deadline = time.monotonic() + STOP_DRAIN_S
                if n == 0 or time.monotonic() > stop_deadline:
                    break
            rec.tick()
            svc.diag.extra["queue"] = inbox.qsize()
            svc.diag.extra["queue_dropped"] = inbox.dropped
            svc.diag.dropped = inbox.dropped + rec.unwritten()
            svc.publish_diag()
    finally:
        inbox.close()
        left = inbox.qsize()  # still queued after STOP_DRAIN_S: not written, counted
        if left:
            log.warning("stopping with %d messages still queued; they are not recorded", left)
        rec.close()
        svc.diag.extra["unwritten_at_stop"] = left
        svc.diag.dropped = inbox.dropped + rec.unwritten() + left


def parser() -> argparse.ArgumentParser:
    p = service_argparser("recorder")
    p.add_argument(
        "--output", default=None,
        help="session MCAP file (default: under recorder.directory); with recorder.split_runs the "
        "run files go beside it",
    )
    p.add_argument("--manifest", default=None,
                   help="append the path of every file opened to this text file")
    p.add_argument("--uncalibrated", action="store_true",
                   help="the run was allowed uncalibrated (`loadcomp run --uncalibrated`): "
                   "said in each file's calibration metadata")
    return p


def main(argv: list[str] | None = None) -> int:
    return run_service("recorder", body, argv, parser())


if __name__ == "__main__":
    sys.exit(main())
