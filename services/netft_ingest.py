"""netft_ingest: Net F/T RDT records (UDP) → ``<cell>/ft/wrenches``, its settings → ``ft/config``.

At start: the calibration (counts per force/torque unit, units, ``comrdtrate``, ``comrdtbsiz``,
filter, rating) from the box's ``/netftapi2.xml`` over HTTP, or from
``netft_ingest.counts_per_force``/``counts_per_torque`` (with ``force_unit``/``torque_unit``,
``rdt_rate_hz``, ``rdt_buffer_size``) when the box has no web server; an unreachable page is
polled, a broken one is counted and retried every second (never a guessed scale). The page is re-
read every ``page_poll_s`` (in a thread): a change is taken at once (new scale, limits, rate;
streaming restarted) and published. ``<cell>/ft/config`` (:class:`NetFtConfig`) carries what the
box says and what the stream does (its measured rate), at start, on every change and once a second.

The UDP socket is *connected* to the box's RDT address and port, so the kernel drops datagrams from
anywhere else (the core checks the address too). Streaming: real-time (0x0002, one record per
datagram) or buffered (0x0003, ``comrdtbsiz`` records) per ``rdt_mode``, sample count 0 (until
stopped), re-sent whenever the stream has been stale for ``restart_after_ms`` (at least 5 record
periods of ``comrdtrate``; judged on arrival times, see :mod:`loadcomp.protocols.ingest`): the box
forgets its client when it restarts, and a second client takes the stream over. The accepted
records go out in pose-aligned batches (:mod:`loadcomp.runtime.batching`: one ``WrenchBatch`` as
soon as a record answers the newest ``robot/pose``, else after at most 4 ms); the recorder writes
them as one ``ft/wrench`` message per record. Stop (0x0000) on shutdown. Software bias (0x0042): at
start with ``bias_at_start``, and on every message on ``<cell>/cmd/netft/bias``. Silence publishes
``<cell>/stream/rdt`` events. Counters on ``<cell>/diag/netft_ingest`` (implausible records by
reason, status bits, measured rate in ``extra``).
"""

from __future__ import annotations

import logging
import socket
import sys
import threading

import requests

from loadcomp.proto import loadcomp_pb2 as pb
from loadcomp.protocols.ingest import RdtIngestCore, rdt_start_command
from loadcomp.protocols.netft_config import (
    PAGE,
    SETTINGS,
    ConfigAnnouncer,
    config_key,
    config_message,
)
from loadcomp.protocols.netft_xml import (
    MAX_PAGE_BYTES,
    NetFtCalibration,
    NetFtConfigError,
    parse_netftapi2,
)
from loadcomp.protocols.rdt import CMD_SET_BIAS, CMD_START_BUFFERED, CMD_STOP, pack_request
from loadcomp.protocols.udp import bind_udp, drained, receive
from loadcomp.runtime.batching import PoseAlignedOutbox
from loadcomp.runtime.bus import Publisher, Received
from loadcomp.runtime.config import NetFtIngestSettings, PipelineConfig
from loadcomp.runtime.service import Service, mono_ns, run_service, wall_ns
from loadcomp.runtime.topics import CMD_NETFT_BIAS, NETFT_CONFIG, POSE, STREAM, WRENCHES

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


def page_url(cfg: PipelineConfig) -> str | None:
    """The box's settings page, or None when the settings come from the config."""
    st, box = cfg.netft_ingest, cfg.netft
    if (st.counts_per_force and st.counts_per_torque) or box.http_port == 0:
        return None
    return f"http://{box.host}:{box.http_port}/netftapi2.xml"


def read_calibration(cfg: PipelineConfig, svc: Service) -> NetFtCalibration:
    """The box's settings: config overrides, else ``GET /netftapi2.xml`` (polled until usable)."""
    st, box = cfg.netft_ingest, cfg.netft
    url = page_url(cfg)
    if url is None:
        if not (st.counts_per_force and st.counts_per_torque):
            raise NetFtConfigError(
                f"netft.http_port is {box.http_port} (no web server): set "
                "netft_ingest.counts_per_force and counts_per_torque"
            )
        return NetFtCalibration(st.counts_per_force, st.counts_per_torque,
                                force_unit=st.force_unit, torque_unit=st.torque_unit,
                                rdt_rate_hz=st.rdt_rate_hz, buffer_size=st.rdt_buffer_size)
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


class PagePoller:
    """Re-reads the box's page every ``period_s`` in a thread; :attr:`latest` is the newest
    usable reading (calibration, wall ns), :attr:`errors` the failed reads."""

    def __init__(self, url: str, period_s: float, first: NetFtCalibration, svc: Service) -> None:
        self.url, self.period_s, self.svc = url, period_s, svc
        self.latest: tuple[NetFtCalibration, int] = (first, wall_ns())
        self.errors = 0
        self.last_error = ""
        self._thread = threading.Thread(target=self._run, name="netftapi2-poll", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self.svc.wait(self.period_s):
            try:
                self.latest = (parse_netftapi2(fetch_page(self.url)), wall_ns())
            except (requests.RequestException, NetFtConfigError) as err:
                self.errors += 1
                self.last_error = f"GET {self.url}: {err}"


class BoxSettings:
    """The box's settings as the ingest follows them: the page re-read (``page_poll_s``), a change
    taken at once (new scale, limits, rate and mode; streaming restarted), ``ft/config``
    published at start, on change and once a second."""

    def __init__(self, svc: Service, cal: NetFtCalibration, core: RdtIngestCore) -> None:
        st = svc.cfg.netft_ingest
        self.st, self.core = st, core
        url = page_url(svc.cfg)
        self.source = SETTINGS if url is None else PAGE
        self.poller = PagePoller(url, st.page_poll_s, cal, svc) if url and st.page_poll_s else None
        self.reading = (cal, wall_ns())
        self.announcer = ConfigAnnouncer()
        self.pub = svc.publisher(NETFT_CONFIG, type_name="loadcomp.NetFtConfig")
        core.diag.extra["page_errors"] = 0

    def follow(self, link: RdtLink) -> bool:
        """Take a new reading of the page; True if the settings changed (streaming restarted)."""
        p, core = self.poller, self.core
        if p is None:
            return False
        if p.errors != core.diag.extra["page_errors"]:
            core.diag.extra["page_errors"] = p.errors
            core.diag.error(p.last_error)
        if p.latest is self.reading:
            return False
        self.reading = p.latest
        cal = self.reading[0]
        if cal == core.calibration:
            return False
        start, buffered = streaming(self.st, cal)
        log.warning("the box's settings changed: %s", describe(cal, buffered))
        core.reconfigure(cal, buffered)
        core.watch.stale_ns = restart_ns(self.st, cal)
        link.start_command = start
        link.start()
        return True

    def announce(self) -> None:
        seq = self.announcer.next(config_key(self.core), wall_ns())
        if seq is not None:
            msg = config_message(self.core, source=self.source, read_ns=self.reading[1])
            msg.seq, msg.recv_time_ns = seq, wall_ns()
            self.pub.put(msg)


class RdtLink:
    """Our UDP socket, connected to the box: requests out (errors counted, never raised)."""

    def __init__(self, sock: socket.socket, core: RdtIngestCore, start_command: int) -> None:
        self.sock, self.core = sock, core
        self.start_command = start_command
        for k in ("start_commands", "bias_commands", "send_errors"):
            core.diag.extra.setdefault(k, 0)

    def send(self, command: int) -> bool:
        try:
            self.sock.send(pack_request(command, 0))
            return True
        except OSError as err:
            self.core.diag.extra["send_errors"] += 1
            self.core.diag.error(f"send to the box: {err}")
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


def restart_ns(st: NetFtIngestSettings, cal: NetFtCalibration) -> int:
    """Silence before start is re-sent: ``restart_after_ms``, at least 5 record periods."""
    return max(int(st.restart_after_ms * 1e6), int(5e9 / cal.rdt_rate_hz))


def streaming(st: NetFtIngestSettings, cal: NetFtCalibration) -> tuple[int, bool]:
    """The start command for the box's rate, and whether it is buffered."""
    start = rdt_start_command(st.rdt_mode, cal.rdt_rate_hz)
    return start, start == CMD_START_BUFFERED


def describe(cal: NetFtCalibration, buffered: bool) -> str:
    mode = f"buffered, {cal.buffer_size} records per datagram" if buffered else "real-time"
    return (f"{cal.counts_per_force:g} counts/{cal.force_unit}, {cal.counts_per_torque:g} "
            f"counts/{cal.torque_unit}, RDT {cal.rdt_rate_hz} Hz {mode}, filter "
            f"{cal.filter_index}")


def body(svc: Service) -> None:
    cfg = svc.cfg
    st, box = cfg.netft_ingest, cfg.netft
    try:
        sock = bind_udp(st.bind_host, st.local_port, timeout_s=RECV_TIMEOUT_S)
        sock.connect((box.host, box.rdt_port))  # the kernel drops datagrams from anywhere else
    except OSError as err:
        log.error("cannot open udp %s:%d for RDT from %s:%d: %s", st.bind_host, st.local_port,
                  box.host, box.rdt_port, err)
        raise SystemExit(1) from None
    pub = svc.publisher(WRENCHES, type_name="loadcomp.WrenchBatch")
    events = svc.publisher(STREAM, "rdt", type_name="loadcomp.StreamState")
    commands = svc.inbox([CMD_NETFT_BIAS])
    svc.ready()  # up and bound; the box's calibration page may come later (it is polled)
    try:
        cal = read_calibration(cfg, svc)
    except NetFtConfigError as err:
        log.error("%s", err)
        raise SystemExit(2) from None
    start, buffered = streaming(st, cal)
    core = RdtIngestCore(cal, st.force_axis, st.force_sign, restart_ns(st, cal),
                         box_address=box.host, buffered=buffered, limits=st.limits,
                         box_port=box.rdt_port)
    core.diag.malformed += svc.diag.malformed  # calibration pages that were unusable
    core.diag.last_error = svc.diag.last_error
    svc.diag = core.diag
    settings = BoxSettings(svc, cal, core)

    def send(records: list[pb.Wrench]) -> None:
        pub.put(pb.WrenchBatch(wrenches=records))
        core.diag.published += len(records)

    outbox = PoseAlignedOutbox(send, lambda w: w.recv_time_ns)

    def on_pose(r: Received) -> None:
        outbox.on_pose(pb.Pose.FromString(r.payload).recv_time_ns)

    poses = svc.dispatch([POSE], on_pose)
    log.info("box (%s): %s", settings.source, describe(cal, buffered))
    link = RdtLink(sock, core, start)
    stopped = False
    link.start()
    last_start = mono_ns()
    if st.bias_at_start:
        link.bias()
    try:
        while not svc.stopping:
            try:
                dg = receive(sock)
            except TimeoutError:  # silence is judged on the clock, if nothing came meanwhile
                now_mono, now_wall = mono_ns(), wall_ns()
                if drained(sock):
                    core.poll(now_mono, now_wall)
                outbox.poll(now_wall)
            except OSError as err:  # e.g. ICMP port unreachable while the box is down
                core.diag.error(f"recvmsg: {err}")
                svc.wait(RECV_TIMEOUT_S)
            else:
                outbox.add(core.on_datagram(dg.data, dg.source[0], dg.wall_ns, dg.mono_ns,
                                            dg.source[1]), dg.wall_ns)
            now = mono_ns()
            silent = core.watch.stale or core.watch.last_ns is None  # none accepted yet: also
            if silent and now - last_start > core.watch.stale_ns:
                link.start()
                last_start = now
            while commands.get_nowait() is not None:
                link.bias()
            if settings.follow(link):
                last_start = now
            settings.announce()
            with outbox.lock:  # received = published + held + dropped, at every diag
                core.diag.extra["batches"] = outbox.batches  # samples the records went out in
                core.diag.extra["held"] = outbox.held
                if core.monitor.events:
                    _publish_events(core, events, svc)
                svc.publish_diag()
        link.send(CMD_STOP)
        log.info("stop command sent")
        stopped = True
        outbox.add(drain(sock, core), wall_ns())  # what the box sent before it saw the stop
        outbox.flush()
    finally:
        poses.close()
        if not stopped:
            link.send(CMD_STOP)
        commands.close()
        sock.close()


def drain(sock: socket.socket, core: RdtIngestCore, quiet_s: float = 0.02) -> list[pb.Wrench]:
    """The records still queued or in flight after the stop command (until ``quiet_s`` of
    silence, at most 0.5 s)."""
    out: list[pb.Wrench] = []
    sock.settimeout(quiet_s)
    deadline = mono_ns() + 500_000_000
    while mono_ns() < deadline:
        try:
            dg = receive(sock)
        except OSError:  # TimeoutError (quiet) or an ICMP error: nothing more is coming
            break
        out += core.on_datagram(dg.data, dg.source[0], dg.wall_ns, dg.mono_ns, dg.source[1])
    return out


def main(argv: list[str] | None = None) -> int:
    return run_service("netft_ingest", body, argv)


if __name__ == "__main__":
    sys.exit(main())
