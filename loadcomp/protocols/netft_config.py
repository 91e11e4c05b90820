"""``<cell>/ft/config``: what the Net F/T box says about its stream, and what the stream does.

:func:`config_message` turns the box's settings (netftapi2.xml, or the ingest's settings for a box
without a web server) and the ingest's view of the stream (mode, limits, measured rate, session)
into a :class:`NetFtConfig`; :class:`ConfigAnnouncer` decides when to publish it: at start, whenever
it changes (:func:`config_key`; the measured rate aside: it moves in its last digits) and once a
second, so every recording file and every late subscriber has it. No clock is read here.
"""

from __future__ import annotations

from loadcomp.proto import loadcomp_pb2 as pb
from loadcomp.protocols.ingest import RdtIngestCore
from loadcomp.protocols.netft_xml import FILTER_CUTOFF_HZ, force_unit, torque_unit

PAGE = "netftapi2.xml"
SETTINGS = "config"


def config_message(core: RdtIngestCore, *, source: str, read_ns: int) -> pb.NetFtConfig:
    """The :class:`NetFtConfig` of the core's calibration and stream (``seq``/``recv_time_ns``
    unset). ``source``: :data:`PAGE` or :data:`SETTINGS`; ``read_ns``: wall ns of the reading."""
    cal = core.calibration
    fs, ts = cal.force_scale_n(), cal.torque_scale_nm()
    cutoff = FILTER_CUTOFF_HZ.get(cal.filter_index)
    limits = [c * (fs if i < 3 else ts) for i, c in enumerate(core.count_limits)]
    return pb.NetFtConfig(
        source_time_ns=read_ns, source=source, rdt_rate_hz=cal.rdt_rate_hz,
        buffer_size=cal.buffer_size, filter_index=cal.filter_index,
        filter_cutoff_hz=cutoff or 0.0, counts_per_force=cal.counts_per_force,
        counts_per_torque=cal.counts_per_torque, force_unit=force_unit(cal.force_unit),
        torque_unit=torque_unit(cal.torque_unit), force_scale_n=fs, torque_scale_nm=ts,
        rating=[r or 0.0 for r in cal.rating_n()] if cal.max_rating else [], limit=limits,
        mode="buffered" if core.buffered else "realtime",
        records_per_datagram=core.records_per_datagram, measured_rate_hz=core.rate.rate_hz,
        rate_mismatch=core.rate.mismatch(cal.rdt_rate_hz, core.limits.rate_tolerance),
        product=cal.product, serial=cal.serial, session=core.session,
    )


def config_key(core: RdtIngestCore) -> tuple[object, ...]:
    """What, changed, makes ``ft/config`` due at once (the measured rate's last digits do not)."""
    cal = core.calibration
    return (cal, core.session, core.buffered, core.records_per_datagram,
            core.rate.mismatch(cal.rdt_rate_hz, core.limits.rate_tolerance))


class ConfigAnnouncer:
    """Publication schedule of ``ft/config``: at start, on every change of :func:`config_key`, and
    once a ``period_ns``."""

    def __init__(self, period_ns: int = 1_000_000_000) -> None:
        self.period_ns = period_ns
        self.seq = 0
        self._key: tuple[object, ...] | None = None
        self._next_ns = 0

    def next(self, key: tuple[object, ...], now_wall_ns: int) -> int | None:
        """The ``seq`` of the message to publish now, or None (nothing due)."""
        if key == self._key and now_wall_ns < self._next_ns:
            return None
        self._key = key
        self._next_ns = now_wall_ns + self.period_ns
        self.seq += 1
        return self.seq
