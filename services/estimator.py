"""estimator: poses (+ wrenches, test state) → ``<cell>/estimate/<estimator>`` per estimator.

Wiring of :class:`loadcomp.processing.live.LiveEstimator` (the
:class:`~loadcomp.processing.node.EstimationNode`): both streams on the common (host) timeline,
the force calibrated and de-filtered, the tare, and every configured estimator fed the
compliance-corrected tool position z + δ(F) once the force at the pose's time is known (a wrench
at or after it has arrived; ≤ 1 ms on a live cell). Each estimate carries the pose's mapped time
(``time_ns``) and describes ``time_ns − delay_s``. Non-causal estimators are refused here.
"""

from __future__ import annotations

import logging
import sys
from pathlib import Path

from loadcomp.processing.live import LiveEstimator, UnknownTopic
from loadcomp.processing.settings import NodeSettings
from loadcomp.processing.streams import EstimateChunk
from loadcomp.runtime.bus import Received
from loadcomp.runtime.service import Service, run_service
from loadcomp.runtime.topics import ESTIMATE, relative

log = logging.getLogger("loadcomp")


def body(svc: Service) -> None:
    live = LiveEstimator(NodeSettings.from_config(svc.cfg, base_dir=Path.cwd()))
    node = live.node
    pubs = {n: svc.publisher(ESTIMATE, n, type_name="loadcomp.Estimate")
            for n in node.bank.names}
    d = svc.diag

    def publish(out: list[EstimateChunk]) -> None:
        for chunk in out:
            pub = pubs[chunk.estimator]
            for payload in chunk.payloads():
                pub.put_bytes(payload)
                d.published += 1

    def handle(r: Received) -> None:  # in Zenoh's receive thread, one sample at a time
        d.received += 1
        try:
            out = live.on_message(relative(r.key), r.payload)
        except UnknownTopic:
            d.rejected += 1
            return
        except Exception as err:  # noqa: BLE001 - count, never crash
            d.malformed += 1
            d.error(f"{r.key}: {err}")
            return
        publish(out)

    inputs = svc.dispatch(live.topics, handle)
    svc.ready()
    while not svc.wait(0.1):
        with inputs.lock:
            publish(live.tick())
            svc.report_events(node.force)
            svc.report_events(node.tare)
            c = node.counters
            d.extra["late_poses"] = c.late_poses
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
