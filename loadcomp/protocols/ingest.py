"""Socket-free logic of the two ingest services: datagram in → messages out, every fault counted.

Counting contract (``DiagCounters``), per datagram handed to ``on_datagram``, exactly one of:

- ``rejected``: from an address other than the configured source (not parsed at all);
- ``extra['implausible_size']`` (EGM: larger than any EgmRobot) or ``extra['implausible_count']``
  (RDT: a record count other than the streaming mode's): not parsed (bounded work);
- ``malformed``: not a usable message (``last_error`` says why);
- ``received``: its samples parsed (EGM: one; RDT: each record counts once).

Every received sample is published, or a ``duplicate`` (a copy of the newest accepted one), or
implausible (``extra['implausible_<reason>']``: value, range, sequence, clock, step; see
:mod:`loadcomp.protocols.plausibility`); all are dropped but the published ones. Only accepted
samples move the stream's state: ``gaps`` (sequence numbers never received, across the 32-bit
wrap, see :mod:`loadcomp.protocols.sequence`), ``reordered`` (late arrivals) and
``extra['restarts']`` (new sessions of the source) count the real stream only.

Silence: the stream is stale once ``stale_ns`` pass with no accepted sample (``stale_periods``,
diag state ``stale``, a :class:`StreamState` event; the first sample after it carries
``stale_before`` and the silence's length). It is judged on arrival times, never on our own
progress: each datagram is first checked against the stream with its (kernel) arrival time, and
the service calls :meth:`poll` with the clock whenever its socket is drained. So a stall of the
ingest, a garbage burst or a huge datagram never makes the stream look silent.

No clock is read here: callers pass the arrival times (wall and monotonic ns).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from loadcomp.proto import loadcomp_pb2 as pb
from loadcomp.protocols.egm import MalformedDatagram, decode_robot_tm
from loadcomp.protocols.netft_xml import NetFtCalibration
from loadcomp.protocols.plausibility import (
    COUNT,
    DUPLICATE,
    RANGE,
    SIZE,
    STEP,
    VALUE,
    ClockRule,
    MotionCheck,
    SequenceGate,
    count_implausible,
    finite,
    init_counters,
    within,
)
from loadcomp.protocols.rdt import (
    CMD_START_BUFFERED,
    CMD_START_REALTIME,
    FT_CLOCK_HZ,
    RECORD,
    RECORD_SIZE,
    STATUS_LATCHED,
    describe_status,
    status_flags,
)
from loadcomp.protocols.rdt_rate import RateProbe
from loadcomp.protocols.sequence import SequenceTracker
from loadcomp.runtime.config import EgmLimits, RdtLimits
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
    """Sequence gate and tracking, staleness and the :class:`StreamState` events of one stream.

    ``rule``: how the stream's source clock advances with its sequence number (the gate's
    clock check); ``first_window``: see :class:`SequenceGate`; ``forget_ns``: silence after which
    the anchor is dropped (the source rebooted: its numbers start over).
    """

    stream: str
    stale_ns: int
    diag: DiagCounters
    rule: ClockRule
    reorder_window: int = 1024
    first_window: int = 1024
    forget_ns: int = 1_000_000_000
    events: list[pb.StreamState] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.seq = SequenceTracker(reorder_window=self.reorder_window)
        self.gate = SequenceGate(self.seq, self.rule, first_window=self.first_window)
        self.watch = StaleWatch(self.stale_ns, self.diag)
        self.last_seq = 0
        self._n_events = 0
        self.diag.extra.setdefault("restarts", 0)
        init_counters(self.diag)

    def _event(self, now_wall_ns: int, stale: bool, silent_ns: int, next_seq: int = 0) -> None:
        self._n_events += 1
        self.events.append(pb.StreamState(
            seq=self._n_events, source_time_ns=now_wall_ns, recv_time_ns=now_wall_ns,
            stream=self.stream, stale=stale, silent_ns=silent_ns, last_seq=self.last_seq,
            next_seq=next_seq, stale_periods=self.diag.stale_periods,
        ))

    def poll(self, now_mono_ns: int, now_wall_ns: int) -> bool:
        """Check for silence; True (a stale event queued) when the stream just went stale. After
        ``forget_ns`` of silence the anchor is dropped."""
        w = self.watch
        if w.stale and w.last_ns is not None and now_mono_ns - w.last_ns > self.forget_ns:
            self.gate.unanchor()
        if not w.poll(now_mono_ns):
            return False
        last = w.last_ns if w.last_ns is not None else now_mono_ns
        self._event(now_wall_ns, True, now_mono_ns - last)
        self.diag.error(f"{self.stream} stream stale (no data for {self.stale_ns / 1e6:.0f} ms)")
        return True

    def accept(self, seq: int, clock: int | None, mono_ns: int) -> tuple[str, int]:
        """Take a sample the gate judged plausible; update the counters; the tracker's kind."""
        kind, missing = self.gate.accept(seq, clock, mono_ns)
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


def _default_egm_limits() -> EgmLimits:
    return EgmLimits.model_validate({})


@dataclass
class EgmIngestCore:
    """EgmRobot datagrams → :class:`Pose` messages.

    ``robot_address``: accept datagrams only from this IPv4 address (None: any). ``stale_ns``:
    silence (ns) after which the stream is stale. ``limits``: what the robot can do.
    """

    robot_address: str | None
    stale_ns: int = 50_000_000
    reorder_window: int = 1024
    limits: EgmLimits = field(default_factory=_default_egm_limits)

    def __post_init__(self) -> None:
        lim = self.limits
        self.diag = DiagCounters()
        rule = ClockRule(ticks_per_seq=lim.cycle_ms, tick_ns=1e6, rel_tol=0.02,
                         abs_tol_ticks=lim.tm_tolerance_ms,
                         max_ahead_ns=int(lim.max_ahead_ms * 1e6))
        self.monitor = StreamMonitor("egm", self.stale_ns, self.diag, rule, self.reorder_window,
                                     forget_ns=int(lim.forget_after_ms * 1e6))
        self.motion = MotionCheck(lim)

    @property
    def watch(self) -> StaleWatch:
        return self.monitor.watch

    def poll(self, now_mono_ns: int, now_wall_ns: int) -> bool:
        """Silence check on the clock (call whenever the socket is drained)."""
        went_stale = self.monitor.poll(now_mono_ns, now_wall_ns)
        if self.monitor.gate.anchor is None:
            self.motion.forget()
        return went_stale

    def on_datagram(
        self, data: bytes, source: str, recv_time_ns: int, recv_mono_ns: int
    ) -> pb.Pose | None:
        """One datagram from ``source`` (IPv4 text) that arrived at ``recv_*_ns``; the Pose to
        publish, or None (counted)."""
        self.poll(recv_mono_ns, recv_time_ns)
        d = self.diag
        if self.robot_address is not None and source != self.robot_address:
            d.rejected += 1
            d.error(f"datagram from {source}, expected {self.robot_address}")
            return None
        if len(data) > self.limits.max_datagram_bytes:
            count_implausible(d, SIZE, f"EGM datagram of {len(data)} bytes")
            return None
        try:
            pose, has_tm = decode_robot_tm(data, recv_time_ns, recv_mono_ns)
        except MalformedDatagram as err:
            d.malformed += 1
            d.error(str(err))
            return None
        d.received += 1
        p = (pose.x_mm, pose.y_mm, pose.z_mm)
        if not finite(*p):
            count_implausible(d, VALUE, f"EGM seqno {pose.seq}: position {p}")
            return None
        motion = self.motion
        if not motion.in_workspace(p) or not motion.in_workspace(
                (pose.planned_x_mm, pose.planned_y_mm, pose.planned_z_mm)):
            count_implausible(d, RANGE, f"EGM seqno {pose.seq}: outside the workspace")
            return None
        tm = pose.robot_tm_ms if has_tm else None
        verdict, delta = self.monitor.gate.judge(pose.seq, tm, recv_mono_ns)
        if verdict is not None and verdict != DUPLICATE:
            count_implausible(d, verdict, f"EGM seqno {pose.seq} tm {tm} after "
                              f"{self.monitor.last_seq}")
            return None
        if verdict is None and not motion.plausible_step(delta, p):
            count_implausible(d, STEP, f"EGM seqno {pose.seq}: position step beyond the robot")
            return None
        kind, missing = self.monitor.accept(pose.seq, tm, recv_mono_ns)
        if kind == "duplicate":
            return None
        motion.accepted(delta if kind != "late" else -1, p)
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


def count_limits(cal: NetFtCalibration, limits: RdtLimits) -> tuple[float, ...]:
    """Largest plausible |counts| per axis (Fx..Tz): ``rating_factor`` × the box's rating where
    its page gives one, else ``max_force_n`` / ``max_torque_nm``, in the box's counts."""
    fs, ts = cal.force_scale_n(), cal.torque_scale_nm()
    out = []
    for i, rating in enumerate(cal.rating_n()):
        force = i < 3
        lim = (limits.rating_factor * rating if rating is not None
               else limits.max_force_n if force else limits.max_torque_nm)
        out.append(lim / (fs if force else ts))
    return tuple(out)


def _default_rdt_limits() -> RdtLimits:
    return RdtLimits.model_validate({})


@dataclass
class RdtIngestCore:
    """RDT records → :class:`Wrench` messages, scaled with the box's calibration.

    ``force_axis``/``force_sign``: the compression force is ``force_sign`` × that axis (N).
    ``box_address``/``box_port``: accept datagrams only from this address and port (None: any).
    ``stale_ns``: silence (ns) after which the stream is stale. ``buffered``: the box streams
    buffered (``calibration.buffer_size`` records per datagram; else one). ``limits``: what the box
    can send.
    """

    calibration: NetFtCalibration
    force_axis: str = "fz"
    force_sign: int = -1
    stale_ns: int = 100_000_000
    box_address: str | None = None
    buffered: bool = False
    limits: RdtLimits = field(default_factory=_default_rdt_limits)
    box_port: int | None = None

    def __post_init__(self) -> None:
        self.diag = DiagCounters()
        self.saturated = 0
        self.errors = 0
        self.latched = 0
        self.session = 0
        self._last_status = 0
        self.rate = RateProbe()
        self.monitor = StreamMonitor("rdt", self.stale_ns, self.diag, self._rule(self.calibration),
                                     forget_ns=int(self.limits.forget_after_ms * 1e6))
        self.reconfigure(self.calibration, self.buffered)
        for k in ("saturated", "status_errors", "status_latched", "status_word",
                  "rdt_rate_measured_hz"):
            self.diag.extra[k] = 0

    def reconfigure(self, cal: NetFtCalibration, buffered: bool) -> None:
        """Take the box's (new) settings: scale, rate, buffering, limits. Counters carry on; the
        stream starts over at the next start command (:meth:`restarted`)."""
        self.calibration, self.buffered = cal, buffered
        self.monitor.rule = self.monitor.gate.rule = self._rule(cal)
        self.records_per_datagram = cal.buffer_size if buffered else 1
        self._fs = cal.force_scale_n()
        self._ts = cal.torque_scale_nm()
        self._axis = ("fx", "fy", "fz").index(self.force_axis)
        self.count_limits = count_limits(cal, self.limits)
        self.rate.reset()

    def _rule(self, cal: NetFtCalibration) -> ClockRule:
        """ft_sequence advances 7000/comrdtrate ticks per record (± rate_tolerance, ± 1 tick)."""
        return ClockRule(ticks_per_seq=FT_CLOCK_HZ / cal.rdt_rate_hz, tick_ns=1e9 / FT_CLOCK_HZ,
                         rel_tol=self.limits.rate_tolerance, abs_tol_ticks=1.0,
                         max_ahead_ns=int(self.limits.max_ahead_ms * 1e6))

    @property
    def watch(self) -> StaleWatch:
        return self.monitor.watch

    def poll(self, now_mono_ns: int, now_wall_ns: int) -> bool:
        """Silence check on the clock (call whenever the socket is drained)."""
        return self.monitor.poll(now_mono_ns, now_wall_ns)

    def restarted(self) -> None:
        """A start command was (re)sent: rdt_sequence restarts at 1."""
        self.session += 1
        self.monitor.gate.expect_session(1)  # the anchor stays: the box's clock runs on
        self.rate.reset()

    def on_datagram(
        self, data: bytes, source: str, recv_time_ns: int, recv_mono_ns: int,
        source_port: int | None = None,
    ) -> list[pb.Wrench]:
        """One datagram (one record, or ``comrdtbsiz`` in buffered mode) from ``source``
        (IPv4 text) and ``source_port`` that arrived at ``recv_*_ns``; the Wrenches to publish."""
        self.poll(recv_mono_ns, recv_time_ns)
        d = self.diag
        if (self.box_address is not None and source != self.box_address) or (
                self.box_port is not None and source_port != self.box_port):
            d.rejected += 1
            d.error(f"datagram from {source}:{source_port}, expected the box's "
                    f"{self.box_address}:{self.box_port}")
            return []
        n = len(data)
        if n and n % RECORD_SIZE == 0 and n // RECORD_SIZE != self.records_per_datagram:
            count_implausible(d, COUNT, f"RDT datagram of {n // RECORD_SIZE} records, expected "
                              f"{self.records_per_datagram}")
            return []
        if not n or n % RECORD_SIZE:
            d.malformed += 1
            d.error(f"RDT datagram of {n} bytes, not a multiple of {RECORD_SIZE}")
            return []
        out: list[pb.Wrench] = []
        gate, limits = self.monitor.gate, self.count_limits
        for seq, ft_seq, status, *c in RECORD.iter_unpack(data):
            d.received += 1
            if not within(c, limits):
                count_implausible(d, RANGE, f"RDT record {seq}: counts {c}")
                continue
            self.rate.add(seq, ft_seq)
            verdict, _ = gate.judge(seq, ft_seq, recv_mono_ns)
            if verdict is not None and verdict != DUPLICATE:
                count_implausible(d, verdict, f"RDT record {seq} ft_sequence {ft_seq} after "
                                  f"{self.monitor.last_seq}{self._rate_note()}")
                continue
            kind, missing = self.monitor.accept(seq, ft_seq, recv_mono_ns)
            if kind == "duplicate":
                continue
            out.append(self._wrench(seq, ft_seq, status, c, missing, recv_time_ns,
                                    recv_mono_ns))
        d.extra["rdt_rate_measured_hz"] = self.rate.rate_hz
        return out

    def _rate_note(self) -> str:
        if not self.rate.mismatch(self.calibration.rdt_rate_hz, self.limits.rate_tolerance):
            return ""
        return (f" (the stream runs at {self.rate.rate_hz:.1f} Hz, the box's page says "
                f"{self.calibration.rdt_rate_hz} Hz)")

    def _wrench(self, seq: int, ft_seq: int, status: int, c: list[int], missing: int,
                recv_time_ns: int, recv_mono_ns: int) -> pb.Wrench:
        fs, ts = self._fs, self._ts
        forces = (c[0] * fs, c[1] * fs, c[2] * fs)
        saturated, error = status_flags(status)
        latched = bool(status & STATUS_LATCHED)
        self._count_status(status, saturated, error, latched)
        w = pb.Wrench(
            seq=seq, source_time_ns=ft_seq * 1_000_000_000 // FT_CLOCK_HZ,
            recv_time_ns=recv_time_ns, recv_mono_ns=recv_mono_ns, ft_sequence=ft_seq,
            status=status, fx_n=forces[0], fy_n=forces[1], fz_n=forces[2],
            tx_nm=c[3] * ts, ty_nm=c[4] * ts, tz_nm=c[5] * ts,
            force_n=self.force_sign * forces[self._axis], saturated=saturated, error=error,
            latched=latched, gap_before=missing, session=self.session,
        )
        if self.monitor.arrived(seq, recv_time_ns, recv_mono_ns) is not None:
            w.stale_before = True
        return w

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
