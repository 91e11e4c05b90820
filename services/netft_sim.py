"""netft_sim: a simulated ATI Net F/T box — RDT over UDP and ``/netftapi2.xml`` over HTTP.

Answers RDT requests from one client (a new client's command takes the stream over), streams 36-byte
records at the RDT rate while started, applies the software bias, and serves the calibration page.
The force comes from the same :class:`loadcomp.physics.CellModel` as the robot's motion, evaluated at
``t = now − epoch``.
"""

from __future__ import annotations

import logging
import socket
import sys
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

from loadcomp.netft_xml import NetFtCalibration, render_netftapi2
from loadcomp.physics import CellModel
from loadcomp.rdt import (
    CMD_SET_BIAS,
    CMD_START_BUFFERED,
    CMD_START_REALTIME,
    CMD_STOP,
    FT_CLOCK_HZ,
    MalformedRecord,
    pack_record,
    unpack_request,
)
from loadcomp.service import Service, run_service, wall_ns

log = logging.getLogger("loadcomp")


def xml_server(host: str, port: int, page: str) -> ThreadingHTTPServer:
    body = page.encode()

    class Handler(BaseHTTPRequestHandler):
        def log_message(self, format: str, *args: object) -> None:  # noqa: A002
            return

        def do_GET(self) -> None:  # noqa: N802
            if self.path.split("?")[0] != "/netftapi2.xml":
                self.send_error(404)
                return
            self.send_response(200)
            self.send_header("Content-Type", "text/xml")
            self.send_header("Content-Length", str(len(body)))
            self.end_headers()
            self.wfile.write(body)

    httpd = ThreadingHTTPServer((host, port), Handler)
    httpd.daemon_threads = True
    threading.Thread(target=httpd.serve_forever, name="netftapi2", daemon=True).start()
    return httpd


class RdtSession:
    """The box's streaming state: who gets records, how many are left, the sequence counter."""

    def __init__(self) -> None:
        self.client: tuple[str, int] | None = None
        self.remaining: int | None = None  # None = forever
        self.rdt_sequence = 0

    def command(self, data: bytes, addr: tuple[str, int]) -> int | None:
        """Apply a request; returns the command (or None for garbage)."""
        try:
            req = unpack_request(data)
        except MalformedRecord:
            return None
        if req.command in (CMD_START_REALTIME, CMD_START_BUFFERED):
            self.client = addr
            self.remaining = req.sample_count or None
            self.rdt_sequence = 0
        elif req.command == CMD_STOP:
            self.client = None
        return req.command


def body(svc: Service) -> None:
    cfg = svc.cfg
    p = cfg.sim
    model = CellModel(p)
    ft = model.ft_stream()
    cal = NetFtCalibration(p.counts_per_force, p.counts_per_torque, rdt_rate_hz=int(p.rdt_rate_hz),
                           product="Net F/T (loadcomp simulator)")
    httpd = xml_server(cfg.netft.host, cfg.netft.http_port, render_netftapi2(cal)) if cfg.netft.http_port else None
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind((cfg.netft.host, cfg.netft.rdt_port))
    sock.setblocking(False)
    session = RdtSession()
    log.info("RDT on udp %s:%d at %g Hz", cfg.netft.host, cfg.netft.rdt_port, p.rdt_rate_hz)
    epoch_ns = svc.sim_epoch_ns()
    svc.ready()
    try:
        while not svc.stopping:
            f = ft.next()
            delay = (epoch_ns + f.t_s * 1e9 - wall_ns()) / 1e9
            if delay > 0:
                time.sleep(delay)
            while True:
                try:
                    data, addr = sock.recvfrom(64)
                except (BlockingIOError, InterruptedError):
                    break
                except OSError:
                    break
                cmd = session.command(data, addr)
                if cmd is None:
                    svc.diag.malformed += 1
                    continue
                svc.diag.received += 1
                if cmd == CMD_SET_BIAS:
                    ft.bias()
            svc.publish_diag()
            if session.client is None:
                continue
            session.rdt_sequence += 1
            ft_seq = int(f.t_s * FT_CLOCK_HZ)
            try:
                sock.sendto(pack_record(session.rdt_sequence, ft_seq, f.status, f.counts), session.client)
                svc.diag.published += 1
            except OSError as err:
                svc.diag.error(f"sendto: {err}")
            if session.remaining is not None:
                session.remaining -= 1
                if session.remaining <= 0:
                    session.client = None
    finally:
        sock.close()
        if httpd is not None:
            httpd.shutdown()
            httpd.server_close()


def main(argv: list[str] | None = None) -> int:
    return run_service("netft_sim", body, argv)


if __name__ == "__main__":
    sys.exit(main())
