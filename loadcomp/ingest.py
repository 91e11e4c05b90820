"""Socket-free logic of the two ingest services: datagram in → message out, every fault counted.

A malformed datagram is counted and skipped; a datagram from a foreign address is counted as rejected;
sequence gaps, duplicates and late arrivals are counted (across the 32-bit wrap); a silent stream is
flagged stale. No clock is read here: callers pass the receive times.
"""

from __future__ import annotations

from dataclasses import dataclass

from loadcomp.diag import DiagCounters
from loadcomp.egm import MalformedDatagram, decode_robot
from loadcomp.netft_xml import NetFtCalibration
from loadcomp.proto import loadcomp_pb2 as pb
from loadcomp.rdt import FT_CLOCK_HZ, MalformedRecord, status_flags, unpack_record
from loadcomp.sequence import SequenceTracker


class StaleWatch:
    """Flags a stream that has been silent longer than ``stale_ns`` (monotonic clock)."""

    def __init__(self, stale_ns: int, diag: DiagCounters) -> None:
        self.stale_ns = stale_ns
        self.diag = diag
        self.last_ns: int | None = None
        self.stale = False

    def poll(self, now_mono_ns: int) -> bool:
        """True exactly when the stream has just gone stale."""
        if self.stale or self.last_ns is None or now_mono_ns - self.last_ns <= self.stale_ns:
            return False
        self.stale = True
        self.diag.stale_periods += 1
        self.diag.state = "stale"
        return True

    def arrived(self, now_mono_ns: int) -> bool:
        """Record an arrival; True if the stream was stale until now."""
        was = self.stale
        self.stale = False
        self.last_ns = now_mono_ns
        if was:
            self.diag.state = "ok"
        return was


@dataclass
class EgmIngestCore:
    """EgmRobot datagrams → :class:`Pose` messages."""

    robot_address: str | None
    stale_ns: int = 50_000_000

    def __post_init__(self) -> None:
        self.diag = DiagCounters()
        self.seq = SequenceTracker()
        self.watch = StaleWatch(self.stale_ns, self.diag)

    def on_datagram(
        self, data: bytes, source: str, recv_time_ns: int, recv_mono_ns: int
    ) -> pb.Pose | None:
        if self.robot_address is not None and source != self.robot_address:
            self.diag.rejected += 1
            return None
        try:
            pose = decode_robot(data, recv_time_ns, recv_mono_ns)
        except MalformedDatagram as err:
            self.diag.malformed += 1
            self.diag.error(str(err))
            return None
        self.diag.received += 1
        if pose.seq == 0:  # a new EGM session (public clients' convention)
            self.seq.reset()
        kind, missing = self.seq.observe(pose.seq)
        self.diag.gaps, self.diag.duplicates = self.seq.gaps, self.seq.duplicates
        self.diag.reordered = self.seq.reordered
        if kind == "duplicate":
            return None
        pose.gap_before = missing
        pose.stale_before = self.watch.arrived(recv_mono_ns)
        return pose


@dataclass
class RdtIngestCore:
    """RDT records → :class:`Wrench` messages, scaled with the box's calibration."""

    calibration: NetFtCalibration
    force_axis: str = "fz"
    force_sign: int = -1
    stale_ns: int = 100_000_000

    def __post_init__(self) -> None:
        self.diag = DiagCounters()
        self.seq = SequenceTracker()
        self.watch = StaleWatch(self.stale_ns, self.diag)
        self._fs = self.calibration.force_scale_n()
        self._ts = self.calibration.torque_scale_nm()
        self._axis = ("fx", "fy", "fz").index(self.force_axis)
        self.saturated = 0
        self.errors = 0

    def restarted(self) -> None:
        """A start command was (re)sent: rdt_sequence restarts at 1."""
        self.seq.reset()

    def on_datagram(
        self, data: bytes, source: str, recv_time_ns: int, recv_mono_ns: int
    ) -> pb.Wrench | None:
        try:
            rec = unpack_record(data)
        except MalformedRecord as err:
            self.diag.malformed += 1
            self.diag.error(str(err))
            return None
        self.diag.received += 1
        kind, missing = self.seq.observe(rec.rdt_sequence)
        self.diag.gaps, self.diag.duplicates = self.seq.gaps, self.seq.duplicates
        self.diag.reordered = self.seq.reordered
        if kind == "duplicate":
            return None
        fs, ts = self._fs, self._ts
        c = rec.counts
        forces = (c[0] * fs, c[1] * fs, c[2] * fs)
        saturated, error = status_flags(rec.status)
        if saturated:
            self.saturated += 1
        if error:
            self.errors += 1
        self.diag.extra["saturated"] = self.saturated
        self.diag.extra["status_errors"] = self.errors
        w = pb.Wrench(
            seq=rec.rdt_sequence,
            source_time_ns=rec.ft_sequence * 1_000_000_000 // FT_CLOCK_HZ,
            recv_time_ns=recv_time_ns,
            recv_mono_ns=recv_mono_ns,
            ft_sequence=rec.ft_sequence,
            status=rec.status,
            fx_n=forces[0],
            fy_n=forces[1],
            fz_n=forces[2],
            tx_nm=c[3] * ts,
            ty_nm=c[4] * ts,
            tz_nm=c[5] * ts,
            force_n=self.force_sign * forces[self._axis],
            saturated=saturated,
            error=error,
            gap_before=missing,
        )
        self.watch.arrived(recv_mono_ns)
        return w
