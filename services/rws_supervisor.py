"""rws_supervisor: polls the RAPID test variables over RWS and publishes ``<cell>/test/state``.

One authenticated session, reused for every poll (cookies, one keep-alive connection); one request
per tick at ``poll_hz`` (the schedule is in :mod:`loadcomp.protocols.supervision`). A TestState is
published
on every change (flag, parameters, execution/controller state, reachability) with the run id,
latched (a late subscriber's query gets the current one).

Errors:
- no password configured on a real cell (``services.robot_sim`` disabled): one clear log line and
  exit code 2 before any request (ABB's factory default is for the simulated cell only). The log
  says where the password came from (file path, environment variable, or the simulated cell's
  default), never the password.
- 401 (wrong user/password, or an unreadable password file): one clear log line (never the
  password), diag state ``auth-failed``, polling stops; every ``auth_retry_s`` the password is
  re-read (environment/file) and one login is tried, so fixing the file resumes polling.
- 503 / timeout / connection or TLS failure: diag state ``unreachable`` (``session-limit`` when the
  controller's pool is full), TestState ``reachable = false`` once, exponential backoff from
  ``backoff_base_s`` to ``backoff_max_s``.
- controller restart (cookies refused): the digest handshake runs again (``extra.rws_logins``).
- a malformed answer (bad JSON, bad RAPID literal): counted as malformed, the last good value kept.
"""

from __future__ import annotations

import logging
import sys

from loadcomp.proto import loadcomp_pb2 as pb
from loadcomp.protocols.rws_client import (
    RwsAuthError,
    RwsClient,
    RwsError,
    RwsSessionLimit,
    RwsUnavailable,
)
from loadcomp.protocols.supervision import Backoff, Poller, TestTracker
from loadcomp.runtime.config import MissingSecretError, PipelineConfig, Secret
from loadcomp.runtime.service import Service, mono_ns, run_service, wall_ns
from loadcomp.runtime.topics import TEST_STATE

log = logging.getLogger("loadcomp")


def _read_password(cfg: PipelineConfig) -> Secret | None:
    """The configured password, or None (logged) when its file cannot be read; raises
    MissingSecretError when a real cell has none configured."""
    try:
        return cfg.rws_password()
    except OSError as err:
        log.error("cannot read the RWS password (file %s): %s", cfg.robot.rws_password_file,
                  err.strerror or type(err).__name__)
        return None


def _sleep(svc: Service, seconds: float) -> bool:
    """Wait ``seconds`` (s) publishing diag at least once a second; True if asked to stop."""
    end = mono_ns() + int(seconds * 1e9)
    while (left := end - mono_ns()) > 0:
        if svc.wait(min(left / 1e9, 0.25)):
            return True
        svc.publish_diag()
    return svc.stopping


def make_client(cfg: PipelineConfig, password: str) -> RwsClient:
    r, st = cfg.robot, cfg.rws_supervisor
    scheme = "https" if r.rws_version == 2 else "http"
    verify: bool | str = str(r.rws_ca_file) if r.rws_ca_file is not None else r.rws_verify
    return RwsClient(f"{scheme}://{r.host}:{r.rws_port}", r.rws_user, password,
                     version=r.rws_version, timeout_s=st.timeout_s, verify=verify)


def body(svc: Service) -> None:
    cfg = svc.cfg
    st, robot, names = cfg.rws_supervisor, cfg.robot, cfg.rws_supervisor.rapid
    try:
        secret = _read_password(cfg)
    except MissingSecretError as err:
        log.error("%s; not starting", err)
        raise SystemExit(2) from None
    source = secret.source if secret else f"file {robot.rws_password_file} (unreadable)"
    client = make_client(cfg, secret.value if secret else "")
    symbols = {"running": names.running, "depth": names.depth, "rate": names.rate,
               "count": names.count, "step": names.step}

    def read(item: str) -> str:
        svc.publish_diag()  # once a second even while a slow controller answers a full refresh
        if item == "exec":
            return client.execution_state()
        if item == "ctrl":
            return client.controller_state()
        return client.read_symbol(names.task, names.module, symbols[item])

    poller = Poller(read, refresh_every=st.refresh_every)
    tracker = TestTracker(cfg.cell)
    backoff = Backoff(base_s=st.backoff_base_s, cap_s=st.backoff_max_s)
    pub = svc.publisher(TEST_STATE, type_name="loadcomp.TestState", latched=True)
    period_ns = int(1e9 / st.poll_hz)
    d = svc.diag
    for k in ("rws_requests", "rws_logins", "backoff_s", "auth_failures"):
        d.extra[k] = 0
    auth_failed = secret is None
    log.info("polling RWS %d.0 at %s:%d every %.0f ms (user %r, password from %s)",
             robot.rws_version, robot.host, robot.rws_port, period_ns / 1e6, robot.rws_user,
             source)
    svc.ready()

    running = False

    def publish(msg: pb.TestState | None) -> None:
        nonlocal running
        if msg is not None:
            pub.put(msg)
            d.published += 1
            if msg.running != running:  # what a test engineer watches in the log
                running = msg.running
                log.info("test %s: run %s", "running" if running else "ended", msg.run_id)

    try:
        while not svc.stopping:
            t0 = mono_ns()
            delay_s = period_ns / 1e9
            if auth_failed and secret is None:
                d.state = "auth-failed"
                delay_s = st.auth_retry_s
            else:
                try:
                    snap = poller.poll()
                except RwsAuthError as err:
                    d.extra["auth_failures"] += 1
                    if not auth_failed:
                        log.error("RWS login refused for user %r: %s; polling stops, retrying "
                                  "every %.0f s with the password re-read from %s", robot.rws_user,
                                  err, st.auth_retry_s, source)
                    auth_failed = True
                    d.state = "auth-failed"
                    d.error(str(err))
                    poller.invalidate()
                    publish(tracker.update(wall_ns(), None))
                    delay_s = st.auth_retry_s
                except RwsUnavailable as err:
                    delay_s = backoff.next_delay()
                    d.state = "session-limit" if isinstance(err, RwsSessionLimit) else "unreachable"
                    if backoff.failures == 1:
                        log.warning("RWS unavailable: %s; backing off (cap %.1f s)", err,
                                    st.backoff_max_s)
                    d.error(str(err))
                    d.extra["backoff_s"] = delay_s
                    poller.invalidate()
                    publish(tracker.update(wall_ns(), None))
                except RwsError as err:
                    d.malformed += 1
                    d.error(str(err))
                else:
                    if auth_failed:
                        log.info("RWS login accepted again")
                    if backoff.failures:
                        log.info("RWS reachable again after %d failed attempts", backoff.failures)
                    auth_failed = False
                    backoff.reset()
                    d.state = "ok"
                    d.received += 1
                    d.extra["backoff_s"] = 0
                    publish(tracker.update(wall_ns(), snap))
            d.extra["rws_requests"] = client.requests_sent
            d.extra["rws_logins"] = client.logins
            svc.publish_diag()
            if _sleep(svc, max(0.0, delay_s - (mono_ns() - t0) / 1e9)):
                break
            if auth_failed:
                secret = _read_password(cfg)
                if secret is not None:
                    client.set_password(secret.value)
                    if secret.source != source:
                        source = secret.source
                        log.info("RWS password now from %s", source)
    finally:
        client.close()


def main(argv: list[str] | None = None) -> int:
    return run_service("rws_supervisor", body, argv)


if __name__ == "__main__":
    sys.exit(main())
