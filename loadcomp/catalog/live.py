"""``loadcomp run`` fills the catalog by itself.

The launcher hands every ``TestState`` it sees to :meth:`LiveCatalog.on_test_state`;
:class:`RunEnds` says when a run ended (``running`` fell while the controller was reachable, or
a new run id replaced it). Then:

- ``recorder.split_runs: true``: the recorder finishes ``<run_id>.mcap`` on that same TestState,
  so a worker thread waits (up to ``wait_s``) for a finished file in the recordings folder whose
  ``recording`` metadata names that run, and adds it: the run is in the catalog seconds after it
  ended, while the session goes on.
- one file per session (the default): the file is finished when the recorder stops, so
  :meth:`LiveCatalog.finish` adds it (and its continuations ``<stem>.<k>.mcap``) once the
  launcher has stopped every service. A file the recorder could not finish is catalogued with
  what ``recover`` said.

The worker runs in the launcher's process, off the data path; the services never wait for it.
"""

from __future__ import annotations

import queue
import re
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from loadcomp.catalog.db import CatalogError, catalog_url
from loadcomp.catalog.extract import is_finished
from loadcomp.catalog.repository import AddResult, Catalog
from loadcomp.proto import loadcomp_pb2 as pb
from loadcomp.runtime.config import PipelineConfig


class RunEnds:
    """Run ends in a TestState stream (pure: feed states, get the ended run's id)."""

    def __init__(self) -> None:
        self.current: str | None = None
        self.seen: list[str] = []

    def update(self, s: pb.TestState) -> str | None:
        if not s.reachable:
            return None
        if s.running:
            if self.current is None or (s.run_id and s.run_id != self.current):
                ended, self.current = self.current, s.run_id
                if s.run_id not in self.seen:
                    self.seen.append(s.run_id)
                return ended
            return None
        ended, self.current = self.current, None
        return ended


def run_files(directory: Path, run_id: str, since_ns: int) -> list[Path]:
    """Finished recordings in ``directory`` (modified since ``since_ns``) of run ``run_id``."""
    from loadcomp.recording.stored import read_metadata

    out = []
    for p in sorted(directory.glob("*.mcap")):
        try:
            if p.name.endswith(".recovered.mcap") or p.stat().st_mtime_ns < since_ns:
                continue
        except OSError:
            continue
        if not is_finished(p):
            continue
        rec = read_metadata(p).get("recording", {})
        if rec.get("role") == "run" and rec.get("run_id") == run_id:
            out.append(p)
    return out


def session_files(output: Path, since_ns: int) -> list[Path]:
    """The session file and the continuations a restarted recorder wrote (``<stem>.<k>.mcap``)."""
    pat = re.compile(rf"^{re.escape(output.stem)}\.\d+{re.escape(output.suffix or '.mcap')}$")
    out = [output] if output.exists() else []
    if output.parent.is_dir():
        for p in sorted(output.parent.iterdir()):
            try:
                if pat.match(p.name) and p.stat().st_mtime_ns >= since_ns:
                    out.append(p)
            except OSError:
                continue
    return out


@dataclass
class LiveCatalog:
    """Adds the recordings of one ``loadcomp run`` session as its runs end (module docstring)."""

    cfg: PipelineConfig
    output: Path
    catalog: str | None = None  # URL or SQLite path; default from the pipeline
    wait_s: float = 10.0
    poll_s: float = 0.5
    started_ns: int = field(default_factory=lambda: time.time_ns() - 1_000_000_000)
    added: list[AddResult] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.ends = RunEnds()
        self._queue: queue.Queue[str | None] = queue.Queue()
        self._thread: threading.Thread | None = None
        self._cat: Catalog | None = None
        self._lock = threading.Lock()
        self._done: set[Path] = set()

    # -- called by the launcher (its main loop) ---------------------------------------------------
    def on_test_state(self, s: pb.TestState) -> None:
        ended = self.ends.update(s)
        if ended is not None and self.cfg.recorder.split_runs:
            if self._thread is None:
                self._thread = threading.Thread(target=self._work, name="catalog", daemon=True)
                self._thread.start()
            self._queue.put(ended)

    # -- the worker -------------------------------------------------------------------------------
    def _open(self) -> Catalog:
        if self._cat is None:
            self._cat = Catalog.open(catalog_url(self.cfg, self.catalog))
        return self._cat

    def _add(self, path: Path) -> None:
        with self._lock:
            if path in self._done:
                return
            self._done.add(path)
        try:
            self.added.append(self._open().add_file(path, live=True))
        except (CatalogError, OSError) as err:
            self.errors.append(f"{path}: {err}")
        except Exception as err:  # noqa: BLE001 - a database error must not end the run
            self.errors.append(f"{path}: {type(err).__name__}: {err}")

    def _work(self) -> None:
        while (run_id := self._queue.get()) is not None:
            deadline = time.monotonic() + self.wait_s
            while True:
                found = run_files(self.output.parent, run_id, self.started_ns)
                if found or time.monotonic() > deadline:
                    break
                time.sleep(self.poll_s)
            for p in found:
                self._add(p)

    # -- after the launcher stopped every service -------------------------------------------------
    def finish(self) -> list[AddResult]:
        """Add what is left (the session file, run files not added yet); returns every add."""
        if self._thread is not None:
            self._queue.put(None)
            self._thread.join(self.wait_s + 30.0)
        for p in session_files(self.output, self.started_ns):
            self._add(p)
        if self.cfg.recorder.split_runs:
            for run_id in self.ends.seen:
                for p in run_files(self.output.parent, run_id, self.started_ns):
                    self._add(p)
        if self._cat is not None:
            self._cat.close()
        return self.added


__all__ = ["LiveCatalog", "RunEnds", "run_files", "session_files"]
