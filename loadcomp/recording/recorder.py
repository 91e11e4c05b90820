"""The recorder's core: every message of the cell → MCAP files, without sockets.

:class:`Recorder` takes (topic, payload) pairs with injected clocks (``wall``, ``mono``), decides
the files (per session or per run), writes them with :class:`~loadcomp.recording.mcapio.
RecordingWriter`, checkpoints every ``flush_s``, latches the state topics into every new file and
reports write errors; ``services/recorder.py`` wires it to Zenoh. See the service's docstring for
the files, the times and the crash behaviour.
"""

from __future__ import annotations

import hashlib
import logging
import re
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

from google.protobuf.message import Message

from loadcomp.proto import loadcomp_pb2 as pb
from loadcomp.recording.mcapio import RecordingWriter, log_time_of
from loadcomp.recording.stored import FREE_AIR_RECORD
from loadcomp.runtime.config import PipelineConfig
from loadcomp.runtime.diag import DiagCounters
from loadcomp.runtime.preflight import calibration_gap, real_devices
from loadcomp.runtime.redaction import recorded_config_json
from loadcomp.runtime.runs import run_id_for
from loadcomp.runtime.service import (
    wall_ns,
)
from loadcomp.runtime.topics import BATCHES, LATCHED, TEST_STATE, message_class, unbatched

log = logging.getLogger("loadcomp")

STOP_DRAIN_S = 3.0  # after SIGTERM, keep writing what is queued for at most this long
DRAIN_BATCH = 256  # messages handled between two bookkeeping passes (tick, diag)
LATCH_QUERY_S = (0.0, 0.3, 1.0, 2.5)  # after start: ask for the latched topics not seen yet, at
# once (a state that changes soon after the start must not open the file) and again (routes to the
# publishers take a few ms to exist after the session opens)


def default_output(cfg: PipelineConfig, now_ns: int) -> Path:
    return cfg.recorder.directory / f"{run_id_for(now_ns, cfg.cell)}.mcap"


def safe_name(text: str) -> str:
    """A file-name-safe form of an identifier that came off the bus."""
    return re.sub(r"[^A-Za-z0-9_.\-]", "_", text).strip("._") or "run"


def run_file_name(run_id: str, start_ns: int) -> str:
    """``<run_id>.mcap``; the UTC start is appended when the identifier does not carry it."""
    stamp = f"{datetime.fromtimestamp(start_ns / 1e9, UTC):%Y%m%dT%H%M%SZ}"
    name = safe_name(run_id)
    return f"{name}.mcap" if stamp in name else f"{name}-{stamp}.mcap"


def calibration_metadata(cfg: PipelineConfig, *, run_uncalibrated: bool = False
                         ) -> dict[str, str]:
    """The ``calibration`` metadata record: whether the compensator was calibrated, the devices
    it ran on for real, and what allowed an uncalibrated real cell to run (``run_uncalibrated``:
    ``loadcomp run --uncalibrated``)."""
    gap = calibration_gap(cfg.compensator)
    allowed = [name for name, on in (("compensator.allow_uncalibrated",
                                      cfg.compensator.allow_uncalibrated),
                                     ("--uncalibrated", run_uncalibrated)) if on]
    out = {"status": "uncalibrated" if gap else "calibrated", "gap": gap or "",
           "real_devices": ",".join(real_devices(cfg)), "allowed_by": ",".join(allowed)}
    f = cfg.compensator.calibration
    if f is not None:  # which calibration file the run used: path, sha256 and content
        out.update(file_record(f))
    return out


def file_record(f: Path) -> dict[str, str]:
    """A metadata record of the file a run used: its path, sha256 and content (what replay
    uses, whatever the disk holds by then), or ``file_error``."""
    path = f if f.is_absolute() else Path.cwd() / f
    try:
        data = path.read_bytes()
    except OSError as e:
        return {"file_error": str(e)}
    return {"file": str(f), "file_sha256": hashlib.sha256(data).hexdigest(),
            "file_content": data.decode("utf-8", "replace")}


def continuation(path: Path, k: int) -> Path:
    """``run.mcap`` → ``run.<k>.mcap`` (k ≥ 1); k = 0 is the path itself."""
    return path if k == 0 else path.with_name(f"{path.stem}.{k}{path.suffix or '.mcap'}")


@dataclass(slots=True)
class Item:
    topic: str
    cls: type[Message]
    payload: bytes
    log_time: int
    publish_time: int


class Target:
    """One logical output (the session file or one run file) and the files it took: the first,
    and a continuation after each failure. An unwritable folder is an error on diag, not a crash.
    """

    def __init__(
        self, path: Path, *, cfg: PipelineConfig, role: str, run_id: str, diag: DiagCounters,
        mono: Callable[[], float], latched: Callable[[], list[Item]] = list,
        on_file: Callable[[Path], None] | None = None, run_uncalibrated: bool = False,
    ) -> None:
        self.path = path
        self.cfg = cfg
        self.role = role
        self.run_id = run_id
        self.diag = diag
        self.mono = mono
        self.latched = latched  # written first into every file this target opens
        self.on_file = on_file
        self.run_uncalibrated = run_uncalibrated
        self.writer: RecordingWriter | None = None
        self.current: Path | None = None
        self.files: list[Path] = []
        self.part = 0
        self.next_retry = 0.0
        self.broken = False
        self.written = 0  # messages in files that were finished or checkpointed
        self.pending = 0  # added since the last checkpoint (lost if the file fails now)
        self.unwritten = 0  # could not be written (no usable file)
        self.lost_on_error = 0  # were in the writer's buffer when its file failed

    # -- files ------------------------------------------------------------------------------------
    def _next_free(self) -> Path:
        while True:
            p = continuation(self.path, self.part)
            self.part += 1
            if not p.exists() or not p.is_file() or p.stat().st_size == 0:
                return p

    def open(self) -> bool:
        """Open the first (or next) file now; False (and an error on diag) if it cannot be."""
        return self.writer is not None or self._open()

    def _open(self) -> bool:
        rec = self.cfg.recorder
        p = self._next_free()
        try:
            p.parent.mkdir(parents=True, exist_ok=True)
            w = RecordingWriter(p, compression=rec.compression, chunk_size=rec.chunk_size)
            w.metadata("pipeline", {
                "config_json": recorded_config_json(self.cfg), "recorder_output": str(p),
            })
            w.metadata("calibration", calibration_metadata(
                self.cfg, run_uncalibrated=self.run_uncalibrated))
            if self.cfg.peaks.free_air_reference is not None:
                w.metadata(FREE_AIR_RECORD, file_record(self.cfg.peaks.free_air_reference))
            w.metadata("recording", {
                "role": self.role, "run_id": self.run_id, "part": str(len(self.files)),
                "previous_file": str(self.files[-1]) if self.files else "",
            })
            latched = self.latched()
            for item in latched:
                w.write_raw(item.topic, item.cls.DESCRIPTOR, item.payload, item.log_time)
            w.checkpoint(fsync=rec.fsync)  # fail now (not later) if the folder or disk is unusable
        except OSError as err:
            self._fail(p, err)
            try:
                if p.is_file():  # it was absent or empty before this attempt: no litter
                    p.unlink()
                if not p.exists() and not p.is_symlink():
                    self.part -= 1  # the name is still free: retry it
            except OSError:
                pass
            return False
        self.writer, self.current = w, p
        self.files.append(p)
        self.written += len(latched)
        if self.on_file is not None:
            self.on_file(p)
        if self.broken:
            log.warning("recording again, to %s", p)
        else:
            log.info("recording %s to %s", self.role if not self.run_id else self.run_id, p)
        self.broken = False
        return True

    def _fail(self, p: Path, err: OSError) -> None:
        text = f"{err.strerror or err}: cannot write {p}"  # the cause first (live view: 40 chars)
        if not self.broken:
            log.error("%s; retrying every %g s, other services unaffected", text,
                      self.cfg.recorder.retry_s)
        self.diag.state = "error"
        self.diag.error(text)
        self.diag.extra["write_errors"] = self.diag.extra.get("write_errors", 0) + 1
        self.broken = True
        self.next_retry = self.mono() + self.cfg.recorder.retry_s
        if self.writer is not None:
            self.writer.abandon()
            self.writer = None

    # -- writing ----------------------------------------------------------------------------------
    def write(self, item: Item) -> bool:
        if self.writer is None:
            if self.broken and self.mono() < self.next_retry:
                self.unwritten += 1
                return False
            if not self._open():
                self.unwritten += 1
                return False
        assert self.writer is not None and self.current is not None
        try:
            self.writer.write_raw(item.topic, item.cls.DESCRIPTOR, item.payload, item.log_time)
        except OSError as err:
            self.lost_on_error += self.pending
            self.pending = 0
            self.unwritten += 1
            self._fail(self.current, err)
            return False
        self.pending += 1
        return True

    def checkpoint(self) -> None:
        if self.writer is None or self.current is None:
            return
        try:
            self.writer.checkpoint(fsync=self.cfg.recorder.fsync)
        except OSError as err:
            self.lost_on_error += self.pending
            self.pending = 0
            self._fail(self.current, err)
            return
        self.written += self.pending
        self.pending = 0

    def finish(self) -> None:
        if self.writer is None or self.current is None:
            return
        try:
            self.writer.finish()
            self.written += self.pending
            log.info("finished %s: %d messages", self.current, self.writer.messages)
        except OSError as err:
            self.lost_on_error += self.pending
            self._fail(self.current, err)
        self.pending = 0
        self.writer = None


class Recorder:
    """Routes messages to the session file and the run files; socket-free (unit-testable).

    ``wall`` gives ``publish_time`` (ns) and ``mono`` (s) paces flushes and retries; both injected.
    """

    def __init__(
        self, cfg: PipelineConfig, session_path: Path, diag: DiagCounters, *,
        wall: Callable[[], int] = wall_ns, mono: Callable[[], float] = time.monotonic,
        on_file: Callable[[Path], None] | None = None, run_uncalibrated: bool = False,
    ) -> None:
        self.cfg = cfg
        self.diag = diag
        self.wall = wall
        self.mono = mono
        self.on_file = on_file
        self.run_uncalibrated = run_uncalibrated
        self.latch_keys = tuple(cfg.key(t) for t in LATCHED)
        self.latch: dict[str, Item] = {}  # the last message of each latched topic
        rec = cfg.recorder
        self.split = rec.split_runs
        self.session: Target | None = None
        if not self.split or rec.idle_files:
            self.session = self._target(session_path, role="session", run_id="")
        self.run_dir = session_path.parent
        self.run: Target | None = None
        self.closed_runs: list[Target] = []
        self.test_state_key = cfg.key(TEST_STATE)
        self.preroll: deque[Item] = deque()
        self.next_flush = mono() + rec.flush_s
        self.not_recorded_idle = 0

    def _target(self, path: Path, *, role: str, run_id: str) -> Target:
        return Target(path, cfg=self.cfg, role=role, run_id=run_id, diag=self.diag, mono=self.mono,
                      latched=self.latched, on_file=self.on_file,
                      run_uncalibrated=self.run_uncalibrated)

    def latched(self) -> list[Item]:
        """The last message of each latched topic, oldest first."""
        return sorted(self.latch.values(), key=lambda i: i.log_time)

    def missing_latched(self) -> list[str]:
        """Latched topics (full keys) with no message yet."""
        return [k for k in self.latch_keys if k not in self.latch]

    @property
    def targets(self) -> list[Target]:
        out = [t for t in (self.session, self.run) if t is not None]
        return out + self.closed_runs

    # -- messages ---------------------------------------------------------------------------------
    def on_message(self, key: str, payload: bytes) -> None:
        cls = message_class(key)
        if cls is None:
            self.diag.rejected += 1
            return
        try:
            msg = cls.FromString(payload)
        except Exception as err:  # noqa: BLE001 - count, never crash
            self.diag.malformed += 1
            self.diag.error(f"{key}: undecodable {cls.DESCRIPTOR.full_name}: {err}")
            return
        if isinstance(msg, BATCHES):  # bus only: recorded as the per-sample messages it carries
            for k, m in unbatched(key, msg):
                self._on_decoded(k, type(m), m.SerializeToString(), m)
            return
        self._on_decoded(key, cls, payload, msg)

    def _on_decoded(self, key: str, cls: type[Message], payload: bytes, msg: Message) -> None:
        latched = key in self.latch_keys
        if latched and key in self.latch and self.latch[key].payload == payload:
            # the same message live and as the answer to our query: record it once
            self.diag.duplicates += 1
            return
        now = self.wall()
        item = Item(key, cls, payload, log_time_of(msg, now), now)
        self.diag.received += 1
        if self.split and key == self.test_state_key:
            assert isinstance(msg, pb.TestState)
            self._on_test_state(item, msg)
        else:
            self._route(item)
        if latched:  # after routing: a file this message opens starts with the previous one
            self.latch[key] = item

    def _route(self, item: Item) -> None:
        if self.split:
            self.preroll.append(item)
            horizon = item.log_time - int(self.cfg.recorder.preroll_s * 1e9)
            while self.preroll and self.preroll[0].log_time < horizon:
                self.preroll.popleft()
        target = self.run if self.run is not None else self.session
        if target is None:
            self.not_recorded_idle += 1
            return
        target.write(item)

    def _on_test_state(self, item: Item, msg: pb.TestState) -> None:
        if self.session is not None:
            self.session.write(item)
        if msg.running and (self.run is None or msg.run_id != self.run.run_id):
            self._end_run()
            path = self.run_dir / run_file_name(msg.run_id or self.cfg.cell, item.log_time)
            self.run = self._target(path, role="run", run_id=msg.run_id)
            horizon = item.log_time - int(self.cfg.recorder.preroll_s * 1e9)
            for old in self.preroll:  # latched topics: their last message opens the file
                if old.log_time >= horizon and old.topic not in self.latch_keys:
                    self.run.write(old)
            self.run.write(item)
        elif self.run is not None:
            self.run.write(item)
            if not msg.running and msg.reachable:  # an unreachable controller does not end a run
                self._end_run()

    def _end_run(self) -> None:
        if self.run is not None:
            self.run.finish()
            self.closed_runs.append(self.run)
            self.run = None

    # -- time -------------------------------------------------------------------------------------
    def tick(self) -> None:
        """Checkpoint (close the chunk, fsync) every ``flush_s``; refresh the counters."""
        if self.mono() >= self.next_flush:
            for t in (self.session, self.run):
                if t is not None:
                    t.checkpoint()
            self.next_flush = self.mono() + self.cfg.recorder.flush_s
        live = [t for t in (self.session, self.run) if t is not None]
        if live and not any(t.broken for t in live) and self.diag.state == "error":
            self.diag.state = "ok"  # last_error stays: it says what happened
        ts = self.targets
        self.diag.extra["unwritten"] = sum(t.unwritten for t in ts)
        self.diag.extra["lost_on_error"] = sum(t.lost_on_error for t in ts)
        self.diag.extra["files"] = sum(len(t.files) for t in ts)
        self.diag.extra["runs"] = len(self.closed_runs) + (self.run is not None)
        self.diag.extra["run_active"] = float(self.run is not None)
        if self.split:
            self.diag.extra["not_recorded_idle"] = self.not_recorded_idle

    def unwritten(self) -> int:
        return sum(t.unwritten + t.lost_on_error for t in self.targets)

    def close(self) -> None:
        self._end_run()
        if self.session is not None:
            self.session.finish()
        self.tick()
