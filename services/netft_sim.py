"""netft_sim: a simulated ATI Net F/T box — RDT over UDP and ``/netftapi2.xml`` over HTTP.

RDT as ATI specifies it: requests of 8 bytes (``!HHI``: 0x1234, command, sample count); start
real-time streaming (0x0002, one 36-byte record per datagram), buffered streaming (0x0003,
``comrdtbsiz`` records per datagram), multi-unit (0x0004, served like real-time); the high-bit
forms (0x8002 + IPv4 + port) stream to that address; sample count 0 = until stopped; stop
(0x0000); reset threshold latch (0x0041); software bias (0x0042). The box answers the address and
port that sent the command and serves one client: a new start command takes the stream over, and
``rdt_sequence`` starts at 1 for every start. ``ft_sequence`` counts the box's internal 7 kHz
samples from the sim epoch on its own oscillator (``sim.ft_clock_error``), and a record leaves
the box ``sim.ft_latency_s`` after its sample. Garbage requests are counted as malformed and
ignored.

Its page says what it streams: ``comrdtrate``, ``comrdtbsiz``, ``setuserfilter`` (the simulated
filter) and ``cfgmr`` (the simulated full scale as the rating). The force comes from the same
:class:`loadcomp.sim.CellModel` as the robot's motion, evaluated at ``t = now − epoch``; a
restarted simulator with the same ``--epoch-ns`` resumes the timeline.
``netft_sim.faults``: drop a seeded fraction of records (decided per ft_sequence by
:func:`loadcomp.protocols.udp.drop_decision`); ``diag.dropped``, ``extra.dropped_tail`` (dropped
since the
last record sent in the current stream).
"""

from __future__ import annotations

import logging
import socket
import sys
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import scipy.linalg  # noqa: F401 - the sim's solvers: imported now, not at the first sample

from loadcomp.protocols.netft_xml import NetFtCalibration, render_netftapi2
from loadcomp.protocols.rdt import (
    CMD_RESET_LATCH,
    CMD_SET_BIAS,
    CMD_START_BUFFERED,
    CMD_STOP,
    RECORD_SIZE,
    STREAMING,
    MalformedRecord,
    pack_record,
    unpack_request,
)
from loadcomp.protocols.rws_server import POLL_S
from loadcomp.protocols.udp import DropFilter
from loadcomp.runtime.service import Service, run_service, wall_ns
from loadcomp.sim import CellModel, FtSample, cell_params
from loadcomp.sim.trajectory import STREAM_CACHE_S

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
    threading.Thread(target=httpd.serve_forever, args=(POLL_S,), name="netftapi2",
                     daemon=True).start()
    return httpd


class RdtSession:
    """The box's streaming state: who gets records, how many are left, the sequence counter."""

    def __init__(self, buffer_size: int = 40) -> None:
        self.client: tuple[str, int] | None = None
        self.remaining: int | None = None  # None = forever
        self.rdt_sequence = 0
        self.buffered = False
        self.buffer_size = max(1, buffer_size)
        self.pending: list[bytes] = []
        self.counts = {"start": 0, "stop": 0, "bias": 0, "reset_latch": 0}

    def command(self, data: bytes, addr: tuple[str, int]) -> int | None:
        """Apply a request; returns the command (or None for garbage, which changes nothing)."""
        try:
            req = unpack_request(data)
        except MalformedRecord:
            return None
        if req.command in STREAMING:
            self.client = req.destination or addr
            self.remaining = req.sample_count or None
            self.rdt_sequence = 0
            self.buffered = req.command == CMD_START_BUFFERED
            self.pending = []
            self.counts["start"] += 1
        elif req.command == CMD_STOP:
            self.client = None
            self.pending = []
            self.counts["stop"] += 1
        elif req.command == CMD_SET_BIAS:
            self.counts["bias"] += 1
        elif req.command == CMD_RESET_LATCH:
            self.counts["reset_latch"] += 1
        return req.command

    def record(self, f: FtSample, ft_seq: int) -> bytes | None:
        """The next record for the client; None while a buffered datagram is being filled."""
        self.rdt_sequence += 1
        rec = pack_record(self.rdt_sequence, ft_seq, f.status, f.counts)
        if self.remaining is not None:
            self.remaining -= 1
        if not self.buffered:
            return rec
        self.pending.append(rec)
        if len(self.pending) < self.buffer_size and self.remaining != 0:
            return None
        out, self.pending = b"".join(self.pending), []
        return out

    def finished(self) -> bool:
        """The requested sample count has been sent."""
        return self.remaining is not None and self.remaining <= 0


def body(svc: Service) -> None:
    cfg = svc.cfg
    p = cell_params(cfg)
    model = CellModel(p, cache_s=STREAM_CACHE_S)
    ft = model.ft_stream(prefetch=True)  # the next block computed while this one is sent
    cal = NetFtCalibration(p.counts_per_force, p.counts_per_torque, rdt_rate_hz=int(p.rdt_rate_hz),
                           buffer_size=p.rdt_buffer_size, filter_index=p.ft_filter_index,
                           product="Net F/T (loadcomp simulator)", serial="FT-SIM-0001",
                           max_rating=(p.ft_full_scale_n,) * 3 + (p.ft_full_scale_torque_nm,) * 3)
    httpd = None
    if cfg.netft.http_port:
        httpd = xml_server(cfg.netft.host, cfg.netft.http_port, render_netftapi2(cal))
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind((cfg.netft.host, cfg.netft.rdt_port))
    sock.setblocking(False)
    session = RdtSession(cal.buffer_size)
    faults = cfg.netft_sim.faults
    drops = DropFilter(faults.drop_fraction, faults.seed)
    d = svc.diag
    epoch_ns = svc.sim_epoch_ns()
    ft.j = 0  # resume the timeline: the first record not sent yet
    now_s = (wall_ns() - epoch_ns) / 1e9
    while ft.record_time_s(ft.j + 1024) + p.ft_latency_s < now_s:
        ft.j += 1024
    while ft.record_time_s(ft.j) + p.ft_latency_s < now_s:
        ft.j += 1
    log.info("RDT on udp %s:%d at %g Hz from record %d", cfg.netft.host, cfg.netft.rdt_port,
             p.rdt_rate_hz, ft.j)
    svc.ready()
    try:
        while not svc.stopping:
            f = ft.next()
            delay = (epoch_ns + f.t_sent_s * 1e9 - wall_ns()) / 1e9
            if delay > 0:
                time.sleep(delay)
            while True:
                try:
                    data, addr = sock.recvfrom(64)
                except (BlockingIOError, InterruptedError):
                    break
                except OSError as err:  # ICMP errors from a vanished client
                    d.error(f"recvfrom: {err}")
                    break
                cmd = session.command(data, addr)
                if cmd is None:
                    d.malformed += 1
                    d.error(f"garbage RDT request of {len(data)} bytes from {addr[0]}")
                    continue
                d.received += 1
                if cmd in STREAMING:
                    drops.new_session()
                elif cmd == CMD_SET_BIAS:
                    ft.bias()
            _counters(svc, session, drops)
            svc.publish_diag()
            if session.client is None:
                continue
            ft_seq = f.ft_sequence % (1 << 32)
            if drops.drops(ft_seq):
                session.rdt_sequence += 1  # the record exists, it just never arrives
                if session.remaining is not None:
                    session.remaining -= 1
                payload = None
            else:
                payload = session.record(f, ft_seq)
            if payload is not None:
                try:
                    sock.sendto(payload, session.client)
                    d.published += len(payload) // RECORD_SIZE  # records (several if buffered)
                    d.extra["datagrams"] = d.extra.get("datagrams", 0) + 1
                except OSError as err:
                    d.error(f"sendto {session.client}: {err}")
            if session.finished():
                session.client = None
    finally:
        _counters(svc, session, drops)
        sock.close()
        if httpd is not None:
            httpd.shutdown()
            httpd.server_close()


def _counters(svc: Service, session: RdtSession, drops: DropFilter) -> None:
    x = svc.diag.extra
    for k, v in session.counts.items():
        x[f"{k}_commands"] = v
    x["streaming"] = 1 if session.client is not None else 0
    x["client_port"] = session.client[1] if session.client else 0
    x["dropped_tail"] = drops.tail
    svc.diag.dropped = drops.dropped


def main(argv: list[str] | None = None) -> int:
    return run_service("netft_sim", body, argv)


if __name__ == "__main__":
    sys.exit(main())
