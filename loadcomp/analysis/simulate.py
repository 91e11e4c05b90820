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
- RWS: the supervisor's poller (:class:`loadcomp.protocols.supervision.Poller` / ``TestTracker``,
the live
  code) at ``poll_hz`` with a random phase, each request taking ``rws_request_s`` + jitter; a
  TestState is stamped when its poll completes.
- ``sim/truth`` at every EGM cycle (k·T on the host clock), ``sim/epoch`` once.

The node (:func:`loadcomp.processing.node.run_batch`) then adds ``estimate/*``, ``force/*`` and
``peak/*``,
and everything is written with :class:`loadcomp.recording.replay.FastWriter` (log time = receive
time),
plus metadata: ``pipeline`` (the config, as the recorder writes it), ``node`` (the node's
settings) and ``simulate`` (case, seed, link model).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from google.protobuf.descriptor import Descriptor
from google.protobuf.message import Message
from numpy.typing import NDArray

from loadcomp.processing.node import (
    BatchResult,
    InputStreams,
    NodeSettings,
    PoseColumns,
    ProcessingNode,
    TruthColumns,
    WrenchColumns,
    run_batch,
)
from loadcomp.proto import loadcomp_pb2 as pb
from loadcomp.recording.replay import (
    ChannelColumns,
    ColumnCodec,
    FastWriter,
    Part,
    SourceFile,
    channel_records,
    is_derived,
    merged_order,
    raw_records,
)
from loadcomp.runtime.config import PipelineConfig
from loadcomp.runtime.topics import (
    ESTIMATE,
    FORCE,
    PEAK,
    POSE,
    REF_ACCEL,
    REF_DEPTH,
    SIM_EPOCH,
    TEST_STATE,
    TRUTH,
    WRENCH,
)
from loadcomp.sim import CellModel, CellParams, case_params
from loadcomp.sim.params import with_sim

IntArray = NDArray[np.int64]
FloatArray = NDArray[np.float64]

SIM_EPOCH_NS = 1_767_225_600_000_000_000
"""Time zero of simulated sessions: 2026-01-01T00:00:00Z (fixed, so outputs are reproducible)."""
MONO_OFFSET_NS = 1_767_000_000_000_000_000
"""Host CLOCK_MONOTONIC = wall − this (a host booted a few days before the epoch)."""
ROBOT_BOOT_NS = 12_345_000_000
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


# --------------------------------------------------------------------------- raw streams
def _channel(topic: str, descriptor: Descriptor, n: int, columns: dict[str, Any],
             log_time: IntArray) -> ChannelColumns:
    buf, offs = ColumnCodec(descriptor).encode_bytes(n, columns)
    return ChannelColumns.from_payloads(topic, descriptor.full_name, log_time, buf, offs)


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


def simulate_channels(params: CellParams, cfg: PipelineConfig, *, links: Links | None = None,
                      epoch_ns: int = SIM_EPOCH_NS, duration_s: float | None = None
                      ) -> dict[str, ChannelColumns]:
    """The raw channels of a simulated session (module docstring), keyed by topic."""
    links = links or Links()
    model = CellModel(params)
    dur = model.timeline_s if duration_s is None else duration_s
    egm = model.egm_arrays(dur)
    ft = model.ft_arrays(duration_s=dur)
    seed = params.seed
    key = cfg.key
    n = len(egm)
    # --- EGM → Pose (what EgmIngestCore makes of robot_sim's frames)
    send_ns = epoch_ns + np.rint(egm.t_s * 1e9).astype(np.int64)  # true time
    fb_ns = epoch_ns + np.rint(model.ctrl.clock.device(egm.t_s) * 1e9).astype(np.int64)
    src = (fb_ns // 1000) * 1000  # (sec, usec) on the wire: the controller's clock
    recv = links.host(links.egm.receive(send_ns, _rng(seed, "egm")), epoch_ns)
    tm = ((fb_ns - epoch_ns + ROBOT_BOOT_NS) // 1_000_000) % (1 << 32)
    joints = np.ascontiguousarray(egm.joints_deg, dtype=np.float64)
    pose_cols: dict[str, Any] = {
        "seq": egm.k + 1, "source_time_ns": src, "recv_time_ns": recv,
        "recv_mono_ns": recv - MONO_OFFSET_NS, "robot_tm_ms": tm, "x_mm": egm.x_mm,
        "y_mm": egm.y_mm, "z_mm": egm.z_mm, "qw": np.zeros(n), "qx": np.zeros(n),
        "qy": np.ones(n), "qz": np.zeros(n), "planned_x_mm": egm.x_mm,
        "planned_y_mm": egm.y_mm, "planned_z_mm": egm.planned_z_mm, "joints_deg": joints,
        "planned_joints_deg": joints, "motors_on": np.ones(n, bool),
        "rapid_running": np.ones(n, bool)}
    chans = {key(POSE): _channel(key(POSE), pb.Pose.DESCRIPTOR, n, pose_cols, recv)}
    # --- RDT → Wrench (RdtIngestCore with the box's calibration)
    from loadcomp.protocols.netft_xml import NetFtCalibration

    cal = NetFtCalibration(params.counts_per_force, params.counts_per_torque)
    fs, tsc = cal.force_scale_n(), cal.torque_scale_nm()
    m = len(ft)
    t_ns = epoch_ns + np.rint(ft.t_sent_s * 1e9).astype(np.int64)
    ft_seq = ft.ft_sequence
    wrecv = links.host(links.netft.receive(t_ns, _rng(seed, "netft")), epoch_ns)
    c = ft.counts
    forces = c[:, :3] * fs
    axis = ("fx", "fy", "fz").index(cfg.netft_ingest.force_axis)
    status = ft.status
    w_cols: dict[str, Any] = {
        "seq": np.arange(1, m + 1, dtype=np.int64),
        "source_time_ns": ft_seq * 1_000_000_000 // FT_CLOCK_HZ, "recv_time_ns": wrecv,
        "recv_mono_ns": wrecv - MONO_OFFSET_NS, "ft_sequence": ft_seq, "status": status,
        "fx_n": forces[:, 0], "fy_n": forces[:, 1], "fz_n": forces[:, 2],
        "tx_nm": c[:, 3] * tsc, "ty_nm": c[:, 4] * tsc, "tz_nm": c[:, 5] * tsc,
        "force_n": cfg.netft_ingest.force_sign * forces[:, axis],
        "saturated": (status & 0x00020000) != 0, "error": (status & 0x80000000) != 0}
    chans[key(WRENCH)] = _channel(key(WRENCH), pb.Wrench.DESCRIPTOR, m, w_cols, wrecv)
    # --- RWS → TestState (the live poller and tracker)
    states = _test_states(model, cfg, epoch_ns, seed, links, dur)
    s_lt = np.array([s.recv_time_ns for s in states], dtype=np.int64)
    s_bytes = [s.SerializeToString() for s in states]
    chans[key(TEST_STATE)] = _bytes_channel(key(TEST_STATE), pb.TestState.DESCRIPTOR, s_bytes,
                                            s_lt)
    # --- truth (robot_sim publishes it at every EGM cycle, stamped with the sample time)
    tr = egm.truth
    tt = links.host(epoch_ns + np.rint(tr.t_s * 1e9).astype(np.int64), epoch_ns)
    t_cols = {"seq": egm.k, "source_time_ns": tt, "recv_time_ns": tt,
              "z_true_mm": tr.z_true_mm, "v_true_mm_s": tr.v_true_mm_s,
              "a_true_mm_s2": tr.a_true_mm_s2, "z_encoder_mm": tr.z_encoder_mm,
              "contact_force_n": tr.contact_force_n, "depth_true_mm": tr.depth_true_mm}
    chans[key(TRUTH)] = _channel(key(TRUTH), pb.Truth.DESCRIPTOR, n, t_cols, tt)
    chans.update(_reference_channels(model, dur, epoch_ns, seed, links, key))
    ep = pb.SimClock(seq=1, source_time_ns=epoch_ns, recv_time_ns=epoch_ns, epoch_ns=epoch_ns)
    chans[key(SIM_EPOCH)] = _bytes_channel(key(SIM_EPOCH), pb.SimClock.DESCRIPTOR,
                                           [ep.SerializeToString()],
                                           np.array([epoch_ns], dtype=np.int64))
    # file order = merged log order, ties in this channel order
    order_ch, order_row = merged_order(list(chans.values()))
    pos = np.arange(len(order_ch), dtype=np.int64)
    for i, ch in enumerate(chans.values()):
        sel = order_ch == i
        ch.file_pos[order_row[sel]] = pos[sel]
        ch.channel_id = i + 1
    return chans


def _reference_channels(model: CellModel, dur: float, epoch_ns: int, seed: int, links: Links,
                        key: Callable[..., str]) -> dict[str, ChannelColumns]:
    """``ref/depth`` and ``ref/accel``: the instruments' samples on their clocks, received on the
    host's."""
    out: dict[str, ChannelColumns] = {}
    d = model.ref_depth_arrays(dur)
    r = links.host(links.itf.receive(epoch_ns + np.rint(d.t_s * 1e9).astype(np.int64),
                                     _rng(seed, "itf")), epoch_ns)
    cols: dict[str, Any] = {"seq": d.i, "source_time_ns": epoch_ns + np.rint(
        d.t_dev_s * 1e9).astype(np.int64), "recv_time_ns": r,
        "displacement_mm": d.displacement_mm, "head_a_mm": d.head_a_mm,
        "head_b_mm": d.head_b_mm}
    out[key(REF_DEPTH)] = _channel(key(REF_DEPTH), pb.RefDepth.DESCRIPTOR, len(d), cols, r)
    a = model.ref_accel_arrays(dur)
    r = links.host(links.acc.receive(epoch_ns + np.rint(a.t_s * 1e9).astype(np.int64),
                                     _rng(seed, "acc")), epoch_ns)
    cols = {"seq": a.i, "source_time_ns": epoch_ns + np.rint(a.timestamp_ms * 1e6).astype(
        np.int64), "recv_time_ns": r, "timestamp_ms": a.timestamp_ms, "ax_g": a.accel_g[:, 0],
        "ay_g": a.accel_g[:, 1], "az_g": a.accel_g[:, 2]}
    out[key(REF_ACCEL)] = _channel(key(REF_ACCEL), pb.RefAccel.DESCRIPTOR, len(a), cols, r)
    return out


def _bytes_channel(topic: str, descriptor: Descriptor, payloads: Sequence[bytes],
                   log_time: IntArray) -> ChannelColumns:
    offs = np.zeros(len(payloads) + 1, dtype=np.int64)
    np.cumsum([len(p) for p in payloads], out=offs[1:])
    buf = np.frombuffer(b"".join(payloads), dtype=np.uint8).copy()
    return ChannelColumns.from_payloads(topic, descriptor.full_name, log_time, buf, offs)


# --------------------------------------------------------------------------- node inputs
def cell_of(chans: dict[str, ChannelColumns]) -> str:
    for t in chans:
        if t.endswith("/" + POSE):
            return t[: -len(POSE) - 1]
    return next(iter(chans)).split("/", 1)[0] if chans else "cell1"


def _find(chans: dict[str, ChannelColumns], rel: str) -> ChannelColumns | None:
    for t, c in chans.items():
        if t.split("/", 1)[-1] == rel:
            return c
    return None


def _empty(topic: str) -> ChannelColumns:
    z = np.zeros(0, dtype=np.int64)
    return ChannelColumns(topic, "", z, z, z, np.zeros(0, np.uint8), z, z, z)


def input_streams(chans: dict[str, ChannelColumns]) -> InputStreams:
    """Decode the node's inputs (pose, wrench, test state, truth) in log order."""
    pose = _find(chans, POSE) or _empty(POSE)
    wr = _find(chans, WRENCH) or _empty(WRENCH)
    stc = _find(chans, TEST_STATE) or _empty(TEST_STATE)
    tru = _find(chans, TRUTH)
    used = [pose, wr, stc] + ([tru] if tru is not None else [])
    order_ch, order_row = merged_order(used)
    log_idx = []
    for i, ch in enumerate(used):
        li = np.empty(len(ch), dtype=np.int64)
        sel = np.flatnonzero(order_ch == i)
        li[order_row[sel]] = sel
        log_idx.append(li)

    def sorted_by_log(ch: ChannelColumns, li: IntArray, names: list[str], desc: Descriptor
                      ) -> tuple[dict[str, NDArray[Any]], IntArray]:
        cols = ch.decode(desc, names)
        o = np.argsort(li, kind="stable")
        return {k: v[o] for k, v in cols.items()}, li[o]

    pc, pli = sorted_by_log(pose, log_idx[0], ["seq", "source_time_ns", "recv_time_ns", "z_mm"],
                            pb.Pose.DESCRIPTOR)
    wc, wli = sorted_by_log(wr, log_idx[1], ["seq", "source_time_ns", "recv_time_ns",
                                             "ft_sequence", "force_n", "gap_before"],
                            pb.Wrench.DESCRIPTOR)
    states = []
    for i in np.argsort(log_idx[2], kind="stable").tolist():
        m = pb.TestState()
        m.ParseFromString(stc.payload(i))
        states.append((int(log_idx[2][i]), m))
    truth = None
    if tru is not None:
        tc, tli = sorted_by_log(tru, log_idx[3], ["recv_time_ns", "contact_force_n"],
                                pb.Truth.DESCRIPTOR)
        truth = TruthColumns(tc["recv_time_ns"], tc["contact_force_n"], tli)
    return InputStreams(
        PoseColumns(pc["seq"], pc["source_time_ns"], pc["recv_time_ns"], pc["z_mm"], pli),
        WrenchColumns(wc["seq"], wc["source_time_ns"], wc["recv_time_ns"], wc["ft_sequence"],
                      wc["force_n"], wc["gap_before"], wli),
        truth, states)


def settings_from_metadata(meta: dict[str, dict[str, str]]) -> NodeSettings:
    """The node settings a recording was made with: its ``node`` record, else its pipeline."""
    if "node" in meta and "json" in meta["node"]:
        return NodeSettings.from_description(json.loads(meta["node"]["json"]))
    if "pipeline" in meta and "config_json" in meta["pipeline"]:
        cfg = PipelineConfig.model_validate_json(meta["pipeline"]["config_json"])
        return NodeSettings.from_config(cfg)
    return NodeSettings()


# --------------------------------------------------------------------------- outputs
@dataclass
class Shared:
    """Columns shared by several channels (the wrench or pose fields of forces/estimates),
    over all samples of the stream; parts are cached for the last row range asked."""

    codec: ColumnCodec
    columns: dict[str, Any]
    _key: tuple[int, int] | None = None
    _parts: dict[str, Part | None] = field(default_factory=dict)

    def parts(self, lo: int, hi: int) -> dict[str, Part | None]:
        if self._key != (lo, hi):
            self._key = (lo, hi)
            self._parts = {k: self.codec.part(k, hi - lo, v[lo:hi])
                           for k, v in self.columns.items()}
        return self._parts


@dataclass
class OutChannel:
    """One derived channel to write, log times sorted. Payloads come from ``own`` columns plus
    ``shared`` columns at ``rows``, or from ready ``buf``/``offsets`` (protobuf-serialized)."""

    topic: str
    descriptor: Descriptor
    log_time: IntArray
    own: dict[str, Any] | None = None
    shared: Shared | None = None
    rows: IntArray | None = None
    buf: NDArray[np.uint8] | None = None
    offsets: IntArray | None = None

    def __len__(self) -> int:
        return len(self.log_time)

    def parts(self, a: int, b: int) -> list[Part]:
        n = b - a
        if self.buf is not None and self.offsets is not None:
            o = self.offsets
            ln = np.diff(o[a:b + 1])
            w = int(ln.max()) if n else 0
            mat = np.zeros((n, w), dtype=np.uint8)
            mat[np.arange(w)[None, :] < ln[:, None]] = self.buf[o[a]:o[b]]
            return [Part(mat, ln)]
        codec = ColumnCodec(self.descriptor)
        own = self.own or {}
        sh: dict[str, Part | None] = {}
        rel: IntArray | None = None
        if self.shared is not None and self.rows is not None and n:
            r = self.rows[a:b]
            lo, hi = int(r.min()), int(r.max()) + 1
            sh = self.shared.parts(lo, hi)
            rel = r - lo
        out: list[Part] = []
        for f in codec.fields:
            if f.name in own:
                v = own[f.name]
                pt = codec.part(f.name, n, v[a:b] if isinstance(v, np.ndarray) else v)
            elif f.name in sh:
                sp = sh[f.name]
                pt = None if sp is None or rel is None else sp.rows(rel)
            else:
                continue
            if pt is not None:
                out.append(pt)
        return out


@dataclass
class Outputs:
    channels: list[OutChannel]
    peaks: dict[str, list[pb.Peak]]
    late_forces: dict[str, int] = field(default_factory=dict)


def batch_outputs(res: BatchResult, inp: InputStreams, chans: dict[str, ChannelColumns]
                  ) -> Outputs:
    """The node's batch result as channels to write (same messages as the streaming node)."""
    cell = cell_of(chans)
    p, w = inp.pose, inp.wrench
    chs: list[OutChannel] = []
    if res.estimates:
        e0 = next(iter(res.estimates.values()))
        n = len(e0.index)
        i = e0.index
        pose_sh = Shared(ColumnCodec(pb.Estimate.DESCRIPTOR), {
            "seq": p.seq[i], "source_time_ns": p.source_time_ns[i],
            "recv_time_ns": p.recv_time_ns[i], "time_ns": e0.time_ns, "z_corr_mm": e0.z_corr_mm})
        for name, e in res.estimates.items():
            own = {"estimator": name, "p_mm": e.p_mm, "v_mm_s": e.v_mm_s, "a_mm_s2": e.a_mm_s2,
                   "delay_s": np.full(n, e.delay_s), "causal": np.full(n, e.causal),
                   "late": e.late}
            chs.append(_channel_out(f"{cell}/{ESTIMATE}/{name}", pb.Estimate.DESCRIPTOR,
                                    p.recv_time_ns[i], own, pose_sh, np.arange(n)))
    if res.forces:
        wsh_cols = _force_shared(res, w)
        wsh = Shared(ColumnCodec(pb.Force.DESCRIPTOR), wsh_cols)
        for name, f in res.forces.items():
            own = {"estimator": name, "fz_comp_n": f.fz_comp_n, "a_mm_s2": f.a_mm_s2}
            chs.append(_channel_out(f"{cell}/{FORCE}/{name}", pb.Force.DESCRIPTOR,
                                    w.recv_time_ns[f.index], own, wsh, f.index))
    for name, pk in res.peaks.items():
        chs.append(_message_channel(f"{cell}/{PEAK}/{name}", pb.Peak.DESCRIPTOR, pk))
    return Outputs(chs, res.peaks, {n: 0 for n in res.forces})


def _force_shared(res: BatchResult, w: WrenchColumns) -> dict[str, Any]:
    """Per-wrench fields of the force messages (the same for every estimator)."""
    nw = len(w)
    cols: dict[str, Any] = {"seq": w.seq, "source_time_ns": w.source_time_ns,
                            "recv_time_ns": w.recv_time_ns, "time_ns": res.wrench_time_ns,
                            "fz_cal_n": res.f_cal_n}
    fm = res.f_cal_n.copy()
    m = np.zeros(nw)
    tared = np.zeros(nw, dtype=bool)
    for f in res.forces.values():  # every estimator has the same values at its samples
        fm[f.index] = f.fz_mes_n
        m[f.index] = f.m_tool_kg
        tared[f.index] = f.tared
    cols.update({"fz_mes_n": fm, "m_tool_kg": m, "tared": tared})
    return cols


def _channel_out(topic: str, desc: Descriptor, lt: IntArray, own: dict[str, Any],
                 shared: Shared, rows: IntArray) -> OutChannel:
    o = np.argsort(lt, kind="stable")
    if len(o) and not np.all(o[1:] > o[:-1]):
        own = {k: (v[o] if isinstance(v, np.ndarray) else v) for k, v in own.items()}
        lt, rows = lt[o], rows[o]
    return OutChannel(topic, desc, lt, own=own, shared=shared, rows=rows)


def _message_channel(topic: str, desc: Descriptor, msgs: Sequence[Message]) -> OutChannel:
    lt = np.array([m.recv_time_ns for m in msgs], dtype=np.int64)  # type: ignore[attr-defined]
    o = np.argsort(lt, kind="stable")
    payloads = [msgs[i].SerializeToString() for i in o.tolist()]
    offs = np.zeros(len(payloads) + 1, dtype=np.int64)
    np.cumsum([len(x) for x in payloads], out=offs[1:])
    return OutChannel(topic, desc, lt[o],
                      buf=np.frombuffer(b"".join(payloads), dtype=np.uint8).copy(),
                      offsets=offs)


def stream_outputs(chans: dict[str, ChannelColumns], st: NodeSettings,
                   progress: Callable[[float], None] | None = None) -> Outputs:
    """Run the streaming :class:`ProcessingNode` message by message in log order."""
    node = ProcessingNode(st)
    kinds = {POSE: ("pose", pb.Pose), WRENCH: ("wrench", pb.Wrench),
             TEST_STATE: ("state", pb.TestState), TRUTH: ("truth", pb.Truth)}
    used: list[tuple[ChannelColumns, str, type[Message]]] = []
    for rel, (kind, cls) in kinds.items():
        ch = _find(chans, rel)
        if ch is not None:
            used.append((ch, kind, cls))
    order_ch, order_row = merged_order([u[0] for u in used])
    handlers = {"pose": node.on_pose, "wrench": node.on_wrench,
                "state": node.on_test_state, "truth": node.on_truth}
    by_topic: dict[str, list[Message]] = {}
    cell = cell_of(chans)
    total = len(order_ch)
    subs = {"Estimate": ESTIMATE, "Force": FORCE, "Peak": PEAK}
    for k, (ci, ri) in enumerate(zip(order_ch.tolist(), order_row.tolist(), strict=True)):
        ch, kind, cls = used[ci]
        msg = cls()
        msg.ParseFromString(ch.payload(ri))
        for out in handlers[kind](msg):  # type: ignore[operator]
            name = out.estimator  # type: ignore[attr-defined]
            by_topic.setdefault(f"{cell}/{subs[out.DESCRIPTOR.name]}/{name}", []).append(out)
        if progress is not None and k % 200_000 == 0:
            progress(k / max(total, 1))
    channels = []
    names = [e.label for e in st.estimators]
    peaks: dict[str, list[pb.Peak]] = {}
    for sub, desc in ((ESTIMATE, pb.Estimate.DESCRIPTOR), (FORCE, pb.Force.DESCRIPTOR),
                      (PEAK, pb.Peak.DESCRIPTOR)):
        for name in names:
            msgs = by_topic.get(f"{cell}/{sub}/{name}", [])
            if sub == PEAK:
                peaks[name] = msgs  # type: ignore[assignment]
            channels.append(_message_channel(f"{cell}/{sub}/{name}", desc, msgs))
    late = {n: node.comp.matchers[n].late for n in names}
    return Outputs(channels, peaks, late)


# --------------------------------------------------------------------------- writing
RAW_SLICE = 200_000
"""Raw messages merged and written per slice (bounds the memory of a one-hour file)."""


def write_recording(output: str | Path, src: SourceFile | dict[str, ChannelColumns],
                    outputs: Outputs, *, metadata: dict[str, dict[str, str]],
                    compression: str = "zstd", window_s: float = 60.0,
                    progress: Callable[[float], None] | None = None) -> None:
    """Raw channels copied byte for byte (under their own channel ids; whole chunks when they
    hold nothing else) and the derived ones, by windows of log time."""
    chans = src.channels if isinstance(src, SourceFile) else src
    chunks = src.chunks if isinstance(src, SourceFile) else []
    w = FastWriter(output, compression=compression)
    raw = {t: c for t, c in chans.items() if not is_derived(t) and message_class(t) is not None}
    for t, c in sorted(raw.items(), key=lambda kv: kv[1].channel_id):
        cls = message_class(t)
        assert cls is not None
        w.channel(t, cls.DESCRIPTOR, c.channel_id or None)
    raw_ids = {c.channel_id for c in raw.values()}
    out_ids = [w.channel(oc.topic, oc.descriptor) for oc in outputs.channels]
    for name, data in sorted(metadata.items()):
        w.metadata(name, data)
    raw_list = list(raw.values())
    # raw data: whole chunks, or records merged from the columns
    plan: list[tuple[int, Any]] = []  # (start log time, action)
    if chunks:
        for ci, sc in enumerate(chunks):
            if sc.counts and set(sc.counts) <= raw_ids:
                plan.append((sc.start, ("copy", sc)))
            elif set(sc.counts) & raw_ids:
                plan.append((sc.start, ("chunk", ci)))
    else:
        oc_, orow = merged_order(raw_list)
        for a in range(0, len(oc_), RAW_SLICE):
            plan.append((int(raw_list[int(oc_[a])].log_time[int(orow[a])]),
                         ("slice", (a, min(a + RAW_SLICE, len(oc_))))))
    merged = merged_order(raw_list) if not chunks else None
    lts = [oc.log_time for oc in outputs.channels if len(oc)]
    t_lo = min([p_[0] for p_ in plan] + [int(x[0]) for x in lts], default=0)
    t_hi = max([int(x[-1]) for x in lts], default=t_lo)
    step = max(1, round(window_s * 1e9))
    nwin = max(1, (t_hi - t_lo) // step + 1)
    def encode(k: int) -> list[tuple[Any, ...]]:
        """The derived channels' records of window k (pure: runs in a worker thread)."""
        a_t = t_lo + k * step
        end = t_lo + (k + 1) * step if k + 1 < nwin else None
        out = []
        for cid, oc in zip(out_ids, outputs.channels, strict=True):
            lo = int(np.searchsorted(oc.log_time, a_t, side="left")) if k else 0
            hi = len(oc) if end is None else int(np.searchsorted(oc.log_time, end, side="left"))
            if hi > lo:
                seq = np.arange(lo + 1, hi + 1, dtype=np.int64)
                out.append(channel_records(cid, oc.log_time[lo:hi], oc.log_time[lo:hi], seq,
                                           oc.parts(lo, hi)))
        return out

    pi = 0
    with ThreadPoolExecutor(max_workers=1) as pool:
        nxt = pool.submit(encode, 0)
        for k in range(nwin):
            recs = nxt.result()
            if k + 1 < nwin:
                nxt = pool.submit(encode, k + 1)
            end = t_lo + (k + 1) * step if k + 1 < nwin else None
            while pi < len(plan) and (end is None or plan[pi][0] < end):
                _write_raw(w, plan[pi][1], raw_list, merged)
                pi += 1
            for r in recs:
                w.write_records(*r)
            if progress is not None:
                progress((k + 1) / nwin)
    w.finish()


def _write_raw(w: FastWriter, action: tuple[str, Any], raw_list: list[ChannelColumns],
               merged: tuple[IntArray, IntArray] | None) -> None:
    kind, arg = action
    if kind == "copy":
        w.copy_chunk(arg)
        return
    if kind == "chunk":
        sub = []
        for c in raw_list:
            ck = c.file_pos >> np.int64(32)
            a = int(np.searchsorted(ck, arg, side="left"))
            b = int(np.searchsorted(ck, arg, side="right"))
            sub.append(_rows(c, np.arange(a, b)))
    else:
        assert merged is not None
        a, b = arg
        oc_, orow = merged[0][a:b], merged[1][a:b]
        sub = [_rows(c, orow[oc_ == i]) for i, c in enumerate(raw_list)]
    sub = [c for c in sub if len(c)]
    if sub:
        recs, offs, lt, cids = raw_records(sub)
        w.write_records(recs, offs, lt, cids)


def _rows(c: ChannelColumns, r: IntArray) -> ChannelColumns:
    return ChannelColumns(c.topic, c.schema_name, c.log_time[r], c.publish_time[r],
                          c.sequence[r], c.buf, c.starts[r], c.ends[r], c.file_pos[r],
                          c.channel_id)


def message_class(topic: str) -> type[Message] | None:
    from loadcomp.runtime.topics import message_class as mc

    return mc(topic)


# --------------------------------------------------------------------------- simulate
@dataclass
class SimulateResult:
    output: str | None
    case: str
    seed: int
    duration_s: float
    messages: dict[str, int]
    result: BatchResult
    inputs: InputStreams
    channels: dict[str, ChannelColumns]


def case_session(case: str, seed: int, cfg: PipelineConfig) -> CellParams:
    """The simulated cell params of a named case (other fields from the pipeline's ``sim``)."""
    base = CellParams.model_validate({**cfg.sim, "seed": seed})
    return case_params(case, base)


def simulate(params: CellParams, cfg: PipelineConfig, st: NodeSettings, *,
             output: str | Path | None = None, case: str = "", links: Links | None = None,
             compression: str = "zstd") -> SimulateResult:
    """Simulate a session, run the node, optionally write the recording (module docstring)."""
    links = links or Links()
    chans = simulate_channels(params, cfg, links=links)
    inp = input_streams(chans)
    res = run_batch(inp, st)
    if output is not None:
        outs = batch_outputs(res, inp, chans)
        meta = {
            "pipeline": {"config_json": with_sim(cfg, params).model_dump_json(),
                         "recorder_output": str(output)},
            "node": {"json": json.dumps(st.describe(), sort_keys=True)},
            "simulate": {"json": json.dumps({"case": case, "seed": params.seed,
                                             "links": links.describe(),
                                             "epoch_ns": SIM_EPOCH_NS}, sort_keys=True)},
        }
        write_recording(output, chans, outs, metadata=meta, compression=compression)
    counts = {t: len(c) for t, c in chans.items()}
    dur = CellModel(params).timeline_s
    return SimulateResult(None if output is None else str(output), case, params.seed, dur,
                          counts, res, inp, chans)


__all__ = [
    "SIM_EPOCH_NS",
    "LinkModel",
    "Links",
    "OutChannel",
    "Outputs",
    "SimulateResult",
    "batch_outputs",
    "case_session",
    "input_streams",
    "settings_from_metadata",
    "simulate",
    "simulate_channels",
    "stream_outputs",
    "write_recording",
]

_ = math
