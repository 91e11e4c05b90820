"""The force front: wrench chunks onto the common timeline, de-filtered and calibrated, and the
checks that the Net F/T runs as the configuration says (both stages of the node use it)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from loadcomp.processing.loadcell import Defilter, Settling, step_ticks
from loadcomp.processing.peak_stage import CONFIG
from loadcomp.processing.settings import NodeSettings
from loadcomp.processing.streams import WrenchChunk
from loadcomp.processing.timeline import FT_CLOCK_HZ, StreamTimeline
from loadcomp.proto import loadcomp_pb2 as pb

IntArray = NDArray[np.int64]
FloatArray = NDArray[np.float64]


class ForceFront:
    """Wrench chunks → (t on the common timeline ns, F_cal N, flags): shared by both stages.
    F_cal: the box's reading de-filtered, its settling and creep inverted (the
    settled-equivalent reading), then gain and offset removed (:mod:`loadcomp.processing.loadcell`).

    The box must run as the configuration says; else its samples are flagged
    :data:`~loadcomp.processing.peak_stage.CONFIG` (not compensated) and an event says why:
    a named RDT rate (``compensator.loadcell_rate_hz``) against the rate its own clock shows, and
    what the box announces on ``ft/config`` (:meth:`on_box`: its low-pass against the one
    inverted here, a rate that differs from its page) from that message's receive time on.
    """

    def __init__(self, st: NodeSettings) -> None:
        self.ft = StreamTimeline(st.ft_spec)
        self.cal = st.calibration
        self._def = Defilter(st.calibration.filter_hz, st.calibration.filter_stages,
                             st.calibration.regularise_hz)
        self._settle = Settling(st.calibration.settling_terms)
        r = st.calibration.rate_hz
        self._want = None if r is None else round(FT_CLOCK_HZ / r)
        self._prev: int | None = None
        self.events: list[str] = []
        self._events_taken = 0
        self.rate_ok = True
        self._box: list[tuple[int, str]] = []  # (receive time, "" or why the box is refused)

    def new_events(self) -> list[str]:
        new = self.events[self._events_taken:]
        self._events_taken = len(self.events)
        return new

    def on_box(self, m: pb.NetFtConfig) -> None:
        """What the box announces (``ft/config``), checked against the configuration."""
        why = ""
        cut = m.filter_cutoff_hz if m.filter_index else 0.0
        mine = self.cal.filter_hz or 0.0
        if abs(cut - mine) > 1e-6 * max(cut, mine, 1.0):
            why = (f"the box filters at {cut:g} Hz (setuserfilter {m.filter_index}), "
                   f"compensator.loadcell_filter_hz inverts {mine:g} Hz")
        elif m.rate_mismatch:
            why = (f"the box streams at {m.measured_rate_hz:g} Hz although its page says "
                   f"{m.rdt_rate_hz} Hz")
        elif self._want is not None and m.rdt_rate_hz and \
                round(FT_CLOCK_HZ / m.rdt_rate_hz) != self._want:
            why = (f"the box is set to {m.rdt_rate_hz} Hz, compensator.loadcell_rate_hz says "
                   f"{FT_CLOCK_HZ / self._want:g} Hz")
        last = self._box[-1][1] if self._box else ""
        if why != last or not self._box:
            self._box.append((m.recv_time_ns, why))
            if why:
                self.events.append(f"{why}: not compensating (fix the configuration or the box)")
            elif last:
                self.events.append("the Net F/T agrees with the configuration again: compensating")

    def _box_refused(self, recv: IntArray) -> NDArray[np.bool_]:
        if not self._box:
            return np.zeros(len(recv), dtype=bool)
        t = np.array([b[0] for b in self._box], dtype=np.int64)
        bad = np.array([bool(b[1]) for b in self._box] + [False])
        return bad[np.searchsorted(t, recv, side="right") - 1]

    def __call__(self, w: WrenchChunk) -> tuple[IntArray, FloatArray, IntArray]:
        t = self.ft.map(w.ft_sequence, w.recv_time_ns)
        ticks = step_ticks(w.ft_sequence, self._prev)
        self._prev = int(w.ft_sequence[-1])
        f = self.cal.calibrate(self._settle.run(self._def.run(w.force_n, w.ft_sequence),
                                                w.ft_sequence))
        flags = w.flags
        if self._want is not None:
            steps = ticks[ticks > 0]
            if len(steps):
                ok = int(steps.min()) == self._want
                if ok != self.rate_ok:
                    self.rate_ok = ok
                    self.events.append(
                        f"the Net F/T streams at {FT_CLOCK_HZ / int(steps.min()):g} Hz, "
                        f"compensator.loadcell_rate_hz says {FT_CLOCK_HZ / self._want:g} Hz: "
                        "not compensating (fix the configuration or the box)" if not ok else
                        "the Net F/T rate agrees with the configuration again: compensating")
            if not self.rate_ok:
                flags = flags | CONFIG
        if self._box:
            flags = flags | np.where(self._box_refused(w.recv_time_ns), CONFIG, 0)
        return t, f, flags


__all__ = ["ForceFront"]
