"""accel_ingest: the tool accelerometer → ``<cell>/ref/accel``.

Two sources (``accel_ingest.source``):

- ``phidget``: the Phidgets MOT1100_0 on a VINT hub through ``phidget22`` (an optional extra:
  ``pip install -e '.[phidget]'``, plus Phidgets' native library). Its handler, on phidget22's
  thread, stamps each reading's arrival and queues it; this loop checks and publishes it. Needs
  the device: untested without it (the logic around it is tested,
  :mod:`loadcomp.protocols.accel`).
- ``sim``: the simulated cell's accelerometer on the tool (:class:`loadcomp.sim.CellModel`'s
  ``ref_stream("accel")`` with ``accel_ingest.device_class``: the MOT1100 or the 1 kHz class,
  :data:`loadcomp.sim.instruments.ACCEL_CLASSES`), each reading sent at its true time on the
  simulators' epoch (``--epoch-ns``), stamped with the device's ms timestamp.

Every reading goes through :class:`loadcomp.protocols.accel.AccelIngestCore` (range, clock,
stale; counters on ``<cell>/diag/accel_ingest``; ``<cell>/stream/accel`` events).
"""

from __future__ import annotations

import logging
import queue
import sys

from loadcomp.protocols.accel import AccelIngestCore, AccelSourceError, PhidgetAccelerometer
from loadcomp.runtime.bus import Publisher
from loadcomp.runtime.service import Service, mono_ns, run_service, wall_ns
from loadcomp.runtime.topics import REF_ACCEL, STREAM

log = logging.getLogger("loadcomp")

POLL_S = 0.02
"""Longest wait for a reading before the staleness check runs, s."""


def _publish(core: AccelIngestCore, msg: object, pub: Publisher, events: Publisher,
             svc: Service) -> None:
    if msg is not None:
        pub.put(msg)  # type: ignore[arg-type]
    for ev in core.take_events():
        events.put(ev)
        log.warning("accelerometer stream %s", "stale" if ev.stale else "back")
        svc.publish_diag(force=True)
    svc.publish_diag()


def _run_phidget(svc: Service, core: AccelIngestCore, pub: Publisher, events: Publisher) -> None:
    st = svc.cfg.accel_ingest
    q: queue.Queue[tuple[float, tuple[float, float, float], int, int]] = queue.Queue()
    dev = PhidgetAccelerometer(st, lambda ts, g: q.put((ts, g, wall_ns(), mono_ns())))
    try:
        dev.open()
    except AccelSourceError as err:
        log.error("%s", err)
        raise SystemExit(1) from None
    log.info("Phidgets accelerometer attached, data interval %d ms", st.data_interval_ms)
    svc.ready()
    try:
        while not svc.stopping:
            try:
                ts, g, w, m = q.get(timeout=POLL_S)
            except queue.Empty:
                core.poll(mono_ns(), wall_ns())
                _publish(core, None, pub, events, svc)
                continue
            _publish(core, core.on_reading(ts, g, w, m), pub, events, svc)
    finally:
        dev.close()


def _run_sim(svc: Service, core: AccelIngestCore, pub: Publisher, events: Publisher) -> None:
    from loadcomp.sim import CellModel, cell_params
    from loadcomp.sim.instruments import with_accel_class
    from loadcomp.sim.trajectory import STREAM_CACHE_S

    params = with_accel_class(cell_params(svc.cfg), svc.cfg.accel_ingest.device_class)
    model = CellModel(params, cache_s=STREAM_CACHE_S)
    acc = model.ref_stream("accel", prefetch=True)  # the next blocks on a thread
    acc.peek_t_s()  # the first block, before the timeline starts
    epoch_ns = svc.sim_epoch_ns()
    now_s = (wall_ns() - epoch_ns) / 1e9
    while acc.peek_t_s() < now_s:  # resume on the timeline (earlier readings never sent)
        acc.next()
    log.info("simulated accelerometer (%s, every %d ms)", svc.cfg.accel_ingest.device_class,
             params.acc_interval_ms)
    svc.ready()
    try:
        while not svc.stopping:
            due = epoch_ns + acc.peek_t_s() * 1e9
            wait = (due - wall_ns()) / 1e9
            if wait > 0 and svc.wait(min(wait, POLL_S)):
                break
            if wall_ns() < due:
                continue
            while not svc.stopping and epoch_ns + acc.peek_t_s() * 1e9 <= wall_ns():  # all due
                _, t_dev, g = acc.next()
                msg = core.on_reading(t_dev * 1000.0, g, wall_ns(), mono_ns(), epoch_ns)
                _publish(core, msg, pub, events, svc)
    finally:
        acc.close()


def body(svc: Service) -> None:
    st = svc.cfg.accel_ingest
    core = AccelIngestCore.from_settings(st)
    svc.diag = core.diag
    pub = svc.publisher(REF_ACCEL, type_name="loadcomp.RefAccel")
    events = svc.publisher(STREAM, "accel", type_name="loadcomp.StreamState")
    if st.source == "phidget":
        _run_phidget(svc, core, pub, events)
    else:
        _run_sim(svc, core, pub, events)


def main(argv: list[str] | None = None) -> int:
    return run_service("accel_ingest", body, argv)


if __name__ == "__main__":
    sys.exit(main())
