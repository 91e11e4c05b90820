"""netft_ingest: ATI Net F/T RDT records (UDP) → ``<cell>/ft/wrench``.

Reads the calibration from the box's ``netftapi2.xml`` (or the config), starts real-time streaming
(sample count 0), re-sends the start command when the stream falls silent, sends stop on shutdown.
"""

from __future__ import annotations

import logging
import sys

import requests

from loadcomp.config import PipelineConfig
from loadcomp.ingest import RdtIngestCore
from loadcomp.netft_xml import NetFtCalibration, NetFtConfigError, parse_netftapi2
from loadcomp.rdt import CMD_START_REALTIME, CMD_STOP, pack_request
from loadcomp.service import Service, mono_ns, run_service, wall_ns
from loadcomp.topics import WRENCH
from loadcomp.udp import bind_udp

log = logging.getLogger("loadcomp")


def read_calibration(cfg: PipelineConfig, svc: Service) -> NetFtCalibration:
    """The box's counts per force/torque: config overrides, else ``GET /netftapi2.xml``."""
    st, box = cfg.netft_ingest, cfg.netft
    if st.counts_per_force and st.counts_per_torque:
        return NetFtCalibration(st.counts_per_force, st.counts_per_torque)
    if box.http_port == 0:
        raise NetFtConfigError(
            "netft.http_port is 0 (no web server): set netft_ingest.counts_per_force and "
            "counts_per_torque"
        )
    url = f"http://{box.host}:{box.http_port}/netftapi2.xml"
    while not svc.stopping:
        try:
            res = requests.get(url, timeout=1.0)
            res.raise_for_status()
            return parse_netftapi2(res.text)
        except requests.RequestException as err:
            svc.diag.error(f"GET {url}: {type(err).__name__}")
            log.warning("waiting for %s (%s)", url, type(err).__name__)
            svc.wait(0.2)
    raise SystemExit(0)


def body(svc: Service) -> None:
    cfg = svc.cfg
    st, box = cfg.netft_ingest, cfg.netft
    sock = bind_udp(st.bind_host, st.local_port, timeout_s=0.005)
    pub = svc.publisher(WRENCH, type_name="loadcomp.Wrench")
    svc.ready()  # up and bound; the box's calibration page may come later (it is polled)
    cal = read_calibration(cfg, svc)
    log.info("calibration: %g counts/%s, %g counts/%s", cal.counts_per_force, cal.force_unit,
             cal.counts_per_torque, cal.torque_unit)
    core = RdtIngestCore(cal, st.force_axis, st.force_sign, int(st.restart_after_ms * 1e6))
    core.diag.last_error = svc.diag.last_error
    svc.diag = core.diag
    box_addr = (box.host, box.rdt_port)
    restart_ns = int(st.restart_after_ms * 1e6)

    def start() -> None:
        core.restarted()
        sock.sendto(pack_request(CMD_START_REALTIME, 0), box_addr)

    start()
    last_start = mono_ns()
    core.diag.extra["start_commands"] = 1
    try:
        while not svc.stopping:
            try:
                data, addr = sock.recvfrom(2048)
            except TimeoutError:
                now = mono_ns()
                core.watch.poll(now)
                last = core.watch.last_ns if core.watch.last_ns is not None else last_start
                if now - max(last, last_start) > restart_ns:
                    start()
                    last_start = now
                    core.diag.extra["start_commands"] += 1
                svc.publish_diag()
                continue
            except OSError as err:  # e.g. ICMP port unreachable while the box is down
                core.diag.error(f"recvfrom: {err}")
                svc.wait(0.01)
                continue
            t_wall, t_mono = wall_ns(), mono_ns()
            if addr[0] != box.host:
                core.diag.rejected += 1
                continue
            w = core.on_datagram(data, addr[0], t_wall, t_mono)
            if w is not None:
                pub.put(w)
                core.diag.published += 1
            svc.publish_diag()
    finally:
        try:
            sock.sendto(pack_request(CMD_STOP, 0), box_addr)
        finally:
            sock.close()


def main(argv: list[str] | None = None) -> int:
    return run_service("netft_ingest", body, argv)


if __name__ == "__main__":
    sys.exit(main())
