"""estimator: poses (+ wrenches, test state) → ``<cell>/estimates``, every estimator's estimates.

Wiring of :class:`loadcomp.processing.live.LiveEstimator` (the
:class:`~loadcomp.processing.estimation_node.EstimationNode`): both streams on the common (host)
timeline, the force calibrated and de-filtered, the tare, and every configured estimator fed the
compliance-corrected tool position z + δ(F) once the force at the pose's time is known (a wrench at
or after it has arrived; ≤ 1 ms on a live cell). Each estimate carries the pose's mapped time
(``time_ns``) and describes ``time_ns − delay_s``; those of one pose go out in one ``EstimateBatch``
(recorded as ``estimate/<estimator>``, one message each). Non-causal estimators are refused here.
"""

from __future__ import annotations

import logging
import sys
from pathlib import Path

from loadcomp.processing.live import LiveEstimator
from loadcomp.processing.settings import NodeSettings
from loadcomp.processing.streams import EstimateChunk
from loadcomp.proto import loadcomp_pb2 as pb
from loadcomp.runtime.service import Service, run_service
from loadcomp.runtime.topics import ESTIMATES

log = logging.getLogger("loadcomp")


def body(svc: Service) -> None:
    live = LiveEstimator(NodeSettings.from_config(svc.cfg, base_dir=Path.cwd()))
    node = live.node
    pub = svc.publisher(ESTIMATES, type_name="loadcomp.EstimateBatch")
    d = svc.diag

    def publish(out: list[EstimateChunk]) -> None:
        if not out:
            return
        batch = pb.EstimateBatch()  # every estimator's estimates of this pose: one sample
        for chunk in out:
            chunk.add_to(batch)
        if batch.estimates:
            pub.put(batch)
            d.published += len(batch.estimates)

    inputs = svc.dispatch(live.topics, live.receiver(publish, d))
    svc.ready()
    while not svc.wait(0.1):
        with inputs.lock:
            publish(live.tick())
            svc.report_events(node.force)
            svc.report_events(node.tare)
            svc.report_events(node.sides)
            c = node.counters
            d.extra["late_poses"] = c.late_poses
            d.extra["side_out_poses"] = c.side_out
            d.extra["late_states"] = c.late_states
            d.extra["handler_errors"] = inputs.handler_errors
            line = node.egm.line
            if line is not None:
                d.extra["egm_clock_slope_ppm"] = line.slope * 1e6
            svc.publish_diag()
    inputs.close()


def main(argv: list[str] | None = None) -> int:
    return run_service("estimator", body, argv)


if __name__ == "__main__":
    sys.exit(main())
