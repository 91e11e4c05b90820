"""Socket-free logic of the two ingest services: datagram in → messages out, every fault counted.

Counting contract (``DiagCounters``), per datagram handed to ``on_datagram``:

- ``rejected``: from an address other than the configured source (not parsed at all);
- ``malformed``: not a usable message (``last_error`` says why);
- ``received``: a valid message (for RDT: a valid record; a buffered datagram holds several);

so ``rejected + malformed + received`` accounts for every datagram (RDT: every record). Of the
received ones, ``duplicates`` are dropped and everything else is published. ``gaps`` is the number
of sequence numbers never received (across the 32-bit wrap, see :mod:`loadcomp.protocols.sequence`),
``reordered`` the late arrivals, ``extra['restarts']`` the sequence restarts (new sessions of the
source). A silent stream is flagged stale after ``stale_ns`` (``stale_periods``, diag state
``stale``, a :class:`StreamState` event) and the first sample after the silence carries
``stale_before`` and its length.

No clock is read here: callers pass the receive times (wall and monotonic ns).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from loadcomp.proto import loadcomp_pb2 as pb
from loadcomp.protocols.egm import MalformedDatagram, decode_robot
from loadcomp.protocols.netft_xml import NetFtCalibration
from loadcomp.protocols.rdt import (
    CMD_START_BUFFERED,
    CMD_START_REALTIME,
    FT_CLOCK_HZ,
    STATUS_LATCHED,
    MalformedRecord,
    describe_status,
    status_flags,
    unpack_records,
)
from loadcomp.protocols.sequence import SequenceTracker
from loadcomp.runtime.diag import DiagCounters


class StaleWatch:
    """Flags a stream that has been silent longer than ``stale_ns`` (host monotonic ns)."""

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

    def arrived(self, now_mono_ns: int) -> int | None:
        """Record an arrival; the silence before it (ns) if the stream was stale, else None."""
        was = self.stale
        silent = now_mono_ns - self.last_ns if self.last_ns is not None else 0
        self.stale = False
        self.last_ns = now_mono_ns
        if was:
            self.diag.state = "ok"
            return silent
        return None


@dataclass
class StreamMonitor:
    """Sequence tracking, staleness and the :class:`StreamState` events of one input stream."""

    stream: str
    stale_ns: int
    diag: DiagCounters
    reorder_window: int = 1024
    events: list[pb.StreamState] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.seq = SequenceTracker(reorder_window=self.reorder_window)
        self.watch = StaleWatch(self.stale_ns, self.diag)
        self.last_seq = 0
        self._n_events = 0
        self.diag.extra.setdefault("restarts", 0)

    def _event(self, now_wall_ns: int, stale: bool, silent_ns: int, next_seq: int = 0) -> None:
        self._n_events += 1
        self.events.append(pb.StreamState(
            seq=self._n_events, source_time_ns=now_wall_ns, recv_time_ns=now_wall_ns,
            stream=self.stream, stale=stale, silent_ns=silent_ns, last_seq=self.last_seq,
            next_seq=next_seq, stale_periods=self.diag.stale_periods,
        ))

    def poll(self, now_mono_ns: int, now_wall_ns: int) -> bool:
        """Check for silence; True (and a stale event queued) when the stream just went stale."""
        if not self.watch.poll(now_mono_ns):
            return False
        last = self.watch.last_ns if self.watch.last_ns is not None else now_mono_ns
        self._event(now_wall_ns, True, now_mono_ns - last)
        self.diag.error(f"{self.stream} stream stale (no data for {self.stale_ns / 1e6:.0f} ms)")
        return True

    def observe(self, seq: int) -> tuple[str, int]:
        """Classify a sequence number and update the counters."""
        kind, missing = self.seq.observe(seq)
        d = self.diag
        d.gaps, d.duplicates, d.reordered = self.seq.gaps, self.seq.duplicates, self.seq.reordered
        d.extra["restarts"] = self.seq.restarts
        return kind, missing

    def arrived(self, seq: int, recv_time_ns: int, recv_mono_ns: int) -> int | None:
        """A sample was accepted; returns the silence before it (ns) if the stream was stale."""
        silent = self.watch.arrived(recv_mono_ns)
        if silent is not None:
            self._event(recv_time_ns, False, silent, seq)
        self.last_seq = seq
        return silent

    def take_events(self) -> list[pb.StreamState]:
        out, self.events = self.events, []
        return out


@dataclass
class EgmIngestCore:
    """EgmRobot datagrams → :class:`Pose` messages.

    ``robot_address``: accept datagrams only from this IPv4 address (None: any). ``stale_ns``:
    silence (ns) after which the stream is stale.
    """

    robot_address: str | None
    stale_ns: int = 50_000_000
    reorder_window: int = 1024

    def __post_init__(self) -> None:
        self.diag = DiagCounters()
        self.monitor = StreamMonitor("egm", self.stale_ns, self.diag, self.reorder_window)

    @property
    def watch(self) -> StaleWatch:
        return self.monitor.watch

    def on_datagram(
        self, data: bytes, source: str, recv_time_ns: int, recv_mono_ns: int
    ) -> pb.Pose | None:
        """One datagram from ``source`` (IPv4 text); the Pose to publish, or None (counted)."""
        if self.robot_address is not None and source != self.robot_address:
            self.diag.rejected += 1
            self.diag.error(f"datagram from {source}, expected {self.robot_address}")
            return None
        try:
            pose = decode_robot(data, recv_time_ns, recv_mono_ns)
        except MalformedDatagram as err:
            self.diag.malformed += 1
            self.diag.error(str(err))
            return None
        self.diag.received += 1
        kind, missing = self.monitor.observe(pose.seq)
        if kind == "duplicate":
            return None
        pose.gap_before = missing
        pose.restart_before = kind == "restart"
        silent = self.monitor.arrived(pose.seq, recv_time_ns, recv_mono_ns)
        if silent is not None:
            pose.stale_before = True
            pose.silent_ns_before = silent
        return pose


BUFFERED_ABOVE_HZ = 1000
"""``rdt_mode: auto`` streams buffered above this RDT rate (one record per datagram up to it)."""


def rdt_start_command(mode: str, rdt_rate_hz: float) -> int:
    """The RDT command that starts streaming: 0x0002 real-time or 0x0003 buffered.

    ``mode``: ``realtime``, ``buffered`` or ``auto`` (buffered above :data:`BUFFERED_ABOVE_HZ`:
    at 7 kHz one datagram per record costs the host a system call and a wake-up per record).
    """
    if mode == "buffered" or (mode == "auto" and rdt_rate_hz > BUFFERED_ABOVE_HZ):
        return CMD_START_BUFFERED
    if mode in ("realtime", "auto"):
        return CMD_START_REALTIME
    raise ValueError(f"rdt_mode {mode!r}: expected auto, realtime or buffered")


@dataclass
class RdtIngestCore:
    """RDT records → :class:`Wrench` messages, scaled with the box's calibration.

    ``force_axis``/``force_sign``: the compression force is ``force_sign`` × that axis (N).
    ``box_address``: accept datagrams only from this address (None: any). ``stale_ns``: silence
    (ns) after which the stream is stale.
    """

    calibration: NetFtCalibration
    force_axis: str = "fz"
    force_sign: int = -1
    stale_ns: int = 100_000_000
    box_address: str | None = None

    def __post_init__(self) -> None:
        self.diag = DiagCounters()
        self.monitor = StreamMonitor("rdt", self.stale_ns, self.diag)
        self._fs = self.calibration.force_scale_n()
        self._ts = self.calibration.torque_scale_nm()
        self._axis = ("fx", "fy", "fz").index(self.force_axis)
        self.saturated = 0
        self.errors = 0
        self.latched = 0
        self.session = 0
        self._last_status = 0
        for k in ("saturated", "status_errors", "status_latched", "status_word"):
            self.diag.extra[k] = 0

    @property
    def watch(self) -> StaleWatch:
        return self.monitor.watch

    def restarted(self) -> None:
        """A start command was (re)sent: rdt_sequence restarts at 1."""
        self.session += 1
        self.monitor.seq.reset(expect_first=1)

    def on_datagram(
        self, data: bytes, source: str, recv_time_ns: int, recv_mono_ns: int
    ) -> list[pb.Wrench]:
        """One datagram (one record, or several in buffered mode); the Wrenches to publish."""
        if self.box_address is not None and source != self.box_address:
            self.diag.rejected += 1
            self.diag.error(f"datagram from {source}, expected {self.box_address}")
            return []
        try:
            records = unpack_records(data)
        except MalformedRecord as err:
            self.diag.malformed += 1
            self.diag.error(str(err))
            return []
        out: list[pb.Wrench] = []
        for rec in records:
            self.diag.received += 1
            kind, missing = self.monitor.observe(rec.rdt_sequence)
            if kind == "duplicate":
                continue
            fs, ts = self._fs, self._ts
            c = rec.counts
            forces = (c[0] * fs, c[1] * fs, c[2] * fs)
            saturated, error = status_flags(rec.status)
            latched = bool(rec.status & STATUS_LATCHED)
            self._count_status(rec.status, saturated, error, latched)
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
                latched=latched,
                gap_before=missing,
                session=self.session,
            )
            if self.monitor.arrived(rec.rdt_sequence, recv_time_ns, recv_mono_ns) is not None:
                w.stale_before = True
            out.append(w)
        return out

    def _count_status(self, status: int, saturated: bool, error: bool, latched: bool) -> None:
        self.saturated += saturated
        self.errors += error
        self.latched += latched
        d = self.diag
        d.extra["saturated"] = self.saturated
        d.extra["status_errors"] = self.errors
        d.extra["status_latched"] = self.latched
        d.extra["status_word"] = status
        if status != self._last_status:
            if status:
                d.error(f"Net F/T status {describe_status(status)}")
            self._last_status = status
        if error and d.state == "ok":
            d.state = "sensor-error"
        elif not error and d.state == "sensor-error":
            d.state = "ok"
