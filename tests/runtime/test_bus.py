"""Zenoh configs written by loadcomp: loopback only, no multicast, optional user/password auth."""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest

from loadcomp.proto import loadcomp_pb2 as pb
from loadcomp.runtime.bus import (
    Dispatcher,
    Inbox,
    Publisher,
    Received,
    open_session,
    publish_stamp,
    zenoh_config,
)
from loadcomp.runtime.config import ZenohSettings
from tests.helpers import free_port


def _settings(port: int, **kw: object) -> ZenohSettings:
    ep = f"tcp/127.0.0.1:{port}"
    return ZenohSettings(router_listen=[ep], connect=[ep], **kw)  # type: ignore[arg-type]


def test_configs_disable_multicast_and_use_loopback() -> None:
    for router in (False, True):
        conf = json.loads(
            zenoh_config(_settings(7447), router=router).get_json("scouting/multicast")
        )
        assert conf["enabled"] is False
        listen = json.loads(
            zenoh_config(_settings(7447), router=router).get_json("listen/endpoints")
        )
        assert all("127.0.0.1" in ep for ep in listen)


def test_messages_carry_the_publish_stamp() -> None:
    st = _settings(free_port())
    router, a, b = open_session(st, router=True), None, None
    try:
        a, b = open_session(st), open_session(st)
        inbox = Inbox(b, ["t/**"])
        pub = Publisher(a, "t/pose", "loadcomp.Pose")
        time.sleep(0.3)
        before = time.time_ns()
        pub.put(pb.Pose(seq=7))
        r = inbox.get(timeout=2.0)
        assert r is not None and pb.Pose.FromString(r.payload).seq == 7
        assert r.pub_time_ns is not None and before <= r.pub_time_ns <= r.arrival_ns
        assert publish_stamp(None) is None
    finally:
        for s in (a, b, router):
            if s is not None:
                s.close()


def _shm_segments() -> set[str]:
    """Zenoh's shared-memory segments mapped into this process (Linux: /dev/shm/*.zenoh)."""
    with open("/proc/self/maps") as f:
        return {line.split()[-1] for line in f if line.rstrip().endswith(".zenoh")}


@pytest.mark.skipif(not Path("/proc/self/maps").exists(), reason="reads /proc/self/maps")
def test_large_samples_go_over_the_link_not_through_shared_memory() -> None:
    # Zenoh's default maps a 16 MB pool for a sample above 3 KB: the services' memory grew by
    # those pools; ours carry every sample over loopback TCP and map none
    st = _settings(free_port())
    before = _shm_segments()
    router, a, b = open_session(st, router=True), None, None
    try:
        a, b = open_session(st), open_session(st)
        inbox = Inbox(b, ["t/**"])
        pub = Publisher(a, "t/batch", "loadcomp.WrenchBatch")
        batch = pb.WrenchBatch(wrenches=[pb.Wrench(seq=i, fz_n=float(i)) for i in range(2000)])
        assert batch.ByteSize() > 16_000
        time.sleep(0.3)
        pub.put(batch)
        r = inbox.get(timeout=2.0)
        assert r is not None and pb.WrenchBatch.FromString(r.payload) == batch
        assert _shm_segments() - before == set()
    finally:
        for s in (a, b, router):
            if s is not None:
                s.close()


def test_peers_link_directly_and_the_dispatcher_serialises_and_counts_errors() -> None:
    st = _settings(free_port())
    assert st.mode == "peer" and st.listen == ["tcp/127.0.0.1:0"]
    router, a, b = open_session(st, router=True), None, None
    try:
        a, b = open_session(st), open_session(st)
        got: list[int] = []
        inside = [0]

        def handle(r: Received) -> None:
            inside[0] += 1
            try:
                assert inside[0] == 1, "two samples handled at once"
                seq = pb.Pose.FromString(r.payload).seq
                if seq == 3:
                    raise RuntimeError("bad sample")
                got.append(seq)
            finally:
                inside[0] -= 1

        d = Dispatcher(b, ["t/a", "t/b"], handle)
        pa, pb_ = Publisher(a, "t/a", "loadcomp.Pose"), Publisher(a, "t/b", "loadcomp.Pose")
        time.sleep(0.3)
        for i in range(1, 201):
            (pa if i % 2 else pb_).put(pb.Pose(seq=i))
        deadline = time.monotonic() + 5
        while len(got) < 199 and time.monotonic() < deadline:
            time.sleep(0.02)
        d.close()
        assert sorted(got) == [i for i in range(1, 201) if i != 3]
        assert d.handler_errors == 1
        # a direct link: the subscriber's session sees the publisher's as a peer, not via the router
        assert a.info.zid() in b.info.peers_zid()
    finally:
        for s in (a, b, router):
            if s is not None:
                s.close()


def test_user_password_authentication(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / "users").write_text("cell:s3cret\n")
    port = free_port()
    monkeypatch.setenv("LC_ZPW", "s3cret")
    good = _settings(port, user="cell", password_env="LC_ZPW", dictionary_file=tmp_path / "users")
    router = open_session(good, router=True)
    try:
        open_session(good).close()
        monkeypatch.setenv("LC_ZPW", "wrong")
        with pytest.raises(Exception, match="Unable to connect|close message"):  # client | peer
            open_session(good)
    finally:
        router.close()
