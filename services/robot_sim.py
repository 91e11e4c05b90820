"""robot_sim: a simulated IRC5 — EGM position stream (UDP) and Robot Web Services (HTTP/HTTPS).

Streams ``EgmRobot`` every EGM cycle to ``egm_ingest.bind_host:port`` (from ``robot.host``), serves
the RAPID test variables over RWS 1.0 (digest) or 2.0 (``robot.rws_version: 2``: HTTPS with
``robot_sim.rws_tls_cert``/``rws_tls_key``, basic auth), publishes the ground truth on
``<cell>/sim/truth`` and the lab's interferometer on the tool (stamped with the instrument's own
clock; received now): each EGM cycle's samples in one ``<cell>/ref/depths`` batch, recorded as
``<cell>/ref/depth`` per sample. The tool's accelerometer is a service of its own,
as on the real cell (``services/accel_ingest.py``, ``accel_ingest.source: sim``). The physics
(and so every number) comes from
:class:`loadcomp.sim.CellModel` on the sim's true time ``t = now − epoch``; the EGM header times
count the controller's own clock.

- EGM seqno of cycle k is ``(robot_sim.start_seqno + k) mod 2^32`` (a start near 2^32 crosses the
  wrap); header ``tm`` is the controller's ms clock at that cycle,
  ``TM_AT_CYCLE_0_MS + k·egm_period`` (:func:`loadcomp.protocols.egm.cycle_tm_ms`), so it steps
  by the cycle (4 ms), whatever the send jitter. A restarted simulator with the same
  ``--epoch-ns`` resumes the timeline at the current cycle, so the cycles it was down for are a
  seqno gap.
- ``robot_sim.faults``: drop a seeded fraction of datagrams (decided per seqno by
  :func:`loadcomp.protocols.udp.drop_decision`); ``diag.dropped`` counts them,
  ``extra.dropped_head`` /
  ``dropped_tail`` the ones before the first / after the last datagram actually sent.
- ``robot_sim.rws_delay_s`` (slow controller), ``rws_max_sessions`` (session pool).
RWS counters in ``extra``: rws_requests, rws_logins, rws_sessions, rws_auth_failures,
rws_session_limit.
"""

from __future__ import annotations

import logging
import math
import socket
import sys
import time

from loadcomp.proto import loadcomp_pb2 as pb
from loadcomp.protocols.egm import RobotFrame, cycle_tm_ms, encode_robot
from loadcomp.protocols.rws_server import ControllerState, RwsServer, RwsServerConfig
from loadcomp.protocols.udp import DropFilter
from loadcomp.runtime.config import PipelineConfig
from loadcomp.runtime.service import Service, run_service, wall_ns
from loadcomp.runtime.topics import REF_DEPTHS, TRUTH
from loadcomp.sim import CellModel, EgmSample, TestStatus, cell_params
from loadcomp.sim.controller import TM_AT_CYCLE_0_MS
from loadcomp.sim.model import RefStream
from loadcomp.sim.trajectory import STREAM_CACHE_S

log = logging.getLogger("loadcomp")

def rapid_literals(cfg: PipelineConfig, st: TestStatus) -> dict[str, str]:
    """The RAPID variables the test program keeps, as RAPID literals."""
    names = cfg.rws_supervisor.rapid
    return {
        names.running: "TRUE" if st.running else "FALSE",
        names.depth: f"{st.depth_mm:g}",
        names.rate: f"{st.rate_cpm:g}",
        names.count: str(st.count),
        names.step: str(st.step),
    }


def frame(s: EgmSample, seqno: int, tm_ms: int, epoch_ns: int, running: bool) -> RobotFrame:
    """The EgmRobot message of cycle ``s``: times on the controller's clock."""
    return RobotFrame(
        seqno=seqno,
        tm_ms=tm_ms,
        time_ns=epoch_ns + round(s.t_ctrl_s * 1e9),
        x_mm=s.x_mm,
        y_mm=s.y_mm,
        z_mm=s.z_mm,
        planned_x_mm=s.x_mm,
        planned_y_mm=s.y_mm,
        planned_z_mm=s.planned_z_mm,
        joints_deg=s.joints_deg,
        planned_joints_deg=s.joints_deg,
        rapid_running=True,
        mci_running=running,
        move_index=s.k,
    )


def truth_message(s: EgmSample, epoch_ns: int) -> pb.Truth:
    t = s.truth
    t_ns = epoch_ns + round(t.t_s * 1e9)
    return pb.Truth(
        seq=s.k, source_time_ns=t_ns, recv_time_ns=t_ns, z_true_mm=t.z_true_mm,
        v_true_mm_s=t.v_true_mm_s, a_true_mm_s2=t.a_true_mm_s2, z_encoder_mm=t.z_encoder_mm,
        contact_force_n=t.contact_force_n, depth_true_mm=t.depth_true_mm,
    )


def depth_batch(itf: RefStream, until_s: float, epoch_ns: int) -> pb.RefDepthBatch:
    """Every interferometer sample taken up to true time ``until_s``, in one bus message (the
    recorder and the bridge split it into ``ref/depth`` per sample), received now."""
    batch = pb.RefDepthBatch()
    now = wall_ns()
    while itf.peek_t_s() <= until_s:
        i, t_dev, v = itf.next()
        batch.samples.add(seq=i, source_time_ns=epoch_ns + round(t_dev * 1e9),
                          recv_time_ns=now, displacement_mm=v[0], head_a_mm=v[1],
                          head_b_mm=v[2])
    return batch


def make_rws(cfg: PipelineConfig, state: ControllerState) -> RwsServer:
    """The RWS server of the configured version (2: HTTPS with the configured cert and key)."""
    sim, robot = cfg.robot_sim, cfg.robot
    tls = None
    if robot.rws_version == 2:
        if sim.rws_tls_cert is None or sim.rws_tls_key is None:
            raise SystemExit("robot.rws_version 2 needs robot_sim.rws_tls_cert and rws_tls_key")
        tls = (sim.rws_tls_cert, sim.rws_tls_key)
    server_cfg = RwsServerConfig(
        user=robot.rws_user, password=robot.rws_password(simulated=True).value,
        max_sessions=sim.rws_max_sessions,
        version=robot.rws_version, delay_s=sim.rws_delay_s, tls=tls,
    )
    return RwsServer(robot.host, robot.rws_port, state, server_cfg)


def body(svc: Service) -> None:
    cfg = svc.cfg
    sim = cfg.robot_sim
    cell = cell_params(cfg)
    model = CellModel(cell, cache_s=STREAM_CACHE_S)
    egm = model.egm_stream()
    names = cfg.rws_supervisor.rapid
    state = ControllerState()
    for name, lit in rapid_literals(cfg, model.test_status(0.0)).items():
        state.set(names.task, names.module, name, lit)
    try:
        rws = make_rws(cfg, state).start()
    except OSError as err:
        log.error("cannot serve RWS on %s:%d: %s", cfg.robot.host, cfg.robot.rws_port, err)
        raise SystemExit(1) from None
    scheme = "https" if cfg.robot.rws_version == 2 else "http"
    log.info("RWS %d.0 on %s://%s:%d", cfg.robot.rws_version, scheme, cfg.robot.host, rws.port)
    ingest = cfg.egm_ingest
    dest = (ingest.bind_host if ingest.bind_host != "0.0.0.0" else "127.0.0.1", ingest.port)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind((cfg.robot.host, 0))
    drops = DropFilter(sim.faults.drop_fraction, sim.faults.seed)
    truth_pub = svc.publisher(TRUTH, type_name="loadcomp.Truth")
    depth_pub = svc.publisher(REF_DEPTHS, type_name="loadcomp.RefDepthBatch")
    itf = model.ref_stream("depth")
    egm.next()  # warm up (first block) before the timeline starts
    epoch_ns = svc.sim_epoch_ns()
    period_ns = round(cell.egm_period_s * 1e9)
    now_s = (wall_ns() - epoch_ns) / 1e9  # resume the timeline: the cycle due now
    egm.k = max(0, math.floor(model.ctrl.clock.device_scalar(now_s) / cell.egm_period_s))
    while itf.peek_t_s() < now_s:  # the interferometer resumes too (earlier samples never sent)
        itf.next()
    log.info("EGM to udp %s:%d from cycle %d (seqno %d)", *dest, egm.k,
             (sim.start_seqno + egm.k) % (1 << 32))
    d = svc.diag
    d.extra["first_seq"] = (sim.start_seqno + egm.k) % (1 << 32)
    svc.ready()
    last_literals: dict[str, str] = {}
    try:
        while not svc.stopping:
            s = egm.next()
            delay = (epoch_ns + s.t_s * 1e9 - wall_ns()) / 1e9
            if delay > 0:
                time.sleep(delay)
            status = model.test_status(s.t_s)
            literals = rapid_literals(cfg, status)
            if literals != last_literals:
                for name, lit in literals.items():
                    state.set(names.task, names.module, name, lit)
                last_literals = literals
            seqno = (sim.start_seqno + s.k) % (1 << 32)
            d.extra["last_seq"] = seqno
            if drops.drops(seqno):
                d.dropped = drops.dropped
            else:
                tm_ms = cycle_tm_ms(s.k, period_ns, TM_AT_CYCLE_0_MS)
                payload = encode_robot(frame(s, seqno, tm_ms, epoch_ns, status.running))
                try:
                    sock.sendto(payload, dest)
                    d.published += 1
                except OSError as err:
                    d.error(f"sendto {dest}: {err}")
            truth_pub.put(truth_message(s, epoch_ns))
            depths = depth_batch(itf, s.truth.t_s, epoch_ns)
            if depths.samples:
                depth_pub.put(depths)
                d.extra["ref_samples"] = d.extra.get("ref_samples", 0) + len(depths.samples)
            _rws_counters(svc, rws, drops)
            svc.publish_diag()
    finally:
        _rws_counters(svc, rws, drops)
        sock.close()
        rws.stop()


def _rws_counters(svc: Service, rws: RwsServer, drops: DropFilter) -> None:
    st, x = rws.stats, svc.diag.extra
    x["rws_requests"], x["rws_logins"], x["rws_sessions"] = st.requests, st.logins, st.sessions
    x["rws_auth_failures"], x["rws_session_limit"] = st.auth_failures, st.session_limit
    x["dropped_head"], x["dropped_tail"] = drops.head, drops.tail
    svc.diag.dropped = drops.dropped


def main(argv: list[str] | None = None) -> int:
    return run_service("robot_sim", body, argv)


if __name__ == "__main__":
    sys.exit(main())
