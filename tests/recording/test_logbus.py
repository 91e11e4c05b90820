"""The Zenoh log handler: foxglove.Log records, never blocking, never calling Zenoh from emit,
secrets redacted; and the bounded receive queue that keeps the recorder off the live path."""

from __future__ import annotations

import logging
import time

import zenoh
from foxglove_schemas_protobuf.Log_pb2 import Log as FoxgloveLog

from loadcomp.proto import loadcomp_pb2 as pb
from loadcomp.runtime.bus import Inbox, Publisher, open_session
from loadcomp.runtime.config import ZenohSettings, parse_config
from loadcomp.runtime.logbus import Redactor, ZenohLogHandler, configured_secrets, foxglove_level
from loadcomp.runtime.topics import message_class
from tests.helpers import free_port


def _record(msg: str, level: int = logging.INFO, name: str = "loadcomp") -> logging.LogRecord:
    return logging.LogRecord(name, level, "/src/x.py", 42, msg, None, None)


def test_records_become_foxglove_logs_without_touching_zenoh() -> None:
    h = ZenohLogHandler("egm_ingest")  # no session attached: emit only queues
    logger = logging.getLogger("tests.logbus")
    logger.propagate, logger.level = False, logging.DEBUG
    logger.addHandler(h)
    try:
        logger.handle(_record("EGM stream stale (no datagram for 50 ms)", logging.WARNING))
        logger.debug("debug noise")  # below the handler's INFO level
        h.handle(_record("a zenoh internal line", logging.ERROR, name="zenoh.net"))  # filtered
    finally:
        logger.removeHandler(h)
    assert h.pending() == 1
    payload = h._q.get_nowait()
    log = FoxgloveLog.FromString(payload)
    assert log.level == FoxgloveLog.WARNING and log.name == "egm_ingest"
    assert log.message.startswith("EGM stream stale") and (log.file, log.line) == ("/src/x.py", 42)
    assert log.timestamp.seconds > 0
    assert message_class("cell1/log/egm_ingest") is FoxgloveLog
    assert [foxglove_level(x) for x in (10, 20, 30, 40, 50)] == [1, 2, 3, 4, 5]
    h.close()


def test_a_full_queue_drops_and_counts_instead_of_blocking() -> None:
    h = ZenohLogHandler("x", maxsize=5)
    for i in range(12):
        h.handle(_record(f"line {i}"))
    assert h.pending() == 5 and h.dropped == 7
    h.close()


def test_credentials_never_leave_the_process(monkeypatch: object) -> None:
    cfg = parse_config({})
    secrets = configured_secrets(cfg)  # ABB's default RWS password unless the env sets one
    assert secrets
    r = Redactor(secrets)
    for text in (
        f"login failed for Default User with {secrets[0]}",
        "GET /rw?x=1 password=hunter2&user=a",
        'config {"usrpwd": "zenoh-secret"}',
        "Authorization: Digest username=\"Default User\", response=\"6629fae49393a053\"",
        "api_key: 0123456789abcdef",
    ):
        out = r(text)
        assert "***" in out, text
        for leaked in (secrets[0], "hunter2", "zenoh-secret", "6629fae49393a053", "0123456789"):
            assert leaked not in out, (text, out)
    assert r("polling RWS as 'Default User' (password from env X)") == (
        "polling RWS as 'Default User' (password from env X)"
    )
    h = ZenohLogHandler("rws_supervisor", redact=r)
    h.handle(_record(f"auth with {secrets[0]} refused"))
    assert secrets[0] not in FoxgloveLog.FromString(h._q.get_nowait()).message
    h.close()


def test_published_on_the_bus_from_its_own_thread() -> None:
    st = ZenohSettings(router_listen=[f"tcp/127.0.0.1:{free_port()}"])
    st.connect = st.router_listen
    router = open_session(st, router=True)
    a = b = None
    try:
        a, b = open_session(st), open_session(st)
        inbox = Inbox(b, ["cell1/log/**"])
        h = ZenohLogHandler("svc")
        h.attach(a, "cell1/log/svc")
        deadline = time.monotonic() + 10
        got: list[FoxgloveLog] = []
        i = 0
        while not got and time.monotonic() < deadline:  # until the route exists
            h.handle(_record(f"hello {i}"))
            i += 1
            r = inbox.get(timeout=0.1)
            if r is not None:
                assert r.key == "cell1/log/svc" and "foxglove.Log" in r.encoding
                got.append(FoxgloveLog.FromString(r.payload))
        assert got and got[0].message.startswith("hello")
        h.close()
        assert h.publish_errors == 0
    finally:
        for s in (a, b, router):
            if s is not None:
                s.close()


def test_bounded_inbox_drops_and_counts_and_never_blocks_the_publisher() -> None:
    """The recorder's queue: a consumer that does not keep up costs drops (counted), never a
    stalled publisher (the Zenoh callback only tries to enqueue)."""
    st = ZenohSettings(router_listen=[f"tcp/127.0.0.1:{free_port()}"])
    st.connect = st.router_listen
    router = open_session(st, router=True)
    a = b = None
    try:
        a, b = open_session(st), open_session(st)
        inbox = Inbox(b, ["cell1/**"], maxsize=50)
        pub = Publisher(a, "cell1/robot/pose", "loadcomp.Pose")
        deadline = time.monotonic() + 10
        while inbox.qsize() == 0 and time.monotonic() < deadline:  # route up
            pub.put(pb.Pose(seq=0))
            time.sleep(0.02)
        while inbox.get_nowait() is not None:
            pass
        sent_before, start_drops = pub.count, inbox.dropped
        n = 3000
        for i in range(n):  # nobody drains the inbox meanwhile; BLOCK publisher must not stall
            pub.put(pb.Pose(seq=i + 1))
        deadline = time.monotonic() + 15
        while inbox.qsize() + inbox.dropped - start_drops < n and time.monotonic() < deadline:
            time.sleep(0.05)
        assert pub.count == sent_before + n
        assert inbox.qsize() == 50
        assert inbox.dropped - start_drops == n - 50
        first = inbox.get_nowait()
        assert first is not None and pb.Pose.FromString(first.payload).seq == 1  # the oldest kept
        assert inbox.callback_errors == 0
    finally:
        for s in (a, b, router):
            if s is not None:
                s.close()
    _ = zenoh  # the sessions above are real Zenoh sessions on loopback
