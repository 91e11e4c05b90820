"""robot_sim: a simulated IRC5 — EGM position stream (UDP) and Robot Web Services 1.0 (HTTP).

Streams ``EgmRobot`` at the EGM cycle to the ingest's address, serves the RAPID test variables over
RWS with digest authentication, and publishes the ground truth on ``<cell>/sim/truth``. The physics
(and so every number) comes from :class:`loadcomp.physics.CellModel`, evaluated at the sim time
``t = now − epoch``.
"""

from __future__ import annotations

import logging
import socket
import sys
import time

from loadcomp.config import PipelineConfig
from loadcomp.egm import RobotFrame, encode_robot
from loadcomp.physics import CellModel, EgmSample, TestStatus
from loadcomp.proto import loadcomp_pb2 as pb
from loadcomp.rws_server import ControllerState, RwsServer, RwsServerConfig
from loadcomp.service import Service, mono_ns, run_service, wall_ns
from loadcomp.topics import TRUTH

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
    return RobotFrame(
        seqno=seqno,
        tm_ms=tm_ms,
        time_ns=epoch_ns + round(s.t_s * 1e9),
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
    )


def truth_message(s: EgmSample, epoch_ns: int) -> pb.Truth:
    t = s.truth
    t_ns = epoch_ns + round(t.t_s * 1e9)
    return pb.Truth(
        seq=s.k, source_time_ns=t_ns, recv_time_ns=t_ns, z_true_mm=t.z_true_mm,
        v_true_mm_s=t.v_true_mm_s, a_true_mm_s2=t.a_true_mm_s2, z_encoder_mm=t.z_encoder_mm,
        contact_force_n=t.contact_force_n, depth_true_mm=t.depth_true_mm,
    )


def body(svc: Service) -> None:
    cfg = svc.cfg
    model = CellModel(cfg.sim)
    egm = model.egm_stream()
    names = cfg.rws_supervisor.rapid
    state = ControllerState()
    for name, lit in rapid_literals(cfg, model.test_status(0.0)).items():
        state.set(names.task, names.module, name, lit)
    rws = RwsServer(
        cfg.robot.host, cfg.robot.rws_port, state,
        RwsServerConfig(user=cfg.robot.rws_user, password=cfg.robot.rws_password()),
    ).start()
    log.info("RWS on http://%s:%d", cfg.robot.host, rws.port)
    dest_host = cfg.egm_ingest.bind_host if cfg.egm_ingest.bind_host != "0.0.0.0" else "127.0.0.1"
    dest = (dest_host, cfg.egm_ingest.port)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind((cfg.robot.host, 0))
    truth_pub = svc.publisher(TRUTH, type_name="loadcomp.Truth")
    boot_mono = mono_ns()
    epoch_ns = svc.sim_epoch_ns()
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
            tm_ms = (mono_ns() - boot_mono) // 1_000_000
            payload = encode_robot(frame(s, s.k + 1, tm_ms, epoch_ns, status.running))
            try:
                sock.sendto(payload, dest)
                svc.diag.published += 1
            except OSError as err:
                svc.diag.error(f"sendto {dest}: {err}")
            truth_pub.put(truth_message(s, epoch_ns))
            svc.publish_diag()
    finally:
        sock.close()
        rws.stop()


def main(argv: list[str] | None = None) -> int:
    return run_service("robot_sim", body, argv)


if __name__ == "__main__":
    sys.exit(main())
