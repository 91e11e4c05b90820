"""compensator: wrenches + estimates (+ poses, test state, truth) → force and peak channels.

Wiring of :class:`loadcomp.processing.live.LiveCompensator` (the
:class:`~loadcomp.processing.compensation_node.CompensationNode`): the calibrated, de-filtered
force, the tare (from a stationary free-air window before the test start; refused, with a diag
event, when the window was not stationary), and per estimator ``F_comp = F_mes + m_tool·a_est(t)``
with the estimate for the force sample's own time t (delay-matched by timestamps only: a sample
waits until an estimate with time ≥ t + delay exists, at most ``bound_ms``; one that hit the bound
is flagged ``late`` and counted) → ``<cell>/forces`` (what one message released, every estimator's,
in one ``ForceBatch``; recorded as ``force/<estimator>``, one message per sample); per compression
the peaks of the raw and compensated forces, the depth and the reference (``sim/truth`` or a known
spring) → ``<cell>/peak/<estimator>``, with a free-air reference (``peaks.free_air_reference``)
also less its mean deviation for the step's motion (peaks of a motion it lacks: counted as
``free_air_uncorrected`` on diag).
"""

from __future__ import annotations

import logging
import sys
from pathlib import Path

from loadcomp.processing.live import LiveCompensator
from loadcomp.processing.node import Output
from loadcomp.processing.settings import NodeSettings
from loadcomp.processing.streams import ForceChunk
from loadcomp.proto import loadcomp_pb2 as pb
from loadcomp.runtime.service import Service, run_service
from loadcomp.runtime.topics import FORCES, PEAK

log = logging.getLogger("loadcomp")


def body(svc: Service) -> None:
    st = NodeSettings.from_config(svc.cfg, base_dir=Path.cwd())
    if st.free_air_reference is not None:
        ref = st.free_air_reference
        log.info("peaks also less the free-air reference %s (%s)", ref.source,
                 ", ".join(m.label for m in ref.motions))
    live = LiveCompensator(st)
    node = live.node
    forces = svc.publisher(FORCES, type_name="loadcomp.ForceBatch")
    peaks = {n: svc.publisher(PEAK, n, type_name="loadcomp.Peak") for n in node.names}
    d = svc.diag

    def publish(out: list[Output]) -> None:
        batch = pb.ForceBatch()  # one sample for the forces of one release, before its peaks
        for o in out:
            if isinstance(o, ForceChunk):
                o.add_to(batch)
        if batch.forces:
            forces.put(batch)
            d.published += len(batch.forces)
        for o in out:
            if isinstance(o, pb.Peak):
                peaks[o.estimator].put(o)
                d.published += 1

    inputs = svc.dispatch(live.topics, live.receiver(publish, d))
    svc.ready()
    while not svc.wait(0.1):
        with inputs.lock:
            publish(live.tick())
            svc.report_events(node.force)
            for event in svc.report_events(node.tare):
                if "refused" in event:
                    d.state = "not-compensating"
                elif event.startswith("tared"):
                    d.state = "ok"
            c = node.counters
            d.extra["late"] = c.late_forces
            d.extra["late_states"] = c.late_states
            d.extra["peaks"] = c.peaks
            if st.free_air_reference is not None:  # peaks of a motion the reference lacks
                d.extra["free_air_uncorrected"] = node.peaks.uncorrected
            d.extra["handler_errors"] = inputs.handler_errors
            tare = node.tare.results[-1] if node.tare.results else None
            if tare is not None:
                d.extra["m_tool_kg"] = tare.m_tool_kg
                d.extra["tare_ok"] = 1.0 if tare.ok else 0.0
            line = node.force.ft.line
            if line is not None:
                d.extra["ft_clock_slope_ppm"] = line.slope * 1e6
            svc.publish_diag()
    inputs.close()


def main(argv: list[str] | None = None) -> int:
    return run_service("compensator", body, argv)


if __name__ == "__main__":
    sys.exit(main())
