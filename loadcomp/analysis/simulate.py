"""``loadcomp simulate``: the recording a live run of a case would make, without sockets, fast.

Same physics and seeds as ``loadcomp run`` (:class:`loadcomp.sim.CellModel`, its vectorised
``egm_arrays``/``ft_arrays``), the same message contents as the ingest services produce, and
simulated host timestamps instead of the wall clock:

- EGM: sample k (``seq = k + 1``) is taken at the controller's cycle k·T (its clock), stamped
  with its feedback time on that clock (µs resolution as on the wire), sent after the
  controller's send jitter and received at ``send + latency``; Net F/T: record j carries the
  box's ``ft_sequence`` (its own 7 kHz clock), leaves the box 288 µs after its sample and is
  received at ``send + latency``; both links FIFO. The latency model (:class:`LinkModel`, one
  seeded generator per stream) is a floor plus an exponential jitter plus rare spikes (a
  scheduler hiccup): what the host sees of UDP on a busy PC. Every receive time is on the
  host's own clock (``Links.host_ppm`` against true time). (The physics package has no
  host-side timing; it is modelled here.)
- ``ref/depth`` (interferometer) and ``ref/accel`` (accelerometer): each sample stamped on the
  instrument's clock, received over its own link.
- RWS: the supervisor's poller (:class:`loadcomp.protocols.supervision.Poller` /
  ``TestTracker``, the live code) at ``poll_hz`` with a random phase, each request taking
  ``rws_request_s`` + jitter; a TestState is stamped when its poll completes.
- ``sim/truth`` at every EGM cycle (k·T on the host clock), ``sim/epoch`` once.

:func:`simulate_session` gives the node's inputs directly (columns, for the campaign) and the raw
messages (for a file); :func:`simulate` runs the node (:mod:`loadcomp.processing.offline`) and
writes the recording (:class:`loadcomp.recording.writing.SessionWriter`, log time = receive time;
the file in a second process, :class:`loadcomp.recording.writing.WriterProcess`) with metadata
``pipeline`` (the config, as the recorder writes it), ``node`` (the node's settings) and
``simulate`` (case, seed, link model).
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from loadcomp.processing.accel import AccelChunk
from loadcomp.processing.node import Output, ProcessingNode
from loadcomp.processing.offline import (
    NodeInputs,
    NodeResult,
    Reference,
    collect,
    feed,
    run_windows,
)
from loadcomp.processing.offline import window_ns as node_window_ns
from loadcomp.processing.settings import NodeSettings
from loadcomp.processing.streams import PoseChunk, WrenchChunk
from loadcomp.proto import loadcomp_pb2 as pb
from loadcomp.protocols.egm import cycle_tm_ms
from loadcomp.protocols.netft_xml import NetFtCalibration
from loadcomp.recording.stored import Recorded
from loadcomp.recording.writing import SessionWriter, WriterProcess
from loadcomp.runtime.config import PipelineConfig
from loadcomp.runtime.redaction import recorded_config_json
from loadcomp.runtime.topics import (
    POSE,
    REF_ACCEL,
    REF_DEPTH,
    SIM_EPOCH,
    TEST_STATE,
    TRUTH,
    WRENCH,
)
from loadcomp.sim import CellModel, CellParams, TruthArrays, case_params
from loadcomp.sim.controller import TM_AT_CYCLE_0_MS
from loadcomp.sim.params import with_sim

IntArray = NDArray[np.int64]
FloatArray = NDArray[np.float64]

SIM_EPOCH_NS = 1_767_225_600_000_000_000
"""Time zero of simulated sessions: 2026-01-01T00:00:00Z (fixed, so outputs are reproducible)."""
MONO_OFFSET_NS = 1_767_000_000_000_000_000
"""Host CLOCK_MONOTONIC = wall − this (a host booted a few days before the epoch)."""
"""The controller's ``tm`` counts ms since its boot, this long before the epoch."""
FT_CLOCK_HZ = 7000
_LINK_KEYS = {"egm": 101, "netft": 102, "rws": 103, "itf": 104, "acc": 105}


@dataclass(frozen=True)
class LinkModel:
    """Receive time = send time + base + Exp(jitter) (+ Uniform(0, spike) with prob. p), FIFO."""

    base_s: float
    jitter_s: float
    spike_prob: float = 0.0
    spike_s: float = 0.0

    def receive(self, send_ns: IntArray, rng: np.random.Generator) -> IntArray:
        n = len(send_ns)
        lat = self.base_s + rng.exponential(self.jitter_s, n) if self.jitter_s > 0 else \
            np.full(n, self.base_s)
        if self.spike_prob > 0:
            spikes = rng.random(n) < self.spike_prob
            lat = lat + np.where(spikes, rng.random(n) * self.spike_s, 0.0)
        r = send_ns + np.rint(lat * 1e9).astype(np.int64)
        idx = np.arange(n, dtype=np.int64) * 1000  # FIFO: at least 1 µs apart
        return np.maximum.accumulate(r - idx) + idx


@dataclass(frozen=True)
class Links:
    """Host-side timing of the links (defaults: a loopback PC under some load) and the host's
    clock: ``host_ppm`` its rate error against true time (host ns = epoch + (1 + ε)·(true ns −
    epoch)); the instruments' links: the interferometer's software over TCP, the
    accelerometer's VINT hub over USB (assumed)."""

    egm: LinkModel = LinkModel(0.0003, 0.0002, 0.003, 0.006)
    netft: LinkModel = LinkModel(0.0002, 0.0001, 0.002, 0.003)
    rws_request_s: float = 0.0015
    rws_jitter_s: float = 0.0005
    itf: LinkModel = LinkModel(0.0005, 0.0003, 0.002, 0.005)
    acc: LinkModel = LinkModel(0.001, 0.001, 0.005, 0.008)
    host_ppm: float = -22.0

    def describe(self) -> dict[str, Any]:
        return asdict(self)

    def host(self, true_ns: IntArray, epoch_ns: int) -> IntArray:
        """Host clock readings (ns) of true times (ns since the Unix epoch)."""
        d = (true_ns - epoch_ns).astype(np.float64)
        return epoch_ns + np.rint(d * (1.0 + self.host_ppm * 1e-6)).astype(np.int64)

    def true_of_host(self, host_ns: int, epoch_ns: int) -> float:
        """True time (s since the sim epoch) of a host clock reading (ns)."""
        return (host_ns - epoch_ns) / 1e9 / (1.0 + self.host_ppm * 1e-6)


def _rng(seed: int, key: str) -> np.random.Generator:
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence(
        seed, spawn_key=(_LINK_KEYS[key],))))



def _rapid_snapshot_reader(model: CellModel, clock: list[int], epoch_ns: int,
                           rng: np.random.Generator, links: Links) -> Callable[[str], str]:
    """What RWS answers for each item at the current simulated time (advances the clock)."""

    def read(item: str) -> str:
        t = clock[0]  # the host's clock
        clock[0] = t + round((links.rws_request_s + rng.exponential(links.rws_jitter_s)) * 1e9)
        st = model.test_status(links.true_of_host(t, epoch_ns))
        return {"running": "TRUE" if st.running else "FALSE", "depth": f"{st.depth_mm:g}",
                "rate": f"{st.rate_cpm:g}", "count": str(st.count), "step": str(st.step),
                "exec": "running", "ctrl": "motoron"}[item]

    return read


def _test_states(model: CellModel, cfg: PipelineConfig, epoch_ns: int, seed: int,
                 links: Links, duration_s: float) -> list[pb.TestState]:
    from loadcomp.protocols.supervision import Poller, TestTracker

    rng = _rng(seed, "rws")
    period_ns = int(1e9 / cfg.rws_supervisor.poll_hz)
    clock = [epoch_ns + int(rng.integers(0, period_ns))]
    poller = Poller(_rapid_snapshot_reader(model, clock, epoch_ns, rng, links),
                    refresh_every=cfg.rws_supervisor.refresh_every)
    tracker = TestTracker(cfg.cell)
    out = []
    end = epoch_ns + round(duration_s * 1e9)
    tick = clock[0]
    while tick < end:
        clock[0] = tick
        snap = poller.poll()
        msg = tracker.update(clock[0], snap)
        if msg is not None:
            out.append(msg)
        tick += period_ns
    return out




# --------------------------------------------------------------------------- the session
@dataclass
class SimSession:
    """A simulated session: the node's inputs and the raw messages a recorder would store."""

    params: CellParams
    inputs: NodeInputs
    raw: list[Recorded]
    duration_s: float
    truth_t_ns: IntArray  # host ns of the truth samples (every EGM cycle)
    truth: TruthArrays  # the simulator's ground truth there (diagnosis only)
    ref_depth: tuple[IntArray, FloatArray]  # interferometer: host ns, displacement mm (down +)
    ref_accel: tuple[IntArray, FloatArray]  # accelerometer: host ns, z specific force in g

    def raw_until(self) -> Callable[[int | None], list[Recorded]]:
        """A reader of the raw messages in log order: ``take(t)`` → those logged before t (all
        the rest for None)."""
        lt = np.fromiter((r.log_time for r in self.raw), np.int64, len(self.raw))
        pos = [0]

        def take(t: int | None) -> list[Recorded]:
            b = len(lt) if t is None else int(np.searchsorted(lt, t, side="left"))
            part = self.raw[pos[0]:b]
            pos[0] = max(pos[0], b)
            return part

        return take


OFFLINE_CACHE_S = 600.0
"""Motion an offline simulation keeps integrated (s; ≈ 90 MB at most, taken only as the session
needs it): a session up to this long is integrated once, not once per stream."""


def simulate_session(params: CellParams, cfg: PipelineConfig, *, links: Links | None = None,
                     epoch_ns: int = SIM_EPOCH_NS, duration_s: float | None = None,
                     with_raw: bool = True) -> SimSession:
    """The raw streams of a simulated session (module docstring); ``with_raw``: also the
    serialized messages (for a file; the campaign needs only the node's inputs)."""
    links = links or Links()
    model = CellModel(params, cache_s=OFFLINE_CACHE_S)  # four streams walk it: integrated once
    dur = model.timeline_s if duration_s is None else duration_s
    egm = model.egm_arrays(dur)
    ft = model.ft_arrays(duration_s=dur)
    seed = params.seed
    n = len(egm)
    # --- EGM → Pose (what EgmIngestCore makes of robot_sim's frames)
    send_ns = epoch_ns + np.rint(egm.t_s * 1e9).astype(np.int64)  # true time
    fb_ns = epoch_ns + np.rint(model.ctrl.clock.device(egm.t_s) * 1e9).astype(np.int64)
    src = (fb_ns // 1000) * 1000  # (sec, usec) on the wire: the controller's clock
    recv = links.host(links.egm.receive(send_ns, _rng(seed, "egm")), epoch_ns)
    pose = PoseChunk(egm.k + 1, src, recv, egm.z_mm, np.zeros(n, dtype=np.int64))
    # --- RDT → Wrench (RdtIngestCore with the box's calibration)
    cal = NetFtCalibration(params.counts_per_force, params.counts_per_torque)
    fs = cal.force_scale_n()
    m = len(ft)
    t_ns = epoch_ns + np.rint(ft.t_sent_s * 1e9).astype(np.int64)
    ft_seq = ft.ft_sequence.astype(np.int64)  # the box's own 7 kHz clock
    wrecv = links.host(links.netft.receive(t_ns, _rng(seed, "netft")), epoch_ns)
    forces = ft.counts[:, :3] * fs
    axis = ("fx", "fy", "fz").index(cfg.netft_ingest.force_axis)
    force_n = (cfg.netft_ingest.force_sign * forces[:, axis]).astype(np.float64)
    status = ft.status
    sat = (status & 0x00020000) != 0
    err = (status & 0x80000000) != 0
    wrench = WrenchChunk(np.arange(1, m + 1, dtype=np.int64),
                         ft_seq * 1_000_000_000 // FT_CLOCK_HZ, wrecv, ft_seq, force_n,
                         np.zeros(m, dtype=np.int64),
                         WrenchChunk.flags_of(np.zeros(m, np.int64), np.zeros(m, bool), sat, err))
    # --- RWS → TestState (the live poller and tracker); truth at every EGM cycle
    states = _test_states(model, cfg, epoch_ns, seed, links, dur)
    tr = egm.truth
    tt = links.host(epoch_ns + np.rint(tr.t_s * 1e9).astype(np.int64), epoch_ns)
    raw: list[Recorded] = []
    refs = _reference_messages(model, dur, epoch_ns, seed, links, cfg)
    inputs = NodeInputs(pose, wrench, states, Reference(tt, tr.contact_force_n),
                        accel=refs.accel_chunk())
    if with_raw:
        raw = _raw_messages(cfg, epoch_ns, round(params.egm_period_s * 1e9), egm, ft, cal, pose,
                            wrench, states, tt, status)
        raw = _merged(raw, refs.messages())
    return SimSession(params, inputs, raw, dur, tt, tr, refs.depth, refs.accel)


def _raw_messages(cfg: PipelineConfig, epoch_ns: int, period_ns: int, egm: Any, ft: Any,
                  cal: NetFtCalibration, pose: PoseChunk, wrench: WrenchChunk,
                  states: list[pb.TestState], tt: IntArray, status: IntArray) -> list[Recorded]:
    """Every raw message, serialized, in log order (ties: pose, wrench, state, truth, epoch)."""
    key = cfg.key
    out: list[tuple[int, int, str, bytes]] = []
    tm = [cycle_tm_ms(int(k), period_ns, TM_AT_CYCLE_0_MS) for k in egm.k.tolist()]
    p = pb.Pose(qy=1.0, motors_on=True, rapid_running=True)
    k_pose = key(POSE)
    for i, (q, s, r, z, x, y, pz, tmi) in enumerate(zip(
            pose.seq.tolist(), pose.source_time_ns.tolist(), pose.recv_time_ns.tolist(),
            pose.z_mm.tolist(), egm.x_mm.tolist(), egm.y_mm.tolist(), egm.planned_z_mm.tolist(),
            tm, strict=True)):
        p.seq, p.source_time_ns, p.recv_time_ns, p.recv_mono_ns = q, s, r, r - MONO_OFFSET_NS
        p.robot_tm_ms, p.x_mm, p.y_mm, p.z_mm = tmi, x, y, z
        p.planned_x_mm, p.planned_y_mm, p.planned_z_mm = x, y, pz
        j = egm.joints_deg[i].tolist()
        p.joints_deg[:] = j
        p.planned_joints_deg[:] = j
        out.append((r, 0, k_pose, p.SerializeToString()))
    ts = cal.torque_scale_nm()
    fs = cal.force_scale_n()
    c = ft.counts
    w = pb.Wrench()
    k_wr = key(WRENCH)
    cols = zip(wrench.seq.tolist(), wrench.source_time_ns.tolist(),
               wrench.recv_time_ns.tolist(), wrench.ft_sequence.tolist(), status.tolist(),
               (c[:, 0] * fs).tolist(), (c[:, 1] * fs).tolist(), (c[:, 2] * fs).tolist(),
               (c[:, 3] * ts).tolist(), (c[:, 4] * ts).tolist(), (c[:, 5] * ts).tolist(),
               wrench.force_n.tolist(), strict=True)
    for q, s, r, fq, stt, fx, fy, fz, tx, ty, tz, f in cols:
        w.seq, w.source_time_ns, w.recv_time_ns, w.recv_mono_ns = q, s, r, r - MONO_OFFSET_NS
        w.ft_sequence, w.status = fq, stt
        w.fx_n, w.fy_n, w.fz_n, w.tx_nm, w.ty_nm, w.tz_nm, w.force_n = fx, fy, fz, tx, ty, tz, f
        w.saturated, w.error = bool(stt & 0x00020000), bool(stt & 0x80000000)
        out.append((r, 1, k_wr, w.SerializeToString()))
    for s_ in states:
        out.append((s_.recv_time_ns, 2, key(TEST_STATE), s_.SerializeToString()))
    tr = egm.truth
    t_msg = pb.Truth()
    k_tr = key(TRUTH)
    for k, (t_, zt, vt, at, ze, fc, dt) in enumerate(zip(
            tt.tolist(), tr.z_true_mm.tolist(), tr.v_true_mm_s.tolist(),
            tr.a_true_mm_s2.tolist(), tr.z_encoder_mm.tolist(), tr.contact_force_n.tolist(),
            tr.depth_true_mm.tolist(), strict=True)):
        t_msg.seq, t_msg.source_time_ns, t_msg.recv_time_ns = k, t_, t_
        t_msg.z_true_mm, t_msg.v_true_mm_s, t_msg.a_true_mm_s2 = zt, vt, at
        t_msg.z_encoder_mm, t_msg.contact_force_n, t_msg.depth_true_mm = ze, fc, dt
        out.append((t_, 3, k_tr, t_msg.SerializeToString()))
    ep = pb.SimClock(seq=1, source_time_ns=epoch_ns, recv_time_ns=epoch_ns, epoch_ns=epoch_ns)
    out.append((epoch_ns, 4, key(SIM_EPOCH), ep.SerializeToString()))
    out.sort(key=lambda x: (x[0], x[1]))
    return [Recorded(topic, lt, data) for lt, _, topic, data in out]


@dataclass
class _Refs:
    """The instruments' samples: what ``SimSession`` keeps, and the messages a file gets."""

    depth: tuple[IntArray, FloatArray]
    accel: tuple[IntArray, FloatArray]
    _depth_cols: tuple[Any, ...]
    _accel_cols: tuple[Any, ...]
    key_depth: str
    key_accel: str

    def accel_chunk(self) -> AccelChunk:
        """The accelerometer's readings as the node takes them (what ``accel_ingest`` sends)."""
        i, _, rr, ts, ax, ay, az = self._accel_cols
        return AccelChunk(np.asarray(i, np.int64), np.asarray(ts, np.float64),
                          np.asarray(rr, np.int64), np.column_stack((ax, ay, az)))

    def messages(self) -> list[Recorded]:
        out: list[Recorded] = []
        m = pb.RefDepth()
        for i, s, rr, x, a, b in zip(*self._depth_cols, strict=True):
            m.seq, m.source_time_ns, m.recv_time_ns = i, s, rr
            m.displacement_mm, m.head_a_mm, m.head_b_mm = x, a, b
            out.append(Recorded(self.key_depth, rr, m.SerializeToString()))
        ma = pb.RefAccel()
        for i, s, rr, ts, ax, ay, az in zip(*self._accel_cols, strict=True):
            ma.seq, ma.source_time_ns, ma.recv_time_ns, ma.timestamp_ms = i, s, rr, ts
            ma.ax_g, ma.ay_g, ma.az_g = ax, ay, az
            out.append(Recorded(self.key_accel, rr, ma.SerializeToString()))
        out.sort(key=lambda x: x.log_time)
        return out


def _reference_messages(model: CellModel, dur: float, epoch_ns: int, seed: int, links: Links,
                        cfg: PipelineConfig) -> _Refs:
    """``ref/depth`` and ``ref/accel``: the instruments' samples on their clocks, received on the
    host's."""
    d = model.ref_depth_arrays(dur)
    rd = links.host(links.itf.receive(epoch_ns + np.rint(d.t_s * 1e9).astype(np.int64),
                                      _rng(seed, "itf")), epoch_ns)
    sd = epoch_ns + np.rint(d.t_dev_s * 1e9).astype(np.int64)
    acc = model.ref_accel_arrays(dur)
    ra = links.host(links.acc.receive(epoch_ns + np.rint(acc.t_s * 1e9).astype(np.int64),
                                      _rng(seed, "acc")), epoch_ns)
    sa = epoch_ns + np.rint(acc.timestamp_ms * 1e6).astype(np.int64)
    g = acc.accel_g
    return _Refs((rd, np.asarray(d.displacement_mm, dtype=np.float64)),
                 (ra, np.asarray(g[:, 2], dtype=np.float64)),
                 (d.i.tolist(), sd.tolist(), rd.tolist(), d.displacement_mm.tolist(),
                  d.head_a_mm.tolist(), d.head_b_mm.tolist()),
                 (acc.i.tolist(), sa.tolist(), ra.tolist(), acc.timestamp_ms.tolist(),
                  g[:, 0].tolist(), g[:, 1].tolist(), g[:, 2].tolist()),
                 cfg.key(REF_DEPTH), cfg.key(REF_ACCEL))


def _merged(a: list[Recorded], b: list[Recorded]) -> list[Recorded]:
    """Two log-ordered lists as one (ties: ``a`` first)."""
    lt = np.array([r.log_time for r in a] + [r.log_time for r in b], dtype=np.int64)
    order = np.argsort(lt, kind="stable")
    both = a + b
    return [both[i] for i in order.tolist()]


# --------------------------------------------------------------------------- simulate
@dataclass
class SimulateResult:
    output: str | None
    case: str
    seed: int
    duration_s: float
    messages: dict[str, int]
    result: NodeResult
    session: SimSession


def case_session(case: str, seed: int, cfg: PipelineConfig) -> CellParams:
    """The simulated cell params of a named case (other fields from the pipeline's ``sim``)."""
    base = CellParams.model_validate({**cfg.sim, "seed": seed})
    return case_params(case, base)


def simulate(params: CellParams, cfg: PipelineConfig, st: NodeSettings, *,
             output: str | Path | None = None, case: str = "", links: Links | None = None,
             compression: str = "zstd") -> SimulateResult:
    """Simulate a session, run the node, optionally write the recording (module docstring)."""
    links = links or Links()
    node = ProcessingNode(st)
    width = node_window_ns(st)
    if output is None:
        sess = simulate_session(params, cfg, links=links, with_raw=False)
        res = collect(st, node, run_windows(node, sess.inputs.windows(width)),
                      sess.inputs.pose)
    else:
        meta = {
            "pipeline": {"config_json": recorded_config_json(with_sim(cfg, params)),
                         "recorder_output": str(output)},
            "node": {"json": json.dumps(st.describe(), sort_keys=True)},
            "simulate": {"json": json.dumps({"case": case, "seed": params.seed,
                                             "links": links.describe(),
                                             "epoch_ns": SIM_EPOCH_NS}, sort_keys=True)},
        }
        if cfg.compensator.calibration is not None:  # the file, as a live run records it
            from loadcomp.recording.recorder import calibration_metadata  # (imports the bus)

            meta["calibration"] = calibration_metadata(cfg)
        # the file written in a second process (the same bytes), started first: its start-up
        # overlaps the physics, its compression the node
        with WriterProcess(output, compression=compression) as w:
            sess = simulate_session(params, cfg, links=links, with_raw=True)
            for name, data in meta.items():
                w.metadata(name, data)
            sw = SessionWriter(w, cfg.cell)
            take = sess.raw_until()

            def written() -> Iterator[list[Output]]:
                for win in sess.inputs.windows(width):
                    o = feed(node, win)
                    sw.write(take(win.end_ns), o)
                    yield o
                last = node.finish()
                sw.write(take(None), last)
                yield last

            res = collect(st, node, written(), sess.inputs.pose)
    counts: dict[str, int] = {}
    for r in sess.raw:
        counts[r.topic] = counts.get(r.topic, 0) + 1
    return SimulateResult(None if output is None else str(output), case, params.seed,
                          sess.duration_s, counts, res, sess)


__all__ = ["SIM_EPOCH_NS", "LinkModel", "Links", "SimSession", "SimulateResult", "case_session",
           "simulate", "simulate_session"]
