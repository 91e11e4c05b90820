"""estimator: poses (+ wrenches, test state) → ``<cell>/estimate/<estimator>`` per estimator.

Runs :class:`loadcomp.processing.node.EstimationNode`: both streams on the common (host) timeline,
the
force calibrated and de-filtered, the tare, and every configured estimator fed the
compliance-corrected tool position z + δ(F) once the force at the pose's time is known (a wrench
at or after it has arrived; ≤ 1 ms on a live cell). Each estimate carries the pose's mapped time
(``time_ns``) and describes ``time_ns − delay_s``. Non-causal estimators are refused here.
"""

from __future__ import annotations

import logging
import sys
from pathlib import Path

from loadcomp.processing.node import EstimationNode, NodeSettings
from loadcomp.proto import loadcomp_pb2 as pb
from loadcomp.runtime.bus import Received
from loadcomp.runtime.service import Service, run_service
from loadcomp.runtime.topics import ESTIMATE, POSE, TEST_STATE, WRENCH

log = logging.getLogger("loadcomp")


def make_node(svc: Service) -> EstimationNode:
    """The node of this service (the same settings as the compensator's)."""
    return EstimationNode(NodeSettings.from_config(svc.cfg, base_dir=Path.cwd()), live=True)


def body(svc: Service) -> None:
    node = make_node(svc)
    pubs = {n: svc.publisher(ESTIMATE, n, type_name="loadcomp.Estimate")
            for n in node.bank.names}
    cell = svc.cfg.cell
    k_pose, k_wrench, k_state = (f"{cell}/{POSE}", f"{cell}/{WRENCH}", f"{cell}/{TEST_STATE}")
    d = svc.diag

    def handle(r: Received) -> None:  # in Zenoh's receive thread, one sample at a time
        d.received += 1
        try:
            # a new message per sample: upb's ParseFromString into a reused message keeps what
            # it replaced in the message's arena (this service grew 2.4 MB/min that way)
            if r.key == k_pose:
                out = node.on_pose(pb.Pose.FromString(r.payload))
            elif r.key == k_wrench:
                out = node.on_wrench(pb.Wrench.FromString(r.payload))
            elif r.key == k_state:
                node.on_test_state(pb.TestState.FromString(r.payload))
                out = []
            else:
                d.rejected += 1
                return
        except Exception as err:  # noqa: BLE001 - count, never crash
            d.malformed += 1
            d.error(f"{r.key}: {err}")
            return
        for est in out:
            pubs[est.estimator].put(est)
            d.published += 1

    inputs = svc.dispatch([POSE, WRENCH, TEST_STATE], handle)
    svc.ready()
    while not svc.wait(0.1):
        with inputs.lock:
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
