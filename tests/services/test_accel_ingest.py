"""accel_ingest as a real process: the simulated cell's accelerometer (the MOT1100 and the 1 kHz
class) on ``ref/accel``, with its diag; the Phidgets source without a device exits with a clear
error."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

from tests.services.cellproc import Cell

pytestmark = pytest.mark.slow


@pytest.mark.parametrize(("device", "interval_ms"), [("mot1100", 10.0), ("lab1k", 1.0)])
def test_sim_source_publishes_the_tools_accelerometer(tmp_path: Path, device: str,
                                                      interval_ms: float) -> None:
    cell = Cell(tmp_path, accel_ingest={"source": "sim", "device_class": device})
    try:
        w = cell.watch("ref/accel", "diag/accel_ingest")
        cell.start("accel_ingest", "--epoch-ns", str(time.time_ns()))
        key = cell.key("ref", "accel")
        w.wait_for(key, lambda m: m.seq > 100, timeout=15)
        msgs = w.msgs(key)
        ts = np.array([m.timestamp_ms for m in msgs])
        steps = np.diff(ts)
        assert np.all(steps > 0)
        assert np.median(steps) == pytest.approx(interval_ms)
        g = np.array([[m.ax_g, m.ay_g, m.az_g] for m in msgs])
        assert np.all(np.abs(np.linalg.norm(g, axis=1) - 1.0) < 0.1)  # at rest before the test
        assert all(m.recv_time_ns > 0 and m.source_time_ns > 0 for m in msgs)
        d = w.wait_for(cell.key("diag", "accel_ingest"), lambda d: d.published > 100, timeout=5)
        assert d.extra["implausible"] == 0 and d.state == "ok"
    finally:
        cell.close()


def test_phidget_source_without_the_device_exits_with_the_reason(tmp_path: Path) -> None:
    cell = Cell(tmp_path, accel_ingest={"source": "phidget", "attach_timeout_ms": 300})
    try:
        cell.start("accel_ingest", wait=False)
        proc = cell.procs["accel_ingest"]
        assert proc.wait(timeout=30) == 1
        log = cell.log("accel_ingest")
        try:
            import Phidget22  # noqa: F401
        except ImportError:
            assert "pip install -e '.[phidget]'" in log, log
        else:
            assert "native library" in log or "no Phidgets accelerometer attached" in log, log
    finally:
        cell.close()


