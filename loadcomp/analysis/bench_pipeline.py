"""``loadcomp bench pipeline``: latency, throughput, loss and footprint of the live pipeline.

Every service runs as its own process on 127.0.0.1 (the simulated cell), exactly as ``loadcomp run``
starts them. A probe (:class:`Tap`) subscribes to the poses, wrenches, estimates and forces and
keeps, per message, the publisher's wall-clock stamp (the Zenoh attachment every
:class:`loadcomp.runtime.bus.Publisher` adds); it buffers in Zenoh's own FIFO channels and is
drained by a
thread four times a second, so observing costs the measured services as little CPU as possible
(its own CPU is reported as ``probe_cpu_pct``). From the timestamps carried in the messages:

- ingest hop     = publish(pose|wrench) − recv_time_ns (datagram arrival at the ingest)
- estimator hop  = publish(estimate) − publish(pose)
- compensator    = publish(force) − max(publish(wrench), publish(the estimate that released it))
- recorder hop   = MCAP publish_time (recorder receipt) − publish(force)
- processing     = publish(force) − the arrival of the last datagram the sample depends on: its
                   own wrench, the pose of the estimate that released it and (inside a test, where
                   the estimator corrects the pose for the arm's compliance) the first wrench at or
                   after that pose. The alignment delay is inherent and reported separately.
- to recorder    = recorder receipt − the same reference.
The estimate that releases a force sample at time t is the first with τ ≥ t + delay (the
compensator's
rule), found from the recorded estimates. Loss is counted at every hop from the services' own diag
counters and the recording. CPU and RSS per service come from psutil.
"""

from __future__ import annotations

import bisect
import math
import signal
import tempfile
import threading
import time
from collections import defaultdict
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
from loadcomp.runtime.config import load_config
from loadcomp.runtime.launcher import Launcher
from loadcomp.runtime.testbed import loopback_pipeline

TARGETS = {
    "proc_p50_ms": 0.5,
    "proc_p99_ms": 2.0,
    "lost": 0,
    "rss_growth_mb": 5.0,
    "compensator_us_per_sample": 10.0,
}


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
    start = time.perf_counter_ns()
    for rel, payload in items:
        for out in live.on_message(rel, payload):
            if isinstance(out, ForceChunk):
                out.payloads()
            elif isinstance(out, pb.Peak):
                out.SerializeToString()
    return (time.perf_counter_ns() - start) / n_wrench / 1e3


def _exit_on_sigterm(signum: int, _frame: FrameType | None) -> None:
    raise SystemExit(128 + signum)


def run_bench(
    duration_s: float = 60.0,
    rdt_rate_hz: float = 1000.0,
    workdir: Path | None = None,
    base_config: Path | None = None,
) -> dict[str, Any]:
    """Run the simulated cell from ``base_config`` (default: the repo's pipeline.yaml) on free
    loopback ports for ``duration_s`` seconds of streaming and return every figure."""
    tmp = Path(workdir or tempfile.mkdtemp(prefix="loadcomp-bench-"))
    tmp.mkdir(parents=True, exist_ok=True)
    raw = loopback_pipeline(tmp, yaml.safe_load(base_config.read_text()) if base_config else None)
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
                cfg.key("robot", "pose"),
                cfg.key("ft", "wrench"),
                cfg.key("estimate", "*"),
                cfg.key("force", "*"),
            ],
        )
        time.sleep(1.0)
        for name, child in launcher.children.items():
            if child.proc is not None:
                procs[name] = psutil.Process(child.proc.pid)
                fp_start[name] = _footprint(procs[name])
        t_start = time.monotonic()
        cpu0 = _footprint(me).cpu_s
        time.sleep(duration_s / 2)
        for name, p in procs.items():
            fp_mid[name] = _footprint(p)
        time.sleep(duration_s / 2)
        wall = time.monotonic() - t_start
        probe_cpu = 100.0 * (_footprint(me).cpu_s - cpu0) / wall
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
    return res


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
    samples = [x for kind in probe.samples for x in kind]  # poses, wrenches, estimates, forces
    for key, payload, stamp in samples:
        rel = key.split("/", 1)[1]
        probed[rel.split("/")[0]] += 1
        if rel == "robot/pose":
            p = pb.Pose.FromString(payload)
            pose_pub[p.recv_time_ns] = stamp
            hops["ingest_pose"].append(stamp - p.recv_time_ns)
        elif rel == "ft/wrench":
            w = pb.Wrench.FromString(payload)
            wrench_pub[w.recv_time_ns] = stamp
            hops["ingest_wrench"].append(stamp - w.recv_time_ns)
        elif rel.startswith("estimate/"):
            e = pb.Estimate.FromString(payload)
            est_pub[e.estimator].append((e.time_ns or e.recv_time_ns, stamp))
            est_pose_recv[(e.estimator, e.time_ns or e.recv_time_ns)] = e.recv_time_ns
            if e.recv_time_ns in pose_pub:
                hops["estimator"].append(stamp - pose_pub[e.recv_time_ns])
        else:
            forces.append((pb.Force.FromString(payload), stamp))
    delays = {s.label: s.delay_samples for s in cfg.estimator.estimators}
    from loadcomp.processing.estimators import make_estimator

    delay_ns = {}
    for spec in cfg.estimator.estimators:
        d = delays[spec.label]
        if d is None:
            d = make_estimator(spec.name, cfg.estimator.ts_s, **spec.params).delay_samples
        delay_ns[spec.label] = round(d * cfg.estimator.ts_s * 1e9)
    recorder_time: dict[tuple[str, int], int] = {}
    recorded: dict[str, int] = defaultdict(int)
    last_diag: dict[str, pb.Diag] = {}
    for m in iter_messages(out):
        rel = m.topic.split("/", 1)[1]
        recorded[rel] += 1
        if rel.startswith("force/"):
            recorder_time[(rel, m.message.seq)] = m.publish_time
        elif rel.startswith("diag/"):
            last_diag[m.message.service] = m.message
    proc_ns: list[int] = []
    to_rec_ns: list[int] = []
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
        rec = recorder_time.get((f"force/{f.estimator}", f.seq))
        if rec is not None:
            hops["recorder"].append(rec - stamp)
            to_rec_ns.append(rec - dep)
    offered = int(last_diag["netft_sim"].published) if "netft_sim" in last_diag else 0
    ingest = last_diag.get("netft_ingest")
    received = int(ingest.received) if ingest else 0
    published = int(ingest.published) if ingest else 0
    rec_wrench = recorded.get("ft/wrench", 0)
    rec_force = {k.split("/", 1)[1]: v for k, v in recorded.items() if k.startswith("force/")}
    lost = max(0, offered - received) + max(0, published - rec_wrench)
    pstats, rstats = _stats_ms(proc_ns), _stats_ms(to_rec_ns)
    services = {}
    for name, a in fp_start.items():
        b = fp_end.get(name, a)
        services[name] = {
            "cpu_pct": 100.0 * (b.cpu_s - a.cpu_s) / wall,
            "rss_start_mb": a.rss_mb,
            "rss_end_mb": b.rss_mb,
            "rss_growth_mb": b.rss_mb - a.rss_mb,
        }
    return {
        "duration_s": duration_s,
        "rdt_rate_hz": rdt_rate_hz,
        "proc_p50_ms": pstats["p50_ms"],
        "proc_p99_ms": pstats["p99_ms"],
        "proc_max_ms": pstats["max_ms"],
        "to_recorder_p50_ms": rstats["p50_ms"],
        "to_recorder_p99_ms": rstats["p99_ms"],
        "to_recorder_max_ms": rstats["max_ms"],
        "hops": {k: _stats_ms(v) for k, v in hops.items()},
        "alignment_delay_ms": {k: v / 1e6 for k, v in delay_ns.items()},
        "offered": offered,
        "received": received,
        "published": published,
        "recorded": rec_wrench,
        "forces_recorded": rec_force,
        "forces_late": late,
        "lost": lost,
        "recorder_dropped": int(last_diag["recorder"].dropped) if "recorder" in last_diag else 0,
        "probe_received": dict(probed),
        "compensator_us_per_sample": compensator_cost_us(cfg, out),
        "services": services,
        "recording": str(out),
    }
