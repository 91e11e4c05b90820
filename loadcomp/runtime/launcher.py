"""``loadcomp run``: start every service of ``pipeline.yaml`` as its own OS process, watch, stop.

Before anything starts, :func:`loadcomp.runtime.preflight.preflight` may refuse (a real cell
without calibration or RWS password); its warnings (an uncalibrated real cell allowed to run) go to
the console, the live view and the launcher's diag (``state: uncalibrated``).

Start order (each group waits for the liveliness tokens ``<cell>/alive/<service>`` of the previous
one): router → recorder → ingest, supervision, estimation and the simulators together (these wait
for the time zero the launcher publishes once the whole group is up, so no simulated datum flows
before its consumers listen; the processes' imports and set-up overlap). Stop order is the reverse
of the data flow (simulators first, recorder and router last) so the recording holds everything
the other services published. Children run in their own process group: Ctrl-C reaches only the
launcher, which then stops them in order with SIGTERM. A child that dies is restarted with backoff
when its policy says ``on-failure``; the recorder lists every file it opens in
``<logs>/recorder.files``, so a run that restarted it reports all of them (:attr:`RunResult.files`).
"""

from __future__ import annotations

import logging
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from types import FrameType

import zenoh
from rich.console import Console
from rich.live import Live
from rich.table import Table

from loadcomp.proto import loadcomp_pb2 as pb
from loadcomp.runtime.bus import Inbox, Publisher, open_session
from loadcomp.runtime.config import PipelineConfig
from loadcomp.runtime.liveview import ServiceView, render, row_for
from loadcomp.runtime.preflight import Preflight, preflight
from loadcomp.runtime.service import LatchedPublisher
from loadcomp.runtime.topics import SIM_EPOCH

START_GROUPS: tuple[tuple[str, ...], ...] = (
    ("router",),
    ("recorder", "foxglove_bridge"),
    ("egm_ingest", "netft_ingest", "rws_supervisor", "estimator", "compensator", "accel_ingest",
     "robot_sim", "netft_sim"),
)
STOP_GROUPS: tuple[tuple[str, ...], ...] = (
    ("robot_sim", "netft_sim", "accel_ingest"),
    ("rws_supervisor", "egm_ingest", "netft_ingest"),
    ("estimator",),
    ("compensator",),
    ("recorder", "foxglove_bridge"),
    ("router",),
)
SIM_SERVICES = ("robot_sim", "netft_sim")
STOP_GRACE_S = 15.0  # SIGTERM → exit; past it the launcher dumps the child's stacks and kills it


@dataclass
class Child:
    name: str
    argv: list[str]
    log_path: Path
    proc: subprocess.Popen[bytes] | None = None
    restarts: int = 0
    next_restart: float = 0.0
    exit_code: int | None = None
    stopping: bool = False
    nice: int = 0

    def start(self) -> None:
        log = open(self.log_path, "ab")  # noqa: SIM115 - handed to the child
        self.proc = subprocess.Popen(
            self.argv,
            stdout=log,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            start_new_session=True,
            env={**os.environ, "PYTHONUNBUFFERED": "1"},
        )
        log.close()
        if self.nice:
            try:  # still starting Python: its threads (Zenoh's) inherit this niceness
                os.setpriority(os.PRIO_PROCESS, self.proc.pid, self.nice)
            except OSError as err:
                logging.getLogger("loadcomp").warning("%s: cannot set nice %d: %s", self.name,
                                                      self.nice, err)
        self.exit_code = None

    def poll(self) -> int | None:
        if self.proc is None:
            return None
        code = self.proc.poll()
        if code is not None:
            self.exit_code = code
        return code

    def terminate(self) -> None:
        self.stopping = True
        if self.proc is not None and self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)

    def wait(self, timeout: float) -> bool:
        """Wait for the child to exit; past ``timeout`` have it write every thread's stack to its
        log (SIGUSR1, see run_service) and kill it. False if it had to be killed."""
        if self.proc is None:
            return True
        try:
            self.exit_code = self.proc.wait(timeout)
            return True
        except subprocess.TimeoutExpired:
            self.proc.send_signal(signal.SIGUSR1)
            time.sleep(0.5)
            self.proc.kill()
            self.exit_code = self.proc.wait()
            return False


class PreflightError(RuntimeError):
    """The pipeline may not start as configured (the message says why and what to do)."""


@dataclass
class RunResult:
    output: Path
    exit_codes: dict[str, int | None] = field(default_factory=dict)
    interrupted: bool = False
    recorded: bool = False  # a recorder was among the services
    files: list[Path] = field(default_factory=list)  # every file the recorder(s) opened


def _wait_port(host: str, port: int, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            with socket.create_connection((host, port), timeout=0.2):
                return True
        except OSError:
            time.sleep(0.05)
    return False


class Launcher:
    def __init__(
        self,
        cfg: PipelineConfig,
        config_path: Path,
        *,
        output: Path,
        only: list[str] | None = None,
        console: Console | None = None,
        quiet: bool = False,
        allow_uncalibrated: bool = False,
        on_test_state: Callable[[pb.TestState], None] | None = None,
    ) -> None:
        self.cfg = cfg
        self.on_test_state = on_test_state  # sees every TestState (the run catalog)
        self.config_path = config_path
        self.output = output
        self.services = cfg.enabled_services(only)
        self.console = console or Console(stderr=True, log_path=False)
        self.quiet = quiet
        self.allow_uncalibrated = allow_uncalibrated
        self.preflight = Preflight()
        self.up_ns: int | None = None  # monotonic ns when every service was up
        self.log_dir = output.with_suffix(".logs")
        self.children: dict[str, Child] = {}
        self.views: dict[str, ServiceView] = {n: ServiceView() for n in self.services}
        self.test_state: pb.TestState | None = None
        self.epoch_ns = 0
        self._stop = False
        self._session: zenoh.Session | None = None
        self._inbox: Inbox | None = None
        self._alive: set[str] = set()
        self._diag_pub: Publisher | None = None
        self._epoch_pub: LatchedPublisher | None = None
        self._diag_seq = 0
        self._next_diag = 0.0
        self.restarts: dict[str, int] = {}
        self.last_event = ""
        self.peaks: dict[str, pb.Peak] = {}

    # -- processes --------------------------------------------------------------------------------
    def _argv(self, name: str) -> list[str]:
        argv = [sys.executable, "-m", f"services.{name}", "--config", str(self.config_path)]
        if name in SIM_SERVICES or (name == "accel_ingest"
                                    and self.cfg.accel_ingest.source == "sim"):
            argv += ["--epoch-ns", "-1"]  # wait for the epoch published once both are up
        if name == "recorder":
            argv += ["--output", str(self.output), "--manifest", str(self.manifest)]
            if self.allow_uncalibrated:
                argv.append("--uncalibrated")
        return argv

    @property
    def manifest(self) -> Path:
        """The recorder's list of the files it opened, one per line (``--manifest``)."""
        return self.log_dir / "recorder.files"

    def recorded_files(self) -> list[Path]:
        """Every file the recorder (each of its restarts) opened, in order."""
        try:
            lines = self.manifest.read_text().splitlines()
        except OSError:
            return []
        return [Path(x) for x in dict.fromkeys(line for line in lines if line)]

    def _spawn(self, name: str) -> None:
        child = self.children.get(name) or Child(
            name, self._argv(name), self.log_dir / f"{name}.log",
            nice=self.cfg.services[name].niceness(name),
        )
        self.children[name] = child
        child.start()

    def _on_alive(self, sample: zenoh.Sample) -> None:
        name = str(sample.key_expr).rsplit("/", 1)[-1]
        if sample.kind == zenoh.SampleKind.PUT:
            self._alive.add(name)
        else:
            self._alive.discard(name)

    def _wait_alive(self, names: tuple[str, ...], timeout_s: float) -> list[str]:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline and not self._stop:
            missing = [n for n in names if n not in self._alive]
            if not missing:
                return []
            for n in missing:
                if self.children[n].poll() is not None:
                    return [n]
            time.sleep(0.05)
        return [n for n in names if n not in self._alive]

    def check(self) -> Preflight:
        """Run the preflight checks; raise :class:`PreflightError` if the pipeline may not start,
        log its warnings loudly."""
        self.preflight = preflight(self.cfg, self.services,
                                   allow_uncalibrated=self.allow_uncalibrated)
        if self.preflight.refusals:
            raise PreflightError("refusing to start:\n  " + "\n  ".join(self.preflight.refusals))
        for w in self.preflight.warnings:
            self.console.log(f"[bold red]WARNING: {w}[/bold red]")
        return self.preflight

    def start(self) -> None:
        self.check()
        try:
            self.log_dir.mkdir(parents=True, exist_ok=True)
        except OSError as err:  # e.g. an unwritable recordings folder: the recorder reports it
            import tempfile

            fallback = Path(tempfile.mkdtemp(prefix="loadcomp-logs-"))
            self.console.log(
                f"cannot write logs to {self.log_dir} ({err.strerror}); using {fallback}"
            )
            self.log_dir = fallback
            for child in self.children.values():
                child.log_path = fallback / child.log_path.name
        try:
            self.manifest.unlink(missing_ok=True)  # this run's files only
        except OSError:
            pass
        self.epoch_ns = time.time_ns()
        for group in START_GROUPS:
            names = tuple(n for n in group if n in self.services)
            if not names:
                continue
            for n in names:
                self._spawn(n)
            if names == ("router",):
                self._connect_router()
            elif self._session is None:
                self._connect_router()
            missing = self._wait_alive(names, 30.0)
            if missing:
                raise RuntimeError(
                    f"service(s) {missing} did not come up; see {self.log_dir}/<service>.log"
                )
            if any(n in SIM_SERVICES for n in names):
                self._send_epoch()
        self.up_ns = time.monotonic_ns()

    def _send_epoch(self) -> None:
        """Both simulators are up and waiting: give them one time zero, a little ahead (latched:
        a restarted recorder gets it for its new file)."""
        assert self._session is not None
        self.epoch_ns = time.time_ns() + 200_000_000
        self._epoch_pub = pub = LatchedPublisher(self._session, self.cfg.key(SIM_EPOCH),
                                                 "loadcomp.SimClock")
        pub.put(
            pb.SimClock(
                seq=1,
                source_time_ns=self.epoch_ns,
                recv_time_ns=self.epoch_ns,
                epoch_ns=self.epoch_ns,
            )
        )

    def _connect_router(self) -> None:
        ep = self.cfg.zenoh.connect[0] if self.cfg.zenoh.connect else ""
        hostport = ep.split("/", 1)[-1]
        host, _, port = hostport.rpartition(":")
        if port.isdigit() and not _wait_port(host.strip("[]"), int(port), 15.0):
            raise RuntimeError(
                f"Zenoh router at {ep} did not come up; see {self.log_dir}/router.log"
            )
        self._session = open_session(self.cfg.zenoh)
        self._session.liveliness().declare_subscriber(
            self.cfg.key("alive", "*"), self._on_alive, history=True
        )
        self._inbox = Inbox(
            self._session,
            [self.cfg.key("diag", "*"), self.cfg.key("test", "state"), self.cfg.key("peak", "*")],
        )
        self._diag_pub = Publisher(self._session, self.cfg.key("diag", "launcher"), "loadcomp.Diag")

    def stop(self) -> None:
        for group in STOP_GROUPS:
            names = [n for n in group if n in self.children]
            for n in names:
                self.children[n].terminate()
            for n in names:
                if not self.children[n].wait(STOP_GRACE_S):
                    self.console.log(
                        f"{n} did not stop within {STOP_GRACE_S:g} s of SIGTERM and was killed; "
                        f"its threads' stacks are in {self.children[n].log_path}"
                    )
            if group[0] in SIM_SERVICES:
                time.sleep(0.3)  # let the last datagrams flow through ingest and estimation
        if self._session is not None:
            self._session.close()
            self._session = None

    # -- watching ---------------------------------------------------------------------------------
    def _drain(self) -> None:
        if self._inbox is None:
            return
        while (r := self._inbox.get_nowait()) is not None:
            if r.key.endswith("/test/state"):
                self.test_state = pb.TestState.FromString(r.payload)
                if self.on_test_state is not None:
                    self.on_test_state(self.test_state)
                continue
            if "/peak/" in r.key:
                peak = pb.Peak.FromString(r.payload)
                self.peaks[peak.estimator] = peak
                continue
            d = pb.Diag.FromString(r.payload)
            v = self.views.get(d.service)
            if v is not None:
                v.update(d, time.monotonic_ns())

    def _event(self, text: str) -> None:
        self.last_event = text
        self.console.log(text)
        self._publish_diag(force=True)

    def _publish_diag(self, *, force: bool = False) -> None:
        """The launcher's own diag: restarts per service and the last supervision event."""
        now = time.monotonic()
        if self._diag_pub is None or (not force and now < self._next_diag):
            return
        self._next_diag = now + 1.0
        self._diag_seq += 1
        t = time.time_ns()
        d = pb.Diag(
            service="launcher",
            seq=self._diag_seq,
            source_time_ns=t,
            recv_time_ns=t,
            state="uncalibrated" if self.preflight.uncalibrated else "ok",
            last_error=self.last_event,
        )
        if self.preflight.uncalibrated:
            d.extra["uncalibrated"] = 1.0
        for name, n in self.restarts.items():
            d.extra[f"restarts.{name}"] = n
        for name in self.services:
            d.extra[f"alive.{name}"] = 1.0 if name in self._alive else 0.0
        self._diag_pub.put(d)

    def _supervise(self) -> None:
        """Restart children that died, with backoff 0.5 s · 2^n (capped at 5 s), per policy."""
        now = time.monotonic()
        for name, child in self.children.items():
            if child.stopping or child.poll() is None:
                continue
            policy = self.cfg.services[name]
            if policy.restart != "on-failure" or child.restarts >= policy.max_restarts:
                if child.next_restart != -1.0:
                    child.next_restart = -1.0
                    self._event(
                        f"{name} exited with {child.exit_code}; not restarted "
                        f"(policy {policy.restart}, {child.restarts} restarts)"
                    )
                continue
            if child.next_restart == 0.0:
                child.next_restart = now + min(5.0, 0.5 * 2**child.restarts)
                self._event(
                    f"{name} exited with {child.exit_code}; restarting in "
                    f"{child.next_restart - now:.1f} s"
                )
            elif now >= child.next_restart:
                child.restarts += 1
                self.restarts[name] = child.restarts
                child.next_restart = 0.0
                if name in SIM_SERVICES:  # a restarted simulator keeps the cell's timeline
                    child.argv = [*child.argv[:-1], str(self.epoch_ns)]
                child.start()
                self._event(f"{name} restarted (restart {child.restarts})")

    def _state(self, name: str) -> str:
        v, child = self.views[name], self.children.get(name)
        if child is not None and child.poll() is not None:
            return f"exited {child.exit_code}"
        if child is not None and child.next_restart > 0:
            return "restarting"
        if name in self._alive:
            return v.last.state if v.last else "up"
        return "no liveliness" if v.last is not None else "starting"

    def table(self, width: int | None = None) -> Table:
        """The live view, fitted to ``width`` characters (default: the console's)."""
        rows = [row_for(n, self._state(n), self.views[n], self.restarts.get(n, 0), self.up_ns)
                for n in self.services]
        lines = []
        if self.preflight.uncalibrated:
            lines.append(f"[bold red]UNCALIBRATED: {self.preflight.uncalibrated}[/bold red]")
        ts = self.test_state
        if ts is not None:
            lines.append(
                f"test: {'RUNNING' if ts.running else 'idle'}  run {ts.run_id or '-'}  "
                f"step {ts.step}  depth {ts.depth_mm:g} mm  rate {ts.rate_cpm:g} cpm  "
                f"count {ts.count}"
            )
        for name, pk in sorted(self.peaks.items()):
            line = (
                f"{name}: cycle {pk.cycle}  peak {pk.peak_force_n:.1f} N "
                f"(raw {pk.raw_peak_force_n:.1f} N)"
            )
            if pk.HasField("reference_force_n"):
                dev = pk.peak_force_n - pk.reference_force_n
                line += f"  deviation {dev:+.2f} N ({dev / 9.80665:+.3f} kgf)"
            lines.append(line)
        if self.last_event:
            lines.append(f"last event: {self.last_event}")
        target = str(self.output) if "recorder" in self.services else "nothing recorded"
        return render(rows, width or self.console.width, f"loadcomp run → {target}",
                      "\n".join(lines) or None)

    def run(self, duration_s: float | None) -> RunResult:
        result = RunResult(self.output)

        def _on_signal(_s: int, _f: FrameType | None) -> None:
            self._stop = True
            result.interrupted = True

        old_int = signal.signal(signal.SIGINT, _on_signal)
        old_term = signal.signal(signal.SIGTERM, _on_signal)
        try:
            self.start()
            result.recorded = "recorder" in self.services
            self.console.log(
                f"all services up: {', '.join(self.services)}; "
                + (f"recording to {self.output}" if result.recorded
                   else "nothing is recorded (no recorder among them)")
            )
            deadline = None if duration_s is None else time.monotonic() + duration_s
            live = (
                None
                if self.quiet
                else Live(self.table(), console=self.console, refresh_per_second=2)
            )
            if live is not None:
                live.start()
            try:
                while not self._stop and (deadline is None or time.monotonic() < deadline):
                    time.sleep(0.2)
                    self._drain()
                    self._supervise()
                    self._publish_diag()
                    if live is not None:
                        live.update(self.table())
            finally:
                if live is not None:
                    live.stop()
        finally:
            self.stop()
            signal.signal(signal.SIGINT, old_int)
            signal.signal(signal.SIGTERM, old_term)
        result.exit_codes = {n: c.exit_code for n, c in self.children.items()}
        result.files = self.recorded_files()
        return result
