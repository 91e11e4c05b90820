"""compensator: wrench + estimates + test state → ``<cell>/force/<estimator>``.

``F_comp = F_mes + a_est · m_tool`` with the tool mass tared before the test; pairing of each force
sample with its delay-matched estimate by timestamps only (see :mod:`loadcomp.compensation`).
"""

from __future__ import annotations

import logging
import sys

from loadcomp.compensation import Compensator
from loadcomp.estimation import EstimatorBank
from loadcomp.proto import loadcomp_pb2 as pb
from loadcomp.service import Service, run_service
from loadcomp.topics import ESTIMATE, FORCE, TEST_STATE, WRENCH

log = logging.getLogger("loadcomp")


def make_compensator(svc: Service) -> Compensator:
    st = svc.cfg.compensator
    bank = EstimatorBank.from_settings(svc.cfg.estimator, live=True)
    return Compensator(
        delays_ns=bank.delays_ns(),
        bound_ns=round(st.bound_ms * 1e6),
        tare_window_ns=round(st.tare_window_s * 1e9),
        tare_max_std_n=st.tare_max_std_n,
        g_m_s2=st.g_m_s2,
        gain=st.gain,
        offset_n=st.offset_n,
    )


def body(svc: Service) -> None:
    comp = make_compensator(svc)
    pubs = {name: svc.publisher(FORCE, name, type_name="loadcomp.Force") for name in comp.matchers}
    cell = svc.cfg.cell
    k_wrench, k_state = f"{cell}/{WRENCH}", f"{cell}/{TEST_STATE}"
    inbox = svc.inbox([WRENCH, f"{ESTIMATE}/*", TEST_STATE])
    svc.ready()
    n_events = 0
    while not svc.stopping:
        r = inbox.get(timeout=0.1)
        if r is not None:
            svc.diag.received += 1
            try:
                if r.key == k_wrench:
                    out = comp.on_wrench(pb.Wrench.FromString(r.payload))
                elif r.key == k_state:
                    comp.on_test_state(pb.TestState.FromString(r.payload))
                    out = []
                else:
                    out = comp.on_estimate(pb.Estimate.FromString(r.payload))
            except Exception as err:  # noqa: BLE001 - count, never crash
                svc.diag.malformed += 1
                svc.diag.error(f"{r.key}: {err}")
                continue
            for f in out:
                pubs[f.estimator].put(f)
                svc.diag.published += 1
        while n_events < len(comp.events):
            log.info("%s", comp.events[n_events])
            svc.diag.error(comp.events[n_events]) if "refused" in comp.events[n_events] else None
            n_events += 1
        svc.diag.extra["late"] = sum(m.late for m in comp.matchers.values())
        if comp.tare is not None:
            svc.diag.extra["m_tool_kg"] = comp.tare.m_tool_kg
        svc.publish_diag()
    inbox.close()


def main(argv: list[str] | None = None) -> int:
    return run_service("compensator", body, argv)


if __name__ == "__main__":
    sys.exit(main())
