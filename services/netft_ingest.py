"""netft_ingest: ATI Net F/T RDT records (UDP) → ``<cell>/ft/wrench``.

At start: the calibration (counts per force/torque unit and the units) from the box's
``/netftapi2.xml`` over HTTP, or from ``netft_ingest.counts_per_force``/``counts_per_torque`` (with
``force_unit``/``torque_unit``) when the box has no web server; an unreachable page is polled, a
broken one is counted and retried every second (never a guessed scale). Then real-time streaming
(command 0x0002, sample count 0 = until stopped), re-sent whenever no record arrived for
``restart_after_ms`` (at least 5 record periods of the box's ``comrdtrate``): the box forgets its
client when it restarts, and a second client takes the stream over. Stop (0x0000) on shutdown.
Software bias (0x0042): at start with ``bias_at_start``, and on every message on
``<cell>/cmd/netft/bias``. Silence publishes ``<cell>/stream/rdt`` events. Counters on
``<cell>/diag/netft_ingest`` (see :mod:`loadcomp.protocols.ingest`; status bits in ``extra``).
"""

from __future__ import annotations

import logging
import socket
import sys

import requests

from loadcomp.protocols.ingest import RdtIngestCore, rdt_start_command
from loadcomp.protocols.netft_xml import (
    MAX_PAGE_BYTES,
    NetFtCalibration,
    NetFtConfigError,
    parse_netftapi2,
)
from loadcomp.protocols.rdt import CMD_SET_BIAS, CMD_START_BUFFERED, CMD_STOP, pack_request
from loadcomp.protocols.udp import bind_udp
from loadcomp.runtime.bus import Publisher
from loadcomp.runtime.config import PipelineConfig
from loadcomp.runtime.service import Service, mono_ns, run_service, wall_ns
from loadcomp.runtime.topics import CMD_NETFT_BIAS, STREAM, WRENCH

log = logging.getLogger("loadcomp")

RECV_TIMEOUT_S = 0.005


def fetch_page(url: str, timeout_s: float = 1.0) -> str:
    """GET the page, at most :data:`MAX_PAGE_BYTES` (raises requests/NetFtConfigError)."""
    with requests.get(url, timeout=timeout_s, stream=True) as res:
        res.raise_for_status()
        body = res.raw.read(MAX_PAGE_BYTES + 1, decode_content=True)
    if len(body) > MAX_PAGE_BYTES:
        raise NetFtConfigError(f"{url}: more than {MAX_PAGE_BYTES} bytes")
    return body.decode("utf-8", errors="replace")


def read_calibration(cfg: PipelineConfig, svc: Service) -> NetFtCalibration:
    """The box's counts per force/torque: config overrides, else ``GET /netftapi2.xml``."""
    st, box = cfg.netft_ingest, cfg.netft
    if st.counts_per_force and st.counts_per_torque:
        return NetFtCalibration(st.counts_per_force, st.counts_per_torque,
                                force_unit=st.force_unit, torque_unit=st.torque_unit)
    if box.http_port == 0:
        raise NetFtConfigError(
            "netft.http_port is 0 (no web server): set netft_ingest.counts_per_force and "
            "counts_per_torque"
        )
    url = f"http://{box.host}:{box.http_port}/netftapi2.xml"
    warned = False
    while not svc.stopping:
        try:
            return parse_netftapi2(fetch_page(url))
        except requests.RequestException as err:
            svc.diag.error(f"GET {url}: {type(err).__name__}")
            if not warned:
                log.warning("waiting for %s (%s)", url, type(err).__name__)
                warned = True
            svc.publish_diag()
            svc.wait(0.2)
        except NetFtConfigError as err:
            svc.diag.malformed += 1
            svc.diag.error(str(err))
            log.error("unusable calibration page %s: %s; retrying every second", url, err)
            svc.publish_diag()
            svc.wait(1.0)
    raise SystemExit(0)


class RdtLink:
    """Our UDP socket to the box: requests out (errors counted, never raised)."""

    def __init__(self, sock: socket.socket, box: tuple[str, int], core: RdtIngestCore,
                 start_command: int) -> None:
        self.sock, self.box, self.core = sock, box, core
        self.start_command = start_command
        for k in ("start_commands", "bias_commands", "send_errors"):
            core.diag.extra.setdefault(k, 0)

    def send(self, command: int) -> bool:
        try:
            self.sock.sendto(pack_request(command, 0), self.box)
            return True
        except OSError as err:
            self.core.diag.extra["send_errors"] += 1
            self.core.diag.error(f"sendto {self.box}: {err}")
            return False

    def start(self) -> None:
        self.core.restarted()
        self.core.diag.extra["start_commands"] += 1
        self.send(self.start_command)

    def bias(self) -> None:
        self.core.diag.extra["bias_commands"] += 1
        self.send(CMD_SET_BIAS)
        log.info("software bias command sent")


def _publish_events(core: RdtIngestCore, pub: Publisher, svc: Service) -> None:
    for ev in core.monitor.take_events():
        pub.put(ev)
        if ev.stale:
            log.warning("RDT stream silent for %.0f ms; re-sending start", ev.silent_ns / 1e6)
        else:
            log.info("RDT stream back after %.0f ms", ev.silent_ns / 1e6)
        svc.publish_diag(force=True)


def body(svc: Service) -> None:
    cfg = svc.cfg
    st, box = cfg.netft_ingest, cfg.netft
    try:
        sock = bind_udp(st.bind_host, st.local_port, timeout_s=RECV_TIMEOUT_S)
    except OSError as err:
        log.error("cannot bind udp %s:%d for RDT: %s", st.bind_host, st.local_port, err)
        raise SystemExit(1) from None
    pub = svc.publisher(WRENCH, type_name="loadcomp.Wrench")
    events = svc.publisher(STREAM, "rdt", type_name="loadcomp.StreamState")
    commands = svc.inbox([CMD_NETFT_BIAS])
    svc.ready()  # up and bound; the box's calibration page may come later (it is polled)
    try:
        cal = read_calibration(cfg, svc)
    except NetFtConfigError as err:
        log.error("%s", err)
        raise SystemExit(2) from None
    log.info("calibration: %g counts/%s, %g counts/%s, RDT %d Hz", cal.counts_per_force,
             cal.force_unit, cal.counts_per_torque, cal.torque_unit, cal.rdt_rate_hz)
    restart_ns = max(int(st.restart_after_ms * 1e6), int(5e9 / cal.rdt_rate_hz))
    if restart_ns > st.restart_after_ms * 1e6:  # a slow RDT rate: never restart between records
        log.info("RDT at %d Hz: re-sending start after %.0f ms of silence", cal.rdt_rate_hz,
                 restart_ns / 1e6)
    core = RdtIngestCore(cal, st.force_axis, st.force_sign, restart_ns, box_address=box.host)
    core.diag.malformed += svc.diag.malformed  # calibration pages that were unusable
    core.diag.last_error = svc.diag.last_error
    svc.diag = core.diag
    start = rdt_start_command(st.rdt_mode, cal.rdt_rate_hz)
    if start == CMD_START_BUFFERED:
        log.info("buffered streaming: %d records per datagram", cal.buffer_size)
    link = RdtLink(sock, (box.host, box.rdt_port), core, start)
    link.start()
    last_start = mono_ns()
    if st.bias_at_start:
        link.bias()
    try:
        while not svc.stopping:
            try:
                data, addr = sock.recvfrom(65535)
            except TimeoutError:
                data = None
            except OSError as err:  # e.g. ICMP port unreachable while the box is down
                core.diag.error(f"recvfrom: {err}")
                svc.wait(RECV_TIMEOUT_S)
                data = None
            if data is not None:
                for w in core.on_datagram(data, addr[0], wall_ns(), mono_ns()):
                    pub.put(w)
                    core.diag.published += 1
            now = mono_ns()
            core.monitor.poll(now, wall_ns())
            last = core.watch.last_ns if core.watch.last_ns is not None else last_start
            if now - max(last, last_start) > restart_ns:
                link.start()
                last_start = now
            while commands.get_nowait() is not None:
                link.bias()
            if core.monitor.events:
                _publish_events(core, events, svc)
            svc.publish_diag()
    finally:
        link.send(CMD_STOP)
        log.info("stop command sent")
        commands.close()
        sock.close()


def main(argv: list[str] | None = None) -> int:
    return run_service("netft_ingest", body, argv)


if __name__ == "__main__":
    sys.exit(main())
