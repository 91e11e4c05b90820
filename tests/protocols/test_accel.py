"""The accelerometer's ingest core (plausibility, stale) and the Phidgets source without the
device: the handler's conversion, the interval checks, the errors when something is missing."""

from __future__ import annotations

import math
from typing import Any

import pytest

from loadcomp.protocols.accel import (
    MOT1100_MIN_INTERVAL_MS,
    AccelIngestCore,
    AccelSourceError,
    PhidgetAccelerometer,
    acceleration_handler,
    check_interval,
)
from loadcomp.runtime.config import AccelIngestSettings, PipelineConfig

MS = 1_000_000


def _core() -> AccelIngestCore:
    return AccelIngestCore(range_g=8.0, stale_ns=100 * MS, max_ahead_ns=200 * MS)


def test_readings_are_published_and_implausible_ones_counted_and_dropped() -> None:
    core = _core()
    ok = core.on_reading(10.0, (0.01, 0.0, 1.0), 5_000 * MS, 1_000 * MS, source_epoch_ns=7)
    assert ok is not None and ok.seq == 1 and ok.timestamp_ms == 10.0 and ok.az_g == 1.0
    assert ok.source_time_ns == 7 + 10 * MS and ok.recv_time_ns == 5_000 * MS
    bad = [
        (20.0, (math.nan, 0.0, 1.0), "value"),
        (20.0, (0.0, 0.0, 9.5), "range"),
        (10.0, (0.0, 0.0, 1.0), "clock"),     # a repeat of the last timestamp
        (5.0, (0.0, 0.0, 1.0), "clock"),      # time going back
        (900.0, (0.0, 0.0, 1.0), "clock"),    # 890 ms ahead after 10 ms of arrivals
    ]
    for ts, g, reason in bad:
        assert core.on_reading(ts, g, 5_010 * MS, 1_010 * MS) is None, reason
    d = core.diag
    assert d.extra["implausible_value"] == 1 and d.extra["implausible_range"] == 1
    assert d.extra["implausible_clock"] == 3 and d.extra["implausible"] == 5
    nxt = core.on_reading(20.0, (0.0, 0.0, 1.0), 5_010 * MS, 1_010 * MS)
    assert nxt is not None and nxt.seq == 2  # the stream's state never moved on a bad one
    assert d.received == 7 and d.published == 2


def test_silence_makes_the_stream_stale_and_a_reading_brings_it_back() -> None:
    core = _core()
    core.on_reading(0.0, (0.0, 0.0, 1.0), 0, 0)
    assert not core.poll(90 * MS, 90 * MS)
    assert core.poll(150 * MS, 150 * MS) and core.diag.state == "stale"
    assert core.diag.stale_periods == 1
    core.on_reading(300.0, (0.0, 0.0, 1.0), 300 * MS, 300 * MS)
    ev = core.take_events()
    assert [e.stale for e in ev] == [True, False] and ev[1].silent_ns == 300 * MS
    assert all(e.stream == "accel" for e in ev) and core.diag.state == "ok"


def test_the_phidget_handler_hands_over_timestamp_and_g() -> None:
    got: list[tuple[float, tuple[float, float, float]]] = []
    f = acceleration_handler(lambda ts, g: got.append((ts, g)))
    f(object(), [0.01, -0.02, 0.99], 1234.0)  # phidget22 calls f(channel, acceleration, ts)
    assert got == [(1234.0, (0.01, -0.02, 0.99))]
    f(object(), [1.0], 1244.0)  # a malformed event becomes a non-finite reading (counted)
    assert all(math.isnan(v) for v in got[1][1])


def test_data_interval_is_checked_against_the_device() -> None:
    check_interval(10, MOT1100_MIN_INTERVAL_MS, 1000)
    with pytest.raises(AccelSourceError, match="below the device's MinDataInterval 10"):
        check_interval(5, MOT1100_MIN_INTERVAL_MS, 1000)
    with pytest.raises(AccelSourceError, match="above"):
        check_interval(2000, MOT1100_MIN_INTERVAL_MS, 1000)
    with pytest.raises(ValueError, match="data_interval_ms"):
        PipelineConfig.model_validate({"accel_ingest": {"data_interval_ms": 0}})


class FakeChannel:
    """Stands in for phidget22's Accelerometer where only the call sequence is checked."""

    def __init__(self, attach: bool = True, min_ms: float = 10.0) -> None:
        self.calls: list[tuple[str, Any]] = []
        self.attach, self.min_ms = attach, min_ms

    def __getattr__(self, name: str) -> Any:
        def call(*args: Any) -> Any:
            self.calls.append((name, args))
            if name == "openWaitForAttachment" and not self.attach:
                raise RuntimeError("PhidgetException 0x03 (Timed Out)")
            if name == "getMinDataInterval":
                return self.min_ms
            if name == "getMaxDataInterval":
                return 60000.0
            return None
        return call


def test_open_attaches_then_sets_the_interval_and_says_why_it_cannot() -> None:
    st = AccelIngestSettings(source="phidget", data_interval_ms=10, hub_port=2)
    ch = FakeChannel()
    dev = PhidgetAccelerometer(st, lambda ts, g: None, factory=lambda: ch)
    dev.open()
    names = [c[0] for c in ch.calls]
    assert names.index("openWaitForAttachment") < names.index("setDataInterval")
    assert ("setHubPort", (2,)) in ch.calls and ("setDataInterval", (10,)) in ch.calls
    assert "setDeviceSerialNumber" not in names  # -1: any hub
    dev.close()
    with pytest.raises(AccelSourceError, match="no Phidgets accelerometer attached within 5000"):
        PhidgetAccelerometer(st, lambda ts, g: None,
                             factory=lambda: FakeChannel(attach=False)).open()
    with pytest.raises(AccelSourceError, match="MinDataInterval 20"):
        PhidgetAccelerometer(st, lambda ts, g: None,
                             factory=lambda: FakeChannel(min_ms=20.0)).open()


@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")  # phidget22's
# own __del__ fails when its native library is missing
def test_without_the_native_library_or_the_package_the_error_says_what_to_install() -> None:
    st = AccelIngestSettings(source="phidget")

    def no_lib() -> Any:
        raise OSError("libphidget22.so.0: cannot open shared object file")

    with pytest.raises(AccelSourceError, match="native library"):
        PhidgetAccelerometer(st, lambda ts, g: None, factory=no_lib).open()
    try:
        import Phidget22  # noqa: F401
    except ImportError:
        with pytest.raises(AccelSourceError, match=r"pip install -e '\.\[phidget\]'"):
            PhidgetAccelerometer(st, lambda ts, g: None).open()
    else:  # the real package here, without a device (and usually without libusb): a clear error
        with pytest.raises(AccelSourceError, match="native library|no Phidgets accelerometer"):
            PhidgetAccelerometer(st.model_copy(update={"attach_timeout_ms": 200}),
                                 lambda ts, g: None).open()
