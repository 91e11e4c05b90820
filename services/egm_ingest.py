"""egm_ingest: EgmRobot datagrams (UDP) → ``<cell>/robot/pose``.

Drains the socket continuously (UDP does not wait for the reader), stamps each datagram with the host
receive time at once, and publishes a Pose per datagram; garbage is counted on ``<cell>/diag/egm_ingest``.
"""

from __future__ import annotations

import logging
import sys

from loadcomp.ingest import EgmIngestCore
from loadcomp.service import Service, mono_ns, run_service, wall_ns
from loadcomp.topics import POSE
from loadcomp.udp import bind_udp

log = logging.getLogger("loadcomp")


def body(svc: Service) -> None:
    st = svc.cfg.egm_ingest
    core = EgmIngestCore(st.robot_address, int(st.stale_ms * 1e6))
    svc.diag = core.diag
    pub = svc.publisher(POSE, type_name="loadcomp.Pose")
    sock = bind_udp(st.bind_host, st.port, timeout_s=0.01)
    log.info("listening for EGM on udp %s:%d", st.bind_host, st.port)
    svc.ready()
    try:
        while not svc.stopping:
            try:
                data, addr = sock.recvfrom(65535)
            except TimeoutError:
                if core.watch.poll(mono_ns()):
                    log.warning("EGM stream stale (no datagram for %.0f ms)", st.stale_ms)
                    svc.publish_diag(force=True)
                svc.publish_diag()
                continue
            except OSError as err:
                core.diag.error(f"recvfrom: {err}")
                continue
            t_wall, t_mono = wall_ns(), mono_ns()
            pose = core.on_datagram(data, addr[0], t_wall, t_mono)
            if pose is not None:
                pub.put(pose)
                core.diag.published += 1
            if core.watch.poll(t_mono):
                svc.publish_diag(force=True)
            svc.publish_diag()
    finally:
        sock.close()


def main(argv: list[str] | None = None) -> int:
    return run_service("egm_ingest", body, argv)


if __name__ == "__main__":
    sys.exit(main())

