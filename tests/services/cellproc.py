"""Run services as real OS processes on 127.0.0.1 and watch what they publish.

``Cell(tmp, **overrides)`` writes a loopback pipeline with free ports (``tests.helpers``), starts a
router process, and opens the test's own Zenoh client session. ``start(name, ...)`` runs
``python -m services.<name> --config FILE`` and waits for its liveliness token
``<cell>/alive/<name>``; ``kill``/``stop`` end it (SIGKILL / SIGTERM) and wait for the token to go.
``watch(topic...)`` collects every message of those key expressions, decoded, with the test's
monotonic arrival time. Logs go to ``tmp/logs/<name>.<n>.log``.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml
import zenoh

from loadcomp.runtime.bus import open_session
from loadcomp.runtime.config import load_config
from loadcomp.runtime.topics import batch_topic, message_class, relative, unbatched
from tests.helpers import ROOT, write_pipeline


@dataclass(frozen=True)
class Seen:
    """One message the test received: arrival (test monotonic ns), key, decoded message."""

    t_ns: int
    key: str
    msg: Any


class Watch:
    """Every message on some key expressions, in arrival order (thread-safe list)."""

    def __init__(self, session: zenoh.Session, keys: list[str]) -> None:
        self._lock = threading.Lock()
        self._items: list[Seen] = []
        self.errors = 0
        cell = keys[0].split("/", 1)[0] if keys else ""
        batches = [f"{cell}/{b}" for k in keys if (b := batch_topic(relative(k))) is not None]
        self._subs = [session.declare_subscriber(k, self._on) for k in [*keys, *batches]]

    def _on(self, sample: zenoh.Sample) -> None:
        try:
            key = str(sample.key_expr)
            cls = message_class(key)
            msg = cls.FromString(sample.payload.to_bytes()) if cls is not None else None
            seen = unbatched(key, msg) if msg is not None else [(key, msg)]
            with self._lock:  # a bus-only batch is seen as its per-sample messages
                self._items.extend(Seen(time.monotonic_ns(), k, m) for k, m in seen)
        except Exception:  # noqa: BLE001 - counted, asserted on by tests
            self.errors += 1

    def items(self, key: str | None = None) -> list[Seen]:
        with self._lock:
            return [s for s in self._items if key is None or s.key == key]

    def msgs(self, key: str) -> list[Any]:
        return [s.msg for s in self.items(key)]

    def last(self, key: str) -> Any:
        items = self.items(key)
        return items[-1].msg if items else None

    def wait_for(self, key: str, pred: Any = None, timeout: float = 10.0, *,
                 new: bool = False) -> Any:
        """The first message on ``key`` for which ``pred(msg)`` holds (``new``: only messages
        arriving after this call)."""
        t0 = time.monotonic_ns()
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            for s in self.items(key):
                if (not new or s.t_ns >= t0) and (pred is None or pred(s.msg)):
                    return s.msg
            time.sleep(0.02)
        raise AssertionError(f"nothing on {key} matched within {timeout} s; last: {self.last(key)}")

    def close(self) -> None:
        for s in self._subs:
            s.undeclare()
        self._subs = []


class Cell:
    """A set of service processes of one pipeline file, plus the test's Zenoh session."""

    def __init__(self, tmp: Path, **overrides: Any) -> None:
        self.tmp = tmp
        self.path = write_pipeline(tmp, **overrides)
        self.dict: dict[str, Any] = yaml.safe_load(self.path.read_text())
        self.cfg = load_config(self.path)
        self.logs = tmp / "logs"
        self.logs.mkdir(exist_ok=True)
        self.procs: dict[str, subprocess.Popen[bytes]] = {}
        self._runs: dict[str, int] = {}
        self._alive: set[str] = set()
        self._alive_lock = threading.Lock()
        self._spawn("router", [])
        self.session = self._open_session()
        self._liveliness = self.session.liveliness().declare_subscriber(
            self.cfg.key("alive", "*"), self._on_alive, history=True
        )
        self._watches: list[Watch] = []
        self.wait_alive("router")

    def _open_session(self) -> zenoh.Session:
        deadline = time.monotonic() + 20
        while True:
            try:
                return open_session(self.cfg.zenoh)
            except zenoh.ZError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.1)

    def key(self, *parts: str) -> str:
        return self.cfg.key(*parts)

    def _on_alive(self, sample: zenoh.Sample) -> None:
        name = str(sample.key_expr).rsplit("/", 1)[-1]
        with self._alive_lock:
            if sample.kind == zenoh.SampleKind.PUT:
                self._alive.add(name)
            else:
                self._alive.discard(name)

    def alive(self, name: str) -> bool:
        with self._alive_lock:
            return name in self._alive

    def _spawn(self, name: str, args: list[str], config: Path | None = None) -> None:
        n = self._runs.get(name, 0) + 1
        self._runs[name] = n
        log = open(self.logs / f"{name}.{n}.log", "wb")  # noqa: SIM115 - handed to the child
        self.procs[name] = subprocess.Popen(
            [sys.executable, "-m", f"services.{name}", "--config", str(config or self.path),
             *args],
            stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, cwd=ROOT,
            env={**os.environ, "PYTHONUNBUFFERED": "1"},
        )
        log.close()

    def log(self, name: str, run: int | None = None) -> str:
        n = run if run is not None else self._runs.get(name, 1)
        p = self.logs / f"{name}.{n}.log"
        return p.read_text(errors="replace") if p.exists() else ""

    def start(self, name: str, *args: str, wait: bool = True, timeout: float = 30.0,
              config: Path | None = None) -> None:
        """Start ``services.<name>`` (with another pipeline file: ``config``) and (``wait``) block
        until its liveliness token appears."""
        self._spawn(name, list(args), config)
        if wait:
            self.wait_alive(name, timeout)

    def wait_alive(self, name: str, timeout: float = 30.0) -> None:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.alive(name):
                return
            proc = self.procs.get(name)
            if proc is not None and proc.poll() is not None:
                raise AssertionError(f"{name} exited with {proc.returncode}:\n{self.log(name)}")
            time.sleep(0.02)
        raise AssertionError(f"{name} did not come up within {timeout} s:\n{self.log(name)}")

    def wait_gone(self, name: str, timeout: float = 10.0) -> None:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and self.alive(name):
            time.sleep(0.02)
        assert not self.alive(name), f"{name}'s liveliness token is still there"

    def kill(self, name: str) -> None:
        """SIGKILL (a crash: no goodbye, no final diag)."""
        proc = self.procs[name]
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
        self.wait_gone(name)

    def stop(self, name: str, timeout: float = 15.0) -> int:
        """SIGTERM and wait: the service's clean shutdown; returns its exit code."""
        proc = self.procs[name]
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
        try:
            return proc.wait(timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
            raise AssertionError(f"{name} did not stop on SIGTERM:\n{self.log(name)}") from None

    def watch(self, *topics: str) -> Watch:
        """Collect every message on ``<cell>/<topic>`` for each topic (key expressions allowed)."""
        w = Watch(self.session, [self.key(t) for t in topics])
        self._watches.append(w)
        return w

    def put(self, topic: str, payload: bytes) -> None:
        self.session.put(self.key(topic), payload)

    def close(self) -> None:
        """SIGTERM every service (the router last) and close the test's session."""
        for w in self._watches:
            w.close()
        others = [p for n, p in self.procs.items() if n != "router"]
        for group in (others, [self.procs["router"]]):
            for proc in group:
                if proc.poll() is None:
                    proc.send_signal(signal.SIGTERM)
            for proc in group:
                try:
                    proc.wait(10)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait()
        self._liveliness.undeclare()
        self.session.close()


def diag_of(watch: Watch, cell: Cell, service: str) -> Any:
    """The newest diag message of ``service`` the watch has seen (None if none)."""
    return watch.last(cell.key("diag", service))
