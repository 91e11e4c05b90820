"""compensator: wrenches + estimates (+ poses, test state, truth) → force and peak channels.

Runs :class:`loadcomp.processing.node.CompensationNode`: the calibrated, de-filtered force, the
tare (from a
stationary free-air window before the test start; refused, with a diag event, when the window
was not stationary), and per estimator ``F_comp = F_mes + m_tool·a_est(t)`` with the estimate for
the force sample's own time t (delay-matched by timestamps only: a sample waits until an estimate
with time ≥ t + delay exists, at most ``bound_ms``; one that hit the bound is flagged ``late`` and
counted) → ``<cell>/force/<estimator>``; per compression the peaks of the raw and compensated
forces, the depth and the reference (``sim/truth`` or a known spring) → ``<cell>/peak/<estimator>``.
"""

from __future__ import annotations

import logging
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from google.protobuf.message import Message

from loadcomp.processing.node import CompensationNode, NodeSettings
from loadcomp.proto import loadcomp_pb2 as pb
from loadcomp.runtime.bus import Received
from loadcomp.runtime.service import Service, run_service
from loadcomp.runtime.topics import ESTIMATE, FORCE, PEAK, POSE, TEST_STATE, TRUTH, WRENCH

log = logging.getLogger("loadcomp")


def make_node(svc: Service) -> CompensationNode:
    """The node of this service (the same settings as the estimator's)."""
    return CompensationNode(NodeSettings.from_config(svc.cfg, base_dir=Path.cwd()), live=True)


def body(svc: Service) -> None:
    node = make_node(svc)
    forces = {n: svc.publisher(FORCE, n, type_name="loadcomp.Force") for n in node.names}
    peaks = {n: svc.publisher(PEAK, n, type_name="loadcomp.Peak") for n in node.names}
    cell = svc.cfg.cell

    def on_state(m: pb.TestState) -> list[Message]:
        node.on_test_state(m)
        return []

    # key → (type, handler); everything else is an estimate. A new message per sample: upb's
    # ParseFromString into a reused message keeps what it replaced in the message's arena (this
    # service grew 2.9 MB/min that way).
    inputs_by_key: dict[str, tuple[Any, Callable[[Any], list[Message]]]] = {
        f"{cell}/{WRENCH}": (pb.Wrench, node.on_wrench),
        f"{cell}/{POSE}": (pb.Pose, node.on_pose),
        f"{cell}/{TEST_STATE}": (pb.TestState, on_state),
        f"{cell}/{TRUTH}": (pb.Truth, node.on_truth),
    }
    estimate: tuple[Any, Callable[[Any], list[Message]]] = (pb.Estimate, node.on_estimate)
    d = svc.diag

    def handle(r: Received) -> None:  # in Zenoh's receive thread, one sample at a time
        d.received += 1
        cls, fn = inputs_by_key.get(r.key, estimate)
        try:
            out = fn(cls.FromString(r.payload))
        except Exception as err:  # noqa: BLE001 - count, never crash
            d.malformed += 1
            d.error(f"{r.key}: {err}")
            return
        for o in out:
            name = o.estimator  # type: ignore[attr-defined]
            (peaks if isinstance(o, pb.Peak) else forces)[name].put(o)
            d.published += 1

    inputs = svc.dispatch([WRENCH, f"{ESTIMATE}/*", POSE, TEST_STATE, TRUTH], handle)
    svc.ready()
    while not svc.wait(0.1):
        with inputs.lock:
            for event in svc.report_events(node.tare):
                if "refused" in event:
                    d.state = "not-compensating"
                elif event.startswith("tared"):
                    d.state = "ok"
            c = node.counters
            d.extra["late"] = c.late_forces
            d.extra["late_states"] = c.late_states
            d.extra["peaks"] = c.peaks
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
