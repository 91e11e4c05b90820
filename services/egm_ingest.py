"""egm_ingest: EgmRobot datagrams (UDP) → ``<cell>/robot/pose``.

Binds ``egm_ingest.bind_host:port`` (the PC is the UDP server of the EGM position stream), drains
the socket continuously (UDP does not wait for the reader), takes each datagram's kernel arrival
time (wall and monotonic ns) and publishes one Pose per accepted datagram. Datagrams from an
address other than ``egm_ingest.robot_address`` are rejected, garbage is counted as malformed,
samples that parse but are not the robot's (``egm_ingest.limits``: workspace, speed, acceleration,
seqno and ``tm`` consistency) as implausible by reason; sequence gaps/duplicates/late arrivals/
restarts of the real stream are counted across the 32-bit wrap; silence longer than ``stale_ms``
(judged on arrival times and, with the socket drained, on the clock) publishes a
``<cell>/stream/egm`` event (and again when data returns) and a diag at once. Counters on
``<cell>/diag/egm_ingest`` (see :mod:`loadcomp.protocols.ingest`).
"""

from __future__ import annotations

import logging
import sys

from loadcomp.protocols.ingest import EgmIngestCore
from loadcomp.protocols.udp import bind_udp, drained, receive
from loadcomp.runtime.bus import Publisher
from loadcomp.runtime.service import Service, mono_ns, run_service, wall_ns
from loadcomp.runtime.topics import POSE, STREAM

log = logging.getLogger("loadcomp")

RECV_TIMEOUT_S = 0.005
"""Socket timeout: the staleness check runs at least this often, s."""


def _publish_events(core: EgmIngestCore, pub: Publisher, svc: Service) -> None:
    for ev in core.monitor.take_events():
        pub.put(ev)
        if ev.stale:
            log.warning("EGM stream stale: no datagram for %.0f ms after seqno %d",
                        ev.silent_ns / 1e6, ev.last_seq)
        else:
            log.info("EGM stream back after %.0f ms: seqno %d → %d", ev.silent_ns / 1e6,
                     ev.last_seq, ev.next_seq)
        svc.publish_diag(force=True)


def body(svc: Service) -> None:
    st = svc.cfg.egm_ingest
    core = EgmIngestCore(st.robot_address, int(st.stale_ms * 1e6), st.reorder_window, st.limits)
    svc.diag = core.diag
    pub = svc.publisher(POSE, type_name="loadcomp.Pose")
    events = svc.publisher(STREAM, "egm", type_name="loadcomp.StreamState")
    try:
        sock = bind_udp(st.bind_host, st.port, timeout_s=RECV_TIMEOUT_S)
    except OSError as err:
        log.error("cannot bind udp %s:%d for EGM: %s", st.bind_host, st.port, err)
        raise SystemExit(1) from None
    log.info("listening for EGM on udp %s:%d (accepting %s)", st.bind_host, st.port,
             st.robot_address or "any address")
    svc.ready()
    try:
        while not svc.stopping:
            try:
                dg = receive(sock)
            except TimeoutError:  # silence is judged on the clock, if nothing came meanwhile
                now_mono, now_wall = mono_ns(), wall_ns()
                if drained(sock):
                    core.poll(now_mono, now_wall)
            except OSError as err:
                core.diag.error(f"recvmsg: {err}")
                svc.wait(RECV_TIMEOUT_S)
            else:
                pose = core.on_datagram(dg.data, dg.source[0], dg.wall_ns, dg.mono_ns)
                if pose is not None:
                    pub.put(pose)
                    core.diag.published += 1
            if core.monitor.events:
                _publish_events(core, events, svc)
            svc.publish_diag()
    finally:
        sock.close()


def main(argv: list[str] | None = None) -> int:
    return run_service("egm_ingest", body, argv)


if __name__ == "__main__":
    sys.exit(main())
