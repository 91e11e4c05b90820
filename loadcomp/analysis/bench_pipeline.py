"""``loadcomp bench pipeline``: latency, throughput, loss and footprint of the live pipeline.

Every service runs as its own process on 127.0.0.1 (the simulated cell), exactly as ``loadcomp run``
starts them, with the estimators a user would deploy (``DEPLOYED``: the study's diff, ldd and kf
and the best causal one of ours, ``harmonic``; ``--estimators`` to change) and the box's own
buffering for the rate (one datagram per ms). A probe (:class:`Tap`) subscribes to the poses,
wrench batches, estimate batches and force batches and keeps, per Zenoh sample, the publisher's
wall-clock stamp (the attachment every :class:`loadcomp.runtime.bus.Publisher` adds); it buffers in
Zenoh's own FIFO channels and is drained by a thread four times a second, so observing costs the
measured services as little CPU as possible (its own CPU is reported as ``probe_cpu_pct``). From
the timestamps carried in the messages:

- ingest hop     = publish(pose|wrench batch) − recv_time_ns (datagram arrival at the ingest)
- estimator hop  = publish(estimate) − publish(pose)
- compensator    = publish(force) − max(publish(wrench), publish(the estimate that released it))
- processing     = publish(force) − the arrival of the last datagram the sample depends on: its
                   own wrench, the pose of the estimate that released it and (inside a test, where
                   the estimator corrects the pose for the arm's compliance) the first wrench at or
                   after that pose. The alignment delay is inherent and reported separately.
The estimate that releases a force sample at time t is the first with τ ≥ t + delay (the
compensator's rule), found from the probed estimates. The recorder's own hop is not measured (a
recording keeps the messages' times, not when the recorder got them); that it got everything is
the loss count. Loss is counted on every stream (``lost_by_stream``): what the simulators sent and
the ingests did not receive, and what each service published (its diag counter) and the recording
lacks. CPU and RSS per service come from psutil; ``pipeline_cpu_pct`` sums the pipeline's own
services (the simulators and the probe excluded).
"""

from __future__ import annotations

import bisect
import math
import signal
import tempfile
import threading
import time
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from types import FrameType
from typing import Any

import numpy as np
import psutil
import yaml
import zenoh

from loadcomp.proto import loadcomp_pb2 as pb
from loadcomp.recording.mcapio import iter_messages
from loadcomp.runtime.bus import open_session, publish_stamp
from loadcomp.runtime.config import load_config, resolve_files
from loadcomp.runtime.launcher import Launcher
from loadcomp.runtime.testbed import loopback_pipeline
from loadcomp.runtime.topics import ESTIMATES, FORCES, POSE, WRENCHES, message_class, unbatched

DEPLOYED = ("diff", "ldd", "kf", "harmonic")
SIMULATORS = ("robot_sim", "netft_sim")  # the cell's stand-ins: not the pipeline's footprint

TARGETS = {  # issue 17, at 1 kHz
    "proc_p50_ms": 0.5,
    "proc_p99_ms": 2.0,
    "pipeline_cpu_pct": 50.0,
    "lost": 0,
    "rss_growth_mb": 5.0,
}
TARGETS_7K = {"proc_p99_ms": 5.0, "pipeline_cpu_pct": 100.0, "lost": 0, "rss_growth_mb": 5.0}


def targets_for(rdt_rate_hz: float) -> dict[str, float]:
    """The targets the figures of a run at ``rdt_rate_hz`` are held to (≥ 7 kHz: the 7 kHz ones)."""
    return TARGETS_7K if rdt_rate_hz >= 7000 else TARGETS


def _pct(values: list[float], q: float) -> float:
    return float(np.percentile(values, q)) if values else math.nan


def _stats_ms(values_ns: list[int]) -> dict[str, float]:
    v = [x / 1e6 for x in values_ns]
    return {
        "p50_ms": _pct(v, 50),
        "p99_ms": _pct(v, 99),
        "max_ms": max(v) if v else math.nan,
        "n": len(v),
    }


@dataclass
class _Footprint:
    cpu_s: float
    rss_mb: float


def _footprint(proc: psutil.Process) -> _Footprint:
    with proc.oneshot():
        t = proc.cpu_times()
        return _Footprint(t.user + t.system, proc.memory_info().rss / 2**20)


class Tap:
    """Subscriptions into Zenoh FIFO channels (no Python callback per sample), drained by a thread.

    ``samples[i]`` holds ``(key, payload, publisher stamp ns)`` of ``keys[i]`` in arrival order.
    """

    DRAIN_S = 0.25

    def __init__(self, session: zenoh.Session, keys: list[str], capacity: int = 500_000) -> None:
        self._subs = [
            session.declare_subscriber(k, zenoh.handlers.FifoChannel(capacity)) for k in keys
        ]
        self.samples: list[list[tuple[str, bytes, int]]] = [[] for _ in keys]
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="tap", daemon=True)
        self._thread.start()

    def _drain(self) -> None:
        for sub, out in zip(self._subs, self.samples, strict=True):
            while (s := sub.try_recv()) is not None:
                out.append((str(s.key_expr), s.payload.to_bytes(),
                            publish_stamp(s.attachment) or 0))

    def count(self) -> int:
        """Samples drained so far."""
        return sum(len(kind) for kind in self.samples)

    def _run(self) -> None:
        while not self._stop.wait(self.DRAIN_S):
            self._drain()

    def close(self) -> None:
        self._stop.set()
        self._thread.join()
        self._drain()
        for sub in self._subs:
            sub.undeclare()
        self._subs = []


def compensator_cost_us(cfg: Any, recording: Path) -> float:
    """The compensator's own work per wrench, µs: everything but Zenoh.

    The run's recorded inputs of the compensator (wrenches, estimates, poses, test states, truth)
    are fed in log order to a fresh :class:`loadcomp.processing.live.LiveCompensator` with the
    run's settings, exactly as ``services/compensator.py`` does: parse each payload, process,
    serialise every output (forces, peaks). Measured in this process after the run, so nothing
    else competes.
    """
    from loadcomp.processing.live import LiveCompensator
    from loadcomp.processing.settings import NodeSettings
    from loadcomp.processing.streams import ForceChunk

    live = LiveCompensator(NodeSettings.from_config(cfg, base_dir=Path.cwd()))
    wanted = ("ft/wrench", "robot/pose", "sim/truth", "test/state")
    items = [(m.topic.split("/", 1)[1], m.message.SerializeToString())
             for m in iter_messages(recording)
             if m.topic.split("/", 1)[1] in wanted
             or m.topic.split("/", 1)[1].startswith("estimate/")]
    n_wrench = sum(1 for rel, _ in items if rel == "ft/wrench")
    if n_wrench == 0:
        return math.nan
    start = time.process_time_ns()  # this process's CPU: what the work costs, whatever else runs
    for rel, payload in items:
        for out in live.on_message(rel, payload):
            if isinstance(out, ForceChunk):
                out.payloads()
            elif isinstance(out, pb.Peak):
                out.SerializeToString()
    return (time.process_time_ns() - start) / n_wrench / 1e3


def _exit_on_sigterm(signum: int, _frame: FrameType | None) -> None:
    raise SystemExit(128 + signum)


def run_bench(
    duration_s: float = 60.0,
    rdt_rate_hz: float = 1000.0,
    workdir: Path | None = None,
    base_config: Path | None = None,
    estimators: Sequence[str] = DEPLOYED,
) -> dict[str, Any]:
    """Run the simulated cell from ``base_config`` (default: the repo's pipeline.yaml) on free
    loopback ports for ``duration_s`` seconds of streaming with ``estimators`` deployed and return
    every figure."""
    tmp = Path(workdir or tempfile.mkdtemp(prefix="loadcomp-bench-"))
    tmp.mkdir(parents=True, exist_ok=True)
    raw = loopback_pipeline(tmp, resolve_files(yaml.safe_load(base_config.read_text()),
                                               base_config.absolute().parent)
                            if base_config else None)
    raw.setdefault("estimator", {})["estimators"] = [{"name": n} for n in estimators]
    per = 60.0 / 100.0
    raw["sim"].update(
        {
            "idle_before_s": 2.0,
            "idle_after_s": 2.0,
            "rdt_rate_hz": rdt_rate_hz,
            # a box set up for its top rate sends buffered datagrams of 1 ms (rdt_mode: auto)
            "rdt_buffer_size": max(1, round(rdt_rate_hz / 1000)),
            "procedure": [{"depth_mm": 50, "rate_cpm": 100, "count": int(duration_s / per) + 5}],
        }
    )
    cfg_path = tmp / "bench.yaml"
    cfg_path.write_text(yaml.safe_dump(raw))
    cfg = load_config(cfg_path)
    out = tmp / "bench.mcap"
    launcher = Launcher(cfg, cfg_path, output=out, quiet=True)
    probe_session = None
    probe: Tap | None = None
    me = psutil.Process()
    probe_cpu = 0.0
    n_samples = 0
    fp_start: dict[str, _Footprint] = {}
    fp_mid: dict[str, _Footprint] = {}
    fp_end: dict[str, _Footprint] = {}
    procs: dict[str, psutil.Process] = {}
    main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _exit_on_sigterm) if main else None  # stop the
    # cell on SIGTERM instead of leaving its processes running
    try:
        launcher.start()
        probe_session = open_session(cfg.zenoh)
        probe = Tap(
            probe_session,
            [
                cfg.key(POSE),
                cfg.key(WRENCHES),
                cfg.key(ESTIMATES),
                cfg.key(FORCES),
            ],
        )
        time.sleep(1.0)
        for name, child in launcher.children.items():
            if child.proc is not None:
                procs[name] = psutil.Process(child.proc.pid)
                fp_start[name] = _footprint(procs[name])
        t_start = time.monotonic()
        cpu0 = _footprint(me).cpu_s
        n0 = probe.count()
        time.sleep(duration_s / 2)
        for name, p in procs.items():
            fp_mid[name] = _footprint(p)
        time.sleep(duration_s / 2)
        wall = time.monotonic() - t_start
        probe_cpu = 100.0 * (_footprint(me).cpu_s - cpu0) / wall
        n_samples = probe.count() - n0  # (drained every 0.25 s: both ends lag alike)
        for name, p in procs.items():
            fp_end[name] = _footprint(p)
    finally:
        launcher.stop()
        if main:
            signal.signal(signal.SIGTERM, previous)
        if probe is not None:
            probe.close()
        if probe_session is not None:
            probe_session.close()
    assert probe is not None
    res = _analyse(cfg, probe, out, wall, fp_start, fp_end, rdt_rate_hz, duration_s)
    for name, v in res["services"].items():  # the second half: growth past the warm-up
        mid = fp_mid.get(name)
        v["rss_growth_2nd_half_mb"] = v["rss_end_mb"] - mid.rss_mb if mid else math.nan
    res["probe_cpu_pct"] = probe_cpu
    # the same run's baseline: what one Zenoh sample costs a subscriber that does nothing with it
    # (the probe: FIFO channels, no Python callback), µs of CPU per sample
    res["probe_us_per_sample"] = probe_cpu / 100 * wall / n_samples * 1e6 if n_samples else math.nan
    res["bus_samples_per_s"] = n_samples / wall
    return res


def _probed(probe: Tap) -> list[tuple[str, Any, int]]:
    """Every probed message, batches split: (topic relative to the cell, message, publish stamp)."""
    out = []
    for kind in probe.samples:  # poses, wrench batches, estimates, force batches
        for key, payload, stamp in kind:
            cls = message_class(key)
            if cls is None:
                continue
            out += [(k.split("/", 1)[1], m, stamp)
                    for k, m in unbatched(key, cls.FromString(payload))]
    return out


def _lost_by_stream(last_diag: dict[str, pb.Diag], recorded: dict[str, int]) -> dict[str, int]:
    """Per stream: sent by the simulator and not received by the ingest, plus published by its
    service (diag counter) and missing from the recording."""
    def published(service: str) -> int:
        d = last_diag.get(service)
        return int(d.published) if d else 0

    def received(service: str) -> int:
        d = last_diag.get(service)
        return int(d.received) if d else 0

    def rec(prefix: str) -> int:
        return sum(v for k, v in recorded.items() if k == prefix or k.startswith(prefix + "/"))

    return {
        "pose": max(0, published("robot_sim") - received("egm_ingest"))
        + max(0, published("egm_ingest") - rec("robot/pose")),
        "wrench": max(0, published("netft_sim") - received("netft_ingest"))
        + max(0, published("netft_ingest") - rec("ft/wrench")),
        "estimate": max(0, published("estimator") - rec("estimate")),
        "force+peak": max(0, published("compensator") - rec("force") - rec("peak")),
    }


def _analyse(
    cfg: Any,
    probe: Tap,
    out: Path,
    wall: float,
    fp_start: dict[str, _Footprint],
    fp_end: dict[str, _Footprint],
    rdt_rate_hz: float,
    duration_s: float,
) -> dict[str, Any]:
    pose_pub: dict[int, int] = {}  # recv_time_ns → publish stamp
    wrench_pub: dict[int, int] = {}
    est_pub: dict[str, list[tuple[int, int]]] = defaultdict(list)  # estimator → (τ, publish)
    forces: list[tuple[pb.Force, int]] = []
    est_pose_recv: dict[tuple[str, int], int] = {}  # (estimator, τ) → its pose's arrival
    hops: dict[str, list[int]] = defaultdict(list)
    probed: dict[str, int] = defaultdict(int)
    for rel, m, stamp in _probed(probe):
        probed[rel.split("/")[0]] += 1
        if isinstance(m, pb.Pose):
            pose_pub[m.recv_time_ns] = stamp
            hops["ingest_pose"].append(stamp - m.recv_time_ns)
        elif isinstance(m, pb.Wrench):
            wrench_pub[m.recv_time_ns] = stamp
            hops["ingest_wrench"].append(stamp - m.recv_time_ns)
        elif isinstance(m, pb.Estimate):
            est_pub[m.estimator].append((m.time_ns or m.recv_time_ns, stamp))
            est_pose_recv[(m.estimator, m.time_ns or m.recv_time_ns)] = m.recv_time_ns
            if m.recv_time_ns in pose_pub:
                hops["estimator"].append(stamp - pose_pub[m.recv_time_ns])
        elif isinstance(m, pb.Force):
            forces.append((m, stamp))
    from loadcomp.processing.estimators import make_estimator

    delay_ns = {}
    for spec in cfg.estimator.estimators:
        d = spec.delay_samples
        if d is None:
            d = make_estimator(spec.name, cfg.estimator.ts_s, **spec.params).delay_samples
        delay_ns[spec.label] = round(d * cfg.estimator.ts_s * 1e9)
    recorded: dict[str, int] = defaultdict(int)
    last_diag: dict[str, pb.Diag] = {}
    for m in iter_messages(out):
        rel = m.topic.split("/", 1)[1]
        recorded[rel] += 1
        if rel.startswith("diag/"):
            last_diag[m.message.service] = m.message
    proc_ns: list[int] = []
    late = 0
    tau_index = {name: [t for t, _ in v] for name, v in est_pub.items()}
    wrench_recv = sorted(wrench_pub)
    for f, stamp in forces:
        late += f.late
        taus = est_pub.get(f.estimator, [])
        # the compensator's rule, on the common timeline: the first estimate at or after t + delay
        target = (f.time_ns or f.recv_time_ns) + delay_ns.get(f.estimator, 0)
        i = bisect.bisect_left(tau_index.get(f.estimator, []), target)
        if i >= len(taus):
            continue
        tau, est_stamp = taus[i]
        dep = max(f.recv_time_ns, est_pose_recv.get((f.estimator, tau), tau))
        if f.tared:  # inside a test the estimate also waited for the force at its pose's time
            j = bisect.bisect_left(wrench_recv, tau)
            if j < len(wrench_recv):
                dep = max(dep, wrench_recv[j])
        proc_ns.append(stamp - dep)
        w_stamp = wrench_pub.get(f.recv_time_ns)
        if w_stamp is not None:
            hops["compensator"].append(stamp - max(w_stamp, est_stamp))
    offered = int(last_diag["netft_sim"].published) if "netft_sim" in last_diag else 0
    ingest = last_diag.get("netft_ingest")
    received = int(ingest.received) if ingest else 0
    published = int(ingest.published) if ingest else 0
    batches = int(ingest.extra.get("batches", 0)) if ingest else 0
    rec_wrench = recorded.get("ft/wrench", 0)
    rec_force = {k.split("/", 1)[1]: v for k, v in recorded.items() if k.startswith("force/")}
    lost_by_stream = _lost_by_stream(last_diag, recorded)
    pstats = _stats_ms(proc_ns)
    services = {}
    for name, a in fp_start.items():
        b = fp_end.get(name, a)
        services[name] = {
            "cpu_pct": 100.0 * (b.cpu_s - a.cpu_s) / wall,
            "rss_start_mb": a.rss_mb,
            "rss_end_mb": b.rss_mb,
            "rss_growth_mb": b.rss_mb - a.rss_mb,
        }
    pipeline_cpu = sum(v["cpu_pct"] for k, v in services.items() if k not in SIMULATORS)
    return {
        "duration_s": duration_s,
        "rdt_rate_hz": rdt_rate_hz,
        "rdt_records_per_datagram": cfg.sim.get("rdt_buffer_size", 1),
        "estimators": [s.label for s in cfg.estimator.estimators],
        "targets": targets_for(rdt_rate_hz),
        "proc_p50_ms": pstats["p50_ms"],
        "proc_p99_ms": pstats["p99_ms"],
        "proc_max_ms": pstats["max_ms"],
        "pipeline_cpu_pct": pipeline_cpu,
        "hops": {k: _stats_ms(v) for k, v in hops.items()},
        "alignment_delay_ms": {k: v / 1e6 for k, v in delay_ns.items()},
        "offered": offered,
        "received": received,
        "published": published,
        "recorded": rec_wrench,
        "wrench_batches": batches,
        "wrenches_per_batch": published / batches if batches else math.nan,
        "forces_recorded": rec_force,
        "forces_late": late,
        "lost_by_stream": lost_by_stream,
        "lost": sum(lost_by_stream.values()),
        "recorder_dropped": int(last_diag["recorder"].dropped) if "recorder" in last_diag else 0,
        "probe_received": dict(probed),
        "compensator_us_per_sample": compensator_cost_us(cfg, out),
        "services": services,
        "recording": str(out),
    }
