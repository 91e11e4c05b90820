"""foxglove_bridge: a plain WebSocket client speaking the Foxglove protocol (``websockets``, no
Foxglove code) connects, lists the channels, subscribes and decodes messages with the advertised
schemas only."""

from __future__ import annotations

import base64
import json
import struct
import threading
import time
from collections.abc import Callable
from typing import Any

from foxglove_schemas_protobuf.Log_pb2 import Log as FoxgloveLog
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from websockets.sync.client import connect

from loadcomp.proto import loadcomp_pb2 as pb
from loadcomp.runtime.bus import Publisher
from tests.helpers import free_port
from tests.recording.conftest import T0_NS
from tests.services.cellproc import Cell

SUBPROTOCOL = "foxglove.sdk.v1"  # what foxglove-sdk 0.30 accepts (foxglove.websocket.v1: refused)


def _decoder(channel: dict[str, Any]) -> Any:
    """A message class built from the advertised schema alone (base64 FileDescriptorSet)."""
    assert channel["encoding"] == "protobuf" and channel["schemaEncoding"] == "protobuf"
    fds = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(channel["schema"]))
    pool = descriptor_pool.DescriptorPool()
    for fd in fds.file:
        pool.Add(fd)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(channel["schemaName"]))


def test_a_websocket_client_lists_subscribes_and_decodes(cell_factory: Callable[..., Cell]) -> None:
    port = free_port()
    cell = cell_factory(services={"foxglove_bridge": {"enabled": True}},
                        foxglove_bridge={"port": port})
    cell.start("foxglove_bridge")
    pose_pub = Publisher(cell.session, cell.key("robot/pose"), "loadcomp.Pose")
    log_pub = Publisher(cell.session, cell.key("log", "egm_ingest"), "foxglove.Log")
    stop = threading.Event()

    def feed() -> None:  # the live stream, until the test has what it needs
        i = 0
        while not stop.is_set():
            i += 1
            t = T0_NS + i * 4_000_000
            pose_pub.put(pb.Pose(seq=i, recv_time_ns=t, z_mm=100.0 + i))
            if i % 25 == 0:
                log = FoxgloveLog(level=FoxgloveLog.INFO, message=f"line {i}", name="egm_ingest")
                log.timestamp.seconds, log.timestamp.nanos = divmod(t, 1_000_000_000)
                log_pub.put(log)
            time.sleep(0.004)

    feeder = threading.Thread(target=feed, daemon=True)
    feeder.start()
    try:
        with connect(f"ws://127.0.0.1:{port}", subprotocols=[SUBPROTOCOL],  # type: ignore[list-item]
                     open_timeout=10) as ws:
            assert ws.subprotocol == SUBPROTOCOL
            info = json.loads(ws.recv(timeout=10))
            assert info["op"] == "serverInfo" and "cell1" in info["name"]
            channels: dict[str, dict[str, Any]] = {}
            deadline = time.monotonic() + 20
            while not {cell.key("robot/pose"), cell.key("log/egm_ingest")} <= set(channels):
                assert time.monotonic() < deadline, f"advertised so far: {sorted(channels)}"
                msg = ws.recv(timeout=10)
                if isinstance(msg, str) and json.loads(msg)["op"] == "advertise":
                    for ch in json.loads(msg)["channels"]:
                        channels[ch["topic"]] = ch
            pose_ch, log_ch = channels[cell.key("robot/pose")], channels[cell.key("log/egm_ingest")]
            assert pose_ch["schemaName"] == "loadcomp.Pose"
            assert log_ch["schemaName"] == "foxglove.Log"
            decoders = {1: _decoder(pose_ch), 2: _decoder(log_ch)}
            ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                {"id": 1, "channelId": pose_ch["id"]}, {"id": 2, "channelId": log_ch["id"]}]}))
            got: dict[int, list[tuple[int, Any]]] = {1: [], 2: []}
            while len(got[1]) < 50 or len(got[2]) < 2:
                assert time.monotonic() < deadline + 20, {k: len(v) for k, v in got.items()}
                msg = ws.recv(timeout=10)
                if isinstance(msg, bytes) and msg[0] == 0x01:  # MessageData
                    sub, log_time = struct.unpack_from("<IQ", msg, 1)
                    got[sub].append((log_time, decoders[sub].FromString(msg[13:])))
    finally:
        stop.set()
        feeder.join(5)
    poses = got[1]
    seqs = [m.seq for _, m in poses]
    assert seqs == sorted(seqs) and all(m.z_mm == 100.0 + m.seq for _, m in poses)
    assert all(lt == m.recv_time_ns for lt, m in poses)  # log_time = the message's receive time
    assert all(m.message.startswith("line ") for _, m in got[2])
    assert cell.stop("foxglove_bridge") == 0
