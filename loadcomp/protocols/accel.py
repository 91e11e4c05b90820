"""The tool accelerometer's ingest: readings in → ``RefAccel`` out, every fault counted; and the
Phidgets device behind it (pure logic here; ``services/accel_ingest.py`` is the process).

A reading is (device timestamp ms, acceleration x/y/z in g, host arrival wall and monotonic ns).
Per reading handed to :meth:`AccelIngestCore.on_reading`, exactly one of: published (``received``
and ``published``), or ``received`` and implausible (``extra['implausible_<reason>']``, dropped):

- ``value``: a number that is not finite;
- ``range``: an axis beyond ±``range_g`` (the sensor cannot report it: MOT1100 ±8 g);
- ``clock``: a timestamp not after the newest accepted one (time going back, or a repeat), or
  further ahead of it than the arrival times allow (elapsed monotonic time + ``max_ahead_ms``).

Silence longer than ``stale_ms`` (arrival times, and :meth:`poll` on the clock) makes the stream
stale: diag state ``stale``, ``stale_periods`` and a ``StreamState`` event (stream ``accel``),
and another when readings return. No clock is read here.

**Phidgets** (:class:`PhidgetAccelerometer`): the MOT1100_0 on a VINT hub through the
``phidget22`` package (``pip install -e '.[phidget]'``; imported only when this source is used):
``Accelerometer()``, optionally ``setDeviceSerialNumber``/``setHubPort``,
``setOnAccelerationChangeHandler(f)`` with ``f(channel, acceleration[3] in g, timestamp ms)``,
``openWaitForAttachment(ms)``, then ``setDataInterval(ms)`` — checked against the device's
``getMinDataInterval()`` (10 ms on the MOT1100). The handler runs on phidget22's thread; it stamps
the arrival and hands the reading over (a queue, in the service). It cannot be tested here without
the device (nor without the native library, ``libphidget22`` and ``libusb``); everything around it
is: the handler's conversion, the interval checks, the errors when the package, its native
library or the device is missing.
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from loadcomp.proto import loadcomp_pb2 as pb
from loadcomp.protocols.ingest import StaleWatch
from loadcomp.protocols.plausibility import CLOCK, RANGE, VALUE, count_implausible, init_counters
from loadcomp.runtime.config_devices import AccelIngestSettings
from loadcomp.runtime.diag import DiagCounters

MOT1100_MIN_INTERVAL_MS = 10
"""The MOT1100's shortest data interval (its MinDataInterval), ms."""


@dataclass
class AccelIngestCore:
    """Readings → :class:`RefAccel` messages (module docstring)."""

    range_g: float = 8.0
    stale_ns: int = 100_000_000
    max_ahead_ns: int = 200_000_000
    diag: DiagCounters = field(default_factory=DiagCounters)
    events: list[pb.StreamState] = field(default_factory=list)

    def __post_init__(self) -> None:
        init_counters(self.diag)
        self.watch = StaleWatch(self.stale_ns, self.diag)
        self.seq = 0
        self._last_ts: float | None = None
        self._last_mono: int | None = None
        self._n_events = 0

    @classmethod
    def from_settings(cls, st: AccelIngestSettings) -> AccelIngestCore:
        return cls(st.range_g, round(st.stale_ms * 1e6), round(st.max_ahead_ms * 1e6))

    def _event(self, wall_ns: int, stale: bool, silent_ns: int) -> None:
        self._n_events += 1
        self.events.append(pb.StreamState(
            seq=self._n_events, source_time_ns=wall_ns, recv_time_ns=wall_ns, stream="accel",
            stale=stale, silent_ns=silent_ns, last_seq=self.seq,
            next_seq=self.seq + 1 if not stale else 0, stale_periods=self.diag.stale_periods))

    def poll(self, now_mono_ns: int, now_wall_ns: int) -> bool:
        """Silence check on the clock; True when the stream just went stale (event queued)."""
        if not self.watch.poll(now_mono_ns):
            return False
        last = self.watch.last_ns if self.watch.last_ns is not None else now_mono_ns
        self._event(now_wall_ns, True, now_mono_ns - last)
        self.diag.error(f"accelerometer stale (no reading for {self.stale_ns / 1e6:.0f} ms)")
        return True

    def on_reading(self, timestamp_ms: float, g_xyz: tuple[float, float, float],
                   recv_wall_ns: int, recv_mono_ns: int, source_epoch_ns: int = 0
                   ) -> pb.RefAccel | None:
        """One reading; the message to publish, or None (counted). ``source_epoch_ns``: the
        device clock's zero on the wall clock, if known (the simulated cell's epoch), for
        ``source_time_ns``."""
        self.poll(recv_mono_ns, recv_wall_ns)
        d = self.diag
        d.received += 1
        if not all(math.isfinite(v) for v in (timestamp_ms, *g_xyz)):
            count_implausible(d, VALUE, f"accelerometer reading {timestamp_ms} ms {g_xyz}")
            return None
        if max(abs(v) for v in g_xyz) > self.range_g:
            count_implausible(d, RANGE, f"accelerometer reading {g_xyz} g beyond ±{self.range_g}")
            return None
        if self._last_ts is not None and self._last_mono is not None:
            if timestamp_ms <= self._last_ts:
                count_implausible(d, CLOCK, f"accelerometer timestamp {timestamp_ms} ms after "
                                  f"{self._last_ts} ms")
                return None
            ahead_ns = (timestamp_ms - self._last_ts) * 1e6 - (recv_mono_ns - self._last_mono)
            if ahead_ns > self.max_ahead_ns:
                count_implausible(d, CLOCK, f"accelerometer timestamp {timestamp_ms} ms is "
                                  f"{ahead_ns / 1e6:.0f} ms ahead of its arrival")
                return None
        self._last_ts, self._last_mono = timestamp_ms, recv_mono_ns
        self.seq += 1
        silent = self.watch.arrived(recv_mono_ns)
        if silent is not None:
            self._event(recv_wall_ns, False, silent)
        d.published += 1
        return pb.RefAccel(seq=self.seq, source_time_ns=source_epoch_ns + round(timestamp_ms * 1e6),
                           recv_time_ns=recv_wall_ns, timestamp_ms=timestamp_ms,
                           ax_g=g_xyz[0], ay_g=g_xyz[1], az_g=g_xyz[2])

    def take_events(self) -> list[pb.StreamState]:
        out, self.events = self.events, []
        return out


# --------------------------------------------------------------------------- Phidgets
class AccelSourceError(RuntimeError):
    """The accelerometer cannot be used: package, native library or device missing, or a
    setting the device refuses (the message says which and what to do)."""


Sink = Callable[[float, tuple[float, float, float]], None]


def check_interval(interval_ms: int, min_ms: float, max_ms: float | None = None) -> None:
    """Raise AccelSourceError unless the device accepts ``interval_ms``."""
    if interval_ms < min_ms:
        raise AccelSourceError(f"accel_ingest.data_interval_ms {interval_ms} is below the "
                               f"device's MinDataInterval {min_ms:g} ms")
    if max_ms is not None and interval_ms > max_ms:
        raise AccelSourceError(f"accel_ingest.data_interval_ms {interval_ms} is above the "
                               f"device's MaxDataInterval {max_ms:g} ms")


def acceleration_handler(sink: Sink) -> Callable[[Any, Any, float], None]:
    """phidget22's AccelerationChange handler ``f(channel, acceleration, timestamp)``: hands
    (timestamp ms, (x, y, z) g) to ``sink``."""

    def on_change(_channel: Any, acceleration: Any, timestamp: float) -> None:
        a = list(acceleration)
        if len(a) < 3:
            sink(float(timestamp), (math.nan, math.nan, math.nan))
            return
        sink(float(timestamp), (float(a[0]), float(a[1]), float(a[2])))

    return on_change


def _phidget22() -> Any:
    """The ``Phidget22.Devices.Accelerometer`` module (imported only here)."""
    try:
        mod = importlib.import_module("Phidget22.Devices.Accelerometer")
    except ImportError as err:
        raise AccelSourceError(
            "accel_ingest.source phidget needs the phidget22 package: "
            "pip install -e '.[phidget]' (and Phidgets' native library, libphidget22)"
        ) from err
    return mod


class PhidgetAccelerometer:
    """The Phidgets accelerometer channel (module docstring); ``sink`` gets every reading."""

    def __init__(self, st: AccelIngestSettings, sink: Sink,
                 factory: Callable[[], Any] | None = None) -> None:
        self.st = st
        self.sink = sink
        self._factory = factory
        self.channel: Any = None

    def open(self) -> None:
        """Create, attach and configure the channel (AccelSourceError with the reason)."""
        st = self.st
        try:
            factory = self._factory or _phidget22().Accelerometer
            ch = factory()
        except OSError as err:  # the wrapper loads libphidget22 (and libusb) on first use
            raise AccelSourceError(f"phidget22's native library cannot be loaded ({err}); "
                                   "install Phidgets' libphidget22 for this system") from err
        self.channel = ch
        if st.serial_number >= 0:
            ch.setDeviceSerialNumber(st.serial_number)
        if st.hub_port >= 0:
            ch.setHubPort(st.hub_port)
        ch.setOnAccelerationChangeHandler(acceleration_handler(self.sink))
        try:
            ch.openWaitForAttachment(st.attach_timeout_ms)
        except Exception as err:  # noqa: BLE001 - PhidgetException (timeout) or the library's
            raise AccelSourceError(
                f"no Phidgets accelerometer attached within {st.attach_timeout_ms} ms "
                f"(serial {st.serial_number}, hub port {st.hub_port}): {err}") from err
        check_interval(st.data_interval_ms, float(ch.getMinDataInterval()),
                       float(ch.getMaxDataInterval()))
        ch.setDataInterval(st.data_interval_ms)

    def close(self) -> None:
        if self.channel is not None:
            try:
                self.channel.close()
            finally:
                self.channel = None


__all__ = ["MOT1100_MIN_INTERVAL_MS", "AccelIngestCore", "AccelSourceError",
           "PhidgetAccelerometer", "acceleration_handler", "check_interval"]
