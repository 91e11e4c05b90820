"""SIGTERM stops a process even when it lands while the main thread holds the stop event's lock.

Each case runs in a process of its own (signal handlers belong to the main thread of a process).
The signal is sent while the main thread holds the lock that ``Event.wait`` holds on its way in
and out: the instant at which a handler calling ``Event.set()`` hangs for ever.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from loadcomp.runtime.launcher import Child
from tests.helpers import write_pipeline

SIGNAL_INSIDE_THE_LOCK = """
import contextlib, os, signal, sys, threading, time
from loadcomp.runtime.signals import StopOnSignal

ev = threading.Event()
if sys.argv[1] == "handler-sets-the-event":
    signal.signal(signal.SIGTERM, lambda s, f: ev.set())
    ctx = contextlib.nullcontext()
else:
    ctx = StopOnSignal(ev)
with ctx:
    with ev._cond:  # what Event.wait holds for a few bytecodes, held while the signal lands
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(0.2)  # the Python handler runs here, at the next bytecode
    print("stopped" if ev.wait(5) else "not stopped", flush=True)
"""


def _run(mode: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-c", SIGNAL_INSIDE_THE_LOCK, mode],
                          capture_output=True, text=True, timeout=10)


def test_a_handler_that_sets_the_event_hangs_the_process() -> None:
    """The hazard itself, so that the next test can fail: the naive handler never returns."""
    with pytest.raises(subprocess.TimeoutExpired):
        subprocess.run([sys.executable, "-c", SIGNAL_INSIDE_THE_LOCK, "handler-sets-the-event"],
                       capture_output=True, text=True, timeout=4)


def test_stop_on_signal_sets_the_event_once_the_lock_is_free() -> None:
    r = _run("stop-on-signal")
    assert r.returncode == 0 and r.stdout.strip() == "stopped", r.stderr


def test_stop_on_signal_restores_the_previous_handler() -> None:
    code = """
import signal, threading
from loadcomp.runtime.signals import StopOnSignal
before = signal.getsignal(signal.SIGTERM)
with StopOnSignal(threading.Event()):
    inside = signal.getsignal(signal.SIGTERM)
print(before is signal.getsignal(signal.SIGTERM), inside is not before, signal.set_wakeup_fd(-1))
"""
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=10)
    assert r.stdout.split() == ["True", "True", "-1"], r.stderr


A_SERVICE_SIGNALLED_IN_ITS_WAIT = """
import os, signal, sys
from loadcomp.runtime.service import run_service

def body(svc):
    with svc.stop_event._cond:  # as if SIGTERM landed inside svc.wait()
        os.kill(os.getpid(), signal.SIGTERM)
        for _ in range(200000):
            pass
    while not svc.stopping:
        svc.wait(0.001)

sys.exit(run_service("signalled", body))
"""


def test_a_service_signalled_inside_its_wait_stops_cleanly(tmp_path: Path) -> None:
    cfg = write_pipeline(tmp_path)
    log = tmp_path / "signalled.log"
    child = Child("signalled", [sys.executable, "-c", A_SERVICE_SIGNALLED_IN_ITS_WAIT,
                                "--config", str(cfg)], log)
    child.start()  # as the launcher starts a service
    assert child.wait(20) and child.exit_code == 0, log.read_text()
    assert "stopping" in log.read_text()
