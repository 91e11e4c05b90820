"""The tool accelerometer's readings on the common timeline, as the side input ``accel``.

A reading (``RefAccel``: the device's own timestamp in ms, the host receive time, three axes in
g) becomes one sample of the side stream ``accel`` (:mod:`~.sides`): the specific force along
the tool axis, mm/s², up positive (+g at rest in free air).

- **Clock**: the device's timestamp (ms, a double: the Phidgets VINT hub counts whole ms; a
  1 kHz-class device finer) is counted in µs and mapped onto the host timeline with the same
  minimum-delay fit as the EGM and the Net F/T (:class:`~.timeline.StreamTimeline`). What is left
  (the link's minimum latency, the sensor's own low-pass) is a constant lag the compensator's
  delay matching takes, identified from the signals (:mod:`loadcomp.calibration.accel`).
- **Axis**: the reading projected on the unit vector ``axis`` (the direction of the specific
  force measured at rest, :func:`loadcomp.calibration.accel.identify_accel`; default the
  sensor's z). A mounting tilt θ left uncorrected scales the acceleration by cos θ (1°: 0.015 %).
- **Units**: g is the standard gravity, 9806.65 mm/s² (the sensor's unit by definition).
- **Bias**: not removed here; the fusion estimator keeps it as a state
  (:mod:`~.estimators.accel_kf`), observable through the EGM position.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from loadcomp.processing.timeline import StreamTimeline, TimelineSpec
from loadcomp.proto import loadcomp_pb2 as pb

IntArray = NDArray[np.int64]
FloatArray = NDArray[np.float64]

G_STANDARD_MM_S2 = 9806.65
"""One g (standard gravity, the accelerometer's unit), mm/s²."""
US_PER_MS = 1000


@dataclass(frozen=True)
class AccelChunk:
    """Accelerometer readings in receive order: index, device timestamp (ms since it started),
    host receive time (ns), specific force n×3 (x, y, z) in g."""

    seq: IntArray
    timestamp_ms: FloatArray
    recv_time_ns: IntArray
    g_xyz: FloatArray

    def __len__(self) -> int:
        return len(self.seq)

    def rows(self, a: int, b: int) -> AccelChunk:
        return AccelChunk(self.seq[a:b], self.timestamp_ms[a:b], self.recv_time_ns[a:b],
                          self.g_xyz[a:b])

    @classmethod
    def empty(cls) -> AccelChunk:
        return cls(np.zeros(0, np.int64), np.zeros(0), np.zeros(0, np.int64), np.zeros((0, 3)))

    @classmethod
    def of(cls, msgs: Sequence[pb.RefAccel]) -> AccelChunk:
        """From ``RefAccel`` messages (in receive order)."""
        if not msgs:
            return cls.empty()
        return cls(np.array([m.seq for m in msgs], dtype=np.int64),
                   np.array([m.timestamp_ms for m in msgs], dtype=np.float64),
                   np.array([m.recv_time_ns for m in msgs], dtype=np.int64),
                   np.array([(m.ax_g, m.ay_g, m.az_g) for m in msgs], dtype=np.float64))


def accel_spec(*, align: bool = True, block_s: float = 1.0, window_blocks: int = 30
               ) -> TimelineSpec:
    """The accelerometer's counter: its timestamp in µs."""
    return TimelineSpec(US_PER_MS, 1, align, round(block_s * 1e9), window_blocks)


class AccelFront:
    """Readings → (t on the timeline ns, recv ns, specific force along ``axis`` mm/s²)."""

    def __init__(self, spec: TimelineSpec, axis: tuple[float, float, float] = (0.0, 0.0, 1.0)
                 ) -> None:
        u = np.asarray(axis, dtype=np.float64)
        norm = float(np.linalg.norm(u))
        if not np.isfinite(norm) or norm < 1e-9:
            raise ValueError(f"accelerometer axis must be a non-zero vector, got {axis}")
        self.axis = u / norm
        self._u = tuple(float(c) for c in self.axis)  # once, not per reading
        self.timeline = StreamTimeline(spec)

    def __call__(self, c: AccelChunk) -> tuple[IntArray, IntArray, FloatArray]:
        counter = np.rint(c.timestamp_ms * US_PER_MS).astype(np.int64)
        t = self.timeline.map(counter, c.recv_time_ns)
        g, (ux, uy, uz) = c.g_xyz, self._u
        # the projection element by element in one fixed order: the same bits for a reading
        # whether it comes alone (live) or among thousands (replay); a matrix product may sum
        # in another order (or fused) depending on the array's length
        v = (g[:, 0] * ux + g[:, 1] * uy + g[:, 2] * uz) * G_STANDARD_MM_S2
        return t, c.recv_time_ns, np.asarray(v, dtype=np.float64)


__all__ = ["G_STANDARD_MM_S2", "AccelChunk", "AccelFront", "accel_spec"]
