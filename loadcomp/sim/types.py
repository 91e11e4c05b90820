"""Sample records produced by the cell simulator.

Units and signs (everywhere in :mod:`loadcomp.sim`):

- positions in mm, robot base frame, **z up positive**;
- velocities mm/s, accelerations mm/s² (**up positive**);
- forces in N, **compression positive** (the tool pressing on the object);
- times in s since the sim epoch (t = 0 is the start of the session).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@dataclass(frozen=True, slots=True)
class Truth:
    """Noise-free ground truth at time ``t_s``.

    ``z_true_mm``/``v_true_mm_s``/``a_true_mm_s2``: true tool (TCP) position, velocity and
    acceleration, up positive. ``z_encoder_mm``: noise-free encoder-side (motor-side) TCP z (what
    the robot believes; misses the arm's deflection, its modes and the backlash).
    ``contact_force_n``: the test object's force on the tool (spring and its guide's friction),
    N, >= 0. ``depth_true_mm``: true depth of the tool below the contact zero point, mm, >= 0.
    """

    t_s: float
    z_true_mm: float
    v_true_mm_s: float
    a_true_mm_s2: float
    z_encoder_mm: float
    contact_force_n: float
    depth_true_mm: float


@dataclass(frozen=True, slots=True)
class EgmSample:
    """One EGM feedback cycle ``k``.

    ``t_s``: send time (true time, s): the cycle tick plus the send jitter (≥ 0). ``t_ctrl_s``:
    the tick on the controller's clock, k·egm_period_s (what its header time fields count).
    ``z_mm``: encoder-side TCP z at the tick as EGM reports it (noise + quantisation), mm, up
    positive. ``x_mm``, ``y_mm``: constant TCP x/y, mm. ``planned_z_mm``: the planned
    (commanded) z at the tick, mm. ``joints_deg``: 6 joint angles, deg (IRB 6620-like).
    ``truth``: ground truth at the tick (``truth.t_s``: its true time, no jitter).
    """

    k: int
    t_s: float
    t_ctrl_s: float
    z_mm: float
    x_mm: float
    y_mm: float
    planned_z_mm: float
    joints_deg: tuple[float, float, float, float, float, float]
    truth: Truth


@dataclass(frozen=True, slots=True)
class FtSample:
    """One Net F/T RDT record ``j``.

    ``t_s``: true time of the record's internal sample, s; ``t_sent_s``: when it leaves the box
    (``ft_latency_s`` later); ``ft_sequence``: the box's 7 kHz sample counter at it.
    ``counts``: (Fx, Fy, Fz, Tx, Ty, Tz) in counts (force N × counts_per_force, torque N·m ×
    counts_per_torque), raw sensor axes: raw Fz = fz_raw_sign × (compression-positive force) ×
    cpf, so with the default −1 the free-air rest reading is +m·g·cpf. ``status``: ATI status
    word, 0 when healthy, ``0x80020000`` on saturation. ``truth``: ground truth at ``t_s``.
    """

    j: int
    t_s: float
    t_sent_s: float
    ft_sequence: int
    counts: tuple[int, int, int, int, int, int]
    status: int
    truth: Truth


@dataclass(frozen=True, slots=True)
class TestStatus:
    """RAPID-side state of the test at a time.

    ``running``: the RAPID flag (TRUE while the test runs). ``step``: index of the procedure step
    (0-based; -1 before the first and after the end). ``depth_mm``/``rate_cpm``/``count``: the
    current step's target depth (mm), rate (compressions/min) and number of compressions.
    ``compressions_done``: compressions completed since the start of the test. ``finished``: the
    procedure has ended (normally or halted by an overload).
    """

    running: bool
    step: int
    depth_mm: float
    rate_cpm: float
    count: int
    compressions_done: int
    finished: bool


@dataclass(frozen=True, slots=True)
class TruthArrays:
    """:class:`Truth` for many samples: one float64 array per field (same units and signs)."""

    FIELDS: ClassVar[tuple[str, ...]] = (
        "t_s", "z_true_mm", "v_true_mm_s", "a_true_mm_s2", "z_encoder_mm", "contact_force_n",
        "depth_true_mm")

    t_s: FloatArray
    z_true_mm: FloatArray
    v_true_mm_s: FloatArray
    a_true_mm_s2: FloatArray
    z_encoder_mm: FloatArray
    contact_force_n: FloatArray
    depth_true_mm: FloatArray

    def at(self, i: int) -> Truth:
        """Sample ``i`` as a :class:`Truth`."""
        return Truth(*(float(getattr(self, f)[i]) for f in self.FIELDS))

    def __len__(self) -> int:
        return len(self.t_s)


@dataclass(frozen=True, slots=True)
class EgmArrays:
    """A whole session of EGM cycles (fields as in :class:`EgmSample`; ``joints_deg`` n×6)."""

    k: IntArray
    t_s: FloatArray
    t_ctrl_s: FloatArray
    z_mm: FloatArray
    x_mm: FloatArray
    y_mm: FloatArray
    planned_z_mm: FloatArray
    joints_deg: FloatArray
    truth: TruthArrays

    def __len__(self) -> int:
        return len(self.k)


@dataclass(frozen=True, slots=True)
class FtArrays:
    """A whole session of RDT records (fields as in :class:`FtSample`; ``counts`` n×6 int64)."""

    j: IntArray
    t_s: FloatArray
    t_sent_s: FloatArray
    ft_sequence: IntArray
    counts: IntArray
    status: IntArray
    rate_hz: float
    truth: TruthArrays

    def __len__(self) -> int:
        return len(self.j)


@dataclass(frozen=True, slots=True)
class StaticState:
    """Equilibrium with the robot holding still at an encoder-side depth.

    ``deviation_mm``: encoder depth − true depth (the tool is less deep than the encoder says),
    mm. ``reading_tared_n``: noise-free load-cell reading minus the free-air rest reading, N.
    """

    encoder_depth_mm: float
    true_depth_mm: float
    deviation_mm: float
    contact_force_n: float
    reading_tared_n: float


@dataclass(frozen=True, slots=True)
class CompressionInfo:
    """One commanded compression; times are plan times (s), depths mm (encoder side)."""

    index: int
    step: int
    t_start_s: float
    t_end_s: float
    complete: bool
    commanded_depth_mm: float
    target_depth_mm: float
    rate_cpm: float
    reached_encoder_depth_mm: float


@dataclass(frozen=True, slots=True)
class RefDepthArrays:
    """Interferometer samples (:mod:`loadcomp.sim.instruments`): ``i`` index, ``t_s`` true time
    (s), ``t_dev_s`` the instrument's clock (s); ``head_a_mm``/``head_b_mm`` each head's
    displacement since power-on, positive down (mm); ``displacement_mm`` their mean."""

    i: IntArray
    t_s: FloatArray
    t_dev_s: FloatArray
    head_a_mm: FloatArray
    head_b_mm: FloatArray
    displacement_mm: FloatArray

    def __len__(self) -> int:
        return len(self.i)


@dataclass(frozen=True, slots=True)
class RefAccelArrays:
    """Accelerometer readings: ``i`` index, ``t_s`` true time (s), ``timestamp_ms`` the device's
    timestamp (ms since it started), ``accel_g`` n×3 (x, y, z) specific force in g (z along the
    tool axis, +1 at rest in free air)."""

    i: IntArray
    t_s: FloatArray
    timestamp_ms: FloatArray
    accel_g: FloatArray

    def __len__(self) -> int:
        return len(self.i)
