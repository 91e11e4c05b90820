"""The lab's reference instruments on the tool, each sampling the motion on its own clock.

**Interferometer** (attocube IDS3010, two heads either side of the tool's boom, averaged;
``cell/ref/depth``): sample i at device time i/rate. Each head reads the displacement of its
spot on the boom since the instrument was zeroed (power-on, at the start pose), positive *down*
(towards the object)::

    head_A = (1 + s_A)·cos(θ_A)·(d + L·φ) + n_A,   head_B = (1 + s_B)·cos(θ_B)·(d − L·φ) + n_B

d = z_tool(0) − z_tool the tool's downward displacement, φ = κ·(z_tool − z_motor) the tool's
tilt (the bending arm rotates the flange), L the heads' distance from the tool axis, s the scale
errors (±1 ppm), θ the beams' misalignment (cosine error), n white noise. The average cancels
the tilt to first order; the lab zeroes it at the contact zero point with the preload on
(:mod:`loadcomp.analysis.reference`).

**Accelerometer** (Phidgets MOT1100 on the tool; ``cell/ref/accel``): its z axis along the tool
axis (tilted by ``acc_tilt_deg``), reading specific force in g (at rest in free air +1 g on z):
internally sampled every 1 ms of its clock, low-passed (first order, ``acc_bandwidth_hz``),
reported every ``acc_interval_ms`` with its timestamp in ms, plus noise, rounded to the
resolution and clipped at ±range.

**Accelerometer classes** (:data:`ACCEL_CLASSES`, :func:`with_accel_class`): the MOT1100 the
study used (the default parameters) and the 1 kHz class a lab would add for this measurement
(``lab1k``): a DC-coupled MEMS accelerometer of the Analog Devices ADXL355 class (purchasable as
the EVAL-ADXL355-PMDZ board, read over SPI by a small microcontroller that stamps each sample on
its crystal clock and sends it over USB). Why that class: a 2 Hz compression's acceleration has
its harmonics up to ≈ 10 Hz and the wrist rings at ≈ 60 Hz, so the sensor must respond at DC
(a piezoelectric ICP sensor's 0.5 Hz high-pass would shift the 2 Hz fundamental by ≈ 14°), have
a bandwidth well above 60 Hz with little phase lag, and sample fast enough not to alias the
ringing (the MOT1100's 100 Hz folds 60 Hz onto 40 Hz); ±8 g covers the ≈ ±1.5 g of the motion.
The ``lab1k`` figures are the ADXL355 datasheet's as recalled here (not re-checked against the
document in this session: unsure to the last digit).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from loadcomp.sim.clocks import Oscillator
from loadcomp.sim.loadcell import first_order
from loadcomp.sim.params import G_M_S2, CellParams
from loadcomp.sim.trajectory import Trajectory

FloatArray = NDArray[np.float64]

ACC_INTERNAL_S = 0.001
"""The accelerometer's internal sample period (its clock), s."""

ACCEL_CLASSES: dict[str, dict[str, float]] = {
    "mot1100": {},  # the CellParams defaults (their descriptions give the sources)
    "lab1k": {
        # ADXL355 datasheet (Rev. B): output data rate up to 4 kHz; 1 kHz chosen (ODR setting)
        "acc_interval_ms": 1,
        # datasheet: ±2/±4/±8 g ranges
        "acc_range_g": 8.0,
        # datasheet: 20-bit output, 15.6 µg/LSB at ±8 g
        "acc_resolution_g": 15.6e-6,
        # datasheet: noise density 25 µg/√Hz; over the filter's ≈ 250 Hz band (× π/2 for a
        # first order): 25e-6·√(250·1.57) ≈ 0.5 mg
        "acc_noise_g": 0.0005,
        # datasheet: the digital low-pass's corner is ODR/4 (250 Hz at 1 kHz); modelled first
        # order (the real decimation filter is of higher order: assumed)
        "acc_bandwidth_hz": 250.0,
        # the microcontroller's crystal, ±50 ppm class: assumed
        "acc_clock_ppm": 30.0,
    },
}
"""The simulated tool's accelerometer classes: CellParams fields they set, with sources."""


def with_accel_class(p: CellParams, name: str) -> CellParams:
    """The cell's parameters with accelerometer class ``name`` (:data:`ACCEL_CLASSES`)."""
    if name not in ACCEL_CLASSES:
        raise ValueError(f"unknown accelerometer class {name!r}; known: {sorted(ACCEL_CLASSES)}")
    return CellParams.model_validate({**p.model_dump(), **ACCEL_CLASSES[name]})


class Interferometer:
    """Interferometer samples by index (stateless: any block in any order)."""

    def __init__(self, p: CellParams, traj: Trajectory) -> None:
        self.p = p
        self.traj = traj
        self.clock = Oscillator.ppm(p.itf_clock_ppm)
        self.period_s = 1.0 / p.itf_rate_hz
        self._z_start = float(traj.sample(np.array([0.0])).z_tool[0])
        self._ka = (1.0 + p.itf_scale_a_ppm * 1e-6) * math.cos(math.radians(p.itf_misalign_a_deg))
        self._kb = (1.0 + p.itf_scale_b_ppm * 1e-6) * math.cos(math.radians(p.itf_misalign_b_deg))

    def device_time_s(self, i: NDArray[np.int64]) -> FloatArray:
        return np.asarray(i * self.period_s, dtype=np.float64)

    def true_time_s(self, i: NDArray[np.int64]) -> FloatArray:
        return self.clock.true(self.device_time_s(i))

    def heads(self, i: NDArray[np.int64], normal: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Head A and B readings (mm, positive down) of samples i; ``normal``: n×2 draws."""
        p = self.p
        s = self.traj.sample(self.true_time_s(i))
        d = self._z_start - s.z_tool
        lever = p.itf_head_offset_mm * p.itf_tilt_rad_per_mm * (s.z_tool - s.z_motor)
        sig = p.itf_noise_nm * 1e-6
        return (self._ka * (d + lever) + sig * normal[:, 0],
                self._kb * (d - lever) + sig * normal[:, 1])


class Accelerometer:
    """Accelerometer readings in order (its low-pass carries state from block to block)."""

    def __init__(self, p: CellParams, traj: Trajectory) -> None:
        self.p = p
        self.traj = traj
        self.clock = Oscillator.ppm(p.acc_clock_ppm)
        self.per = p.acc_interval_ms  # internal samples per reading
        self.alpha = 1.0 - math.exp(-2.0 * math.pi * p.acc_bandwidth_hz * ACC_INTERNAL_S)
        tilt = math.radians(p.acc_tilt_deg)
        self._cz, self._sx = math.cos(tilt), math.sin(tilt)
        self._next = 0
        self._state: FloatArray | None = None

    def reading_time_s(self, i: NDArray[np.int64]) -> FloatArray:
        """True time of readings i (s)."""
        return self.clock.true(i * self.per * ACC_INTERNAL_S)

    def timestamp_ms(self, i: NDArray[np.int64]) -> FloatArray:
        """The device's timestamps of readings i, ms since it started."""
        return (i * self.per).astype(np.float64)

    def process(self, i0: int, n: int, normal: FloatArray) -> FloatArray:
        """Readings i0 … i0 + n − 1 (after the previous call's): n×3 (x, y, z) in g."""
        p = self.p
        m_end = (i0 + n - 1) * self.per
        m = np.arange(self._next, m_end + 1, dtype=np.int64)
        s = self.traj.sample(self.clock.true(m * ACC_INTERNAL_S))
        f = 1.0 + s.a_tool * 1e-3 / G_M_S2  # specific force along the tool axis, g
        x = np.column_stack((self._sx * f, np.zeros_like(f), self._cz * f))
        if self._state is None:
            self._state = x[0].copy()
        y = first_order(x, self.alpha, self._state)
        self._state = y[-1].copy()
        pick = np.arange(i0, i0 + n, dtype=np.int64) * self.per - self._next
        self._next = m_end + 1
        out = np.clip(y[pick] + normal * p.acc_noise_g, -p.acc_range_g, p.acc_range_g)
        if p.acc_resolution_g > 0:  # the converter's codes (its full scale included)
            out = np.rint(out / p.acc_resolution_g) * p.acc_resolution_g
        return np.asarray(out)
