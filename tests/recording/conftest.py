"""Fixtures of the recording tests: a synthetic recording and a cell of service processes."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from foxglove_schemas_protobuf.Log_pb2 import Log as FoxgloveLog

from loadcomp.proto import loadcomp_pb2 as pb
from loadcomp.recording.mcapio import RecordingWriter

T0_NS = 1_800_000_000_000_000_000  # 2027-01-15, a fixed epoch: no wall clock in the fixtures


def synthetic_messages(seconds: float = 2.0, cell: str = "cell1") -> list[tuple[str, Any, int]]:
    """(topic, message, log_time ns) in log-time order: poses 250 Hz, wrenches 1 kHz, a test state
    rising at 0.5 s and falling at the end, one diag per second, two log records."""
    out: list[tuple[str, Any, int]] = []
    n_ms = int(seconds * 1000)
    for ms in range(n_ms):
        t = T0_NS + ms * 1_000_000
        out.append((f"{cell}/ft/wrench",
                    pb.Wrench(seq=ms + 1, recv_time_ns=t, source_time_ns=t, fz_n=-0.01 * ms,
                              force_n=0.01 * ms), t))
        if ms % 4 == 0:
            out.append((f"{cell}/robot/pose",
                        pb.Pose(seq=ms // 4 + 1, recv_time_ns=t, source_time_ns=t,
                                z_mm=100.0 - 0.01 * ms), t))
        if ms == 500:
            out.append((f"{cell}/test/state",
                        pb.TestState(seq=1, recv_time_ns=t, running=True, depth_mm=50,
                                     rate_cpm=100, run_id=f"{cell}-20270115T080000Z",
                                     reachable=True), t))
        if ms % 1000 == 999:
            out.append((f"{cell}/diag/egm_ingest",
                        pb.Diag(service="egm_ingest", seq=ms // 1000 + 1, recv_time_ns=t,
                                published=ms // 4 + 1), t))
        if ms in (10, n_ms - 10):
            log = FoxgloveLog(level=FoxgloveLog.INFO, message=f"synthetic record at {ms} ms",
                              name="egm_ingest", file="synthetic.py", line=ms)
            log.timestamp.seconds, log.timestamp.nanos = divmod(t, 1_000_000_000)
            out.append((f"{cell}/log/egm_ingest", log, t))
    t_end = T0_NS + n_ms * 1_000_000
    out.append((f"{cell}/test/state",
                pb.TestState(seq=2, recv_time_ns=t_end, running=False,
                             run_id=f"{cell}-20270115T080000Z", reachable=True), t_end))
    return out


def write_synthetic(path: Path, seconds: float = 2.0, *, checkpoint_every: int = 0,
                    finish: bool = True) -> list[tuple[str, Any, int]]:
    """Write :func:`synthetic_messages` to ``path``; ``checkpoint_every`` > 0 closes a chunk every
    that many messages (as the recorder's flush does)."""
    msgs = synthetic_messages(seconds)
    w = RecordingWriter(path)
    w.metadata("pipeline", {"config_json": "{}"})
    for i, (topic, msg, t) in enumerate(msgs, 1):
        w.write(topic, msg, t)
        if checkpoint_every and i % checkpoint_every == 0:
            w.checkpoint(fsync=False)
    if finish:
        w.finish()
    else:
        w.abandon()  # as if the process died: no summary, the open chunk lost
    return msgs
