"""rws_supervisor: polls the RAPID test variables over RWS and publishes ``<cell>/test/state``.

One authenticated session, reused for every poll (cookies); 401 → a clear log line and polling stops
until the credentials are fixed (the service keeps publishing diag); 503/timeouts → exponential
backoff with a cap; a controller restart (cookies rejected) → digest re-authentication.
"""

from __future__ import annotations

import logging
import sys
import time

from loadcomp.rws_client import RwsAuthError, RwsClient, RwsError, RwsUnavailable
from loadcomp.service import Service, run_service, wall_ns
from loadcomp.supervision import Backoff, TestTracker
from loadcomp.topics import TEST_STATE

log = logging.getLogger("loadcomp")


def body(svc: Service) -> None:
    cfg = svc.cfg
    st, robot = cfg.rws_supervisor, cfg.robot
    scheme = "https" if robot.rws_version == 2 else "http"
    client = RwsClient(
        f"{scheme}://{robot.host}:{robot.rws_port}", robot.rws_user, robot.rws_password(),
        version=robot.rws_version, timeout_s=st.timeout_s,
    )
    names = st.rapid
    symbols = {"running": names.running, "depth": names.depth, "rate": names.rate,
               "count": names.count, "step": names.step}
    tracker = TestTracker(cfg.cell)
    backoff = Backoff(cap_s=st.backoff_max_s)
    pub = svc.publisher(TEST_STATE, type_name="loadcomp.TestState")
    period = 1.0 / st.poll_hz
    auth_failed = False
    svc.ready()
    try:
        while not svc.stopping:
            t_start = time.monotonic()
            try:
                literals = {k: client.read_symbol(names.task, names.module, s) for k, s in symbols.items()}
                exec_state = client.execution_state()
                ctrl_state = client.controller_state()
            except RwsAuthError as err:
                if not auth_failed:
                    log.error("RWS login refused: %s; polling stops until the credentials are fixed", err)
                svc.diag.error(str(err))
                svc.diag.state = "auth-failed"
                auth_failed = True
                svc.publish_diag()
                svc.wait(st.backoff_max_s)
                continue
            except RwsUnavailable as err:
                delay = backoff.next_delay()
                svc.diag.error(str(err))
                svc.diag.state = "unreachable"
                svc.diag.extra["backoff_s"] = delay
                msg = tracker.update(wall_ns(), None)
                if msg is not None:
                    pub.put(msg)
                    svc.diag.published += 1
                svc.publish_diag()
                svc.wait(delay)
                continue
            except RwsError as err:
                svc.diag.malformed += 1
                svc.diag.error(str(err))
                svc.publish_diag()
                svc.wait(period)
                continue
            if auth_failed:
                log.info("RWS login accepted again")
            auth_failed = False
            backoff.reset()
            svc.diag.state = "ok"
            svc.diag.received += 1
            try:
                msg = tracker.update(wall_ns(), literals, exec_state, ctrl_state)
            except RwsError as err:
                svc.diag.malformed += 1
                svc.diag.error(str(err))
                msg = None
            if msg is not None:
                pub.put(msg)
                svc.diag.published += 1
            svc.diag.extra["rws_requests"] = client.requests_sent
            svc.publish_diag()
            svc.wait(max(0.0, period - (time.monotonic() - t_start)))
    finally:
        client.close()


def main(argv: list[str] | None = None) -> int:
    return run_service("rws_supervisor", body, argv)


if __name__ == "__main__":
    sys.exit(main())
