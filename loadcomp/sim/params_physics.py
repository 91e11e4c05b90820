"""Parameters of the simulated cell's physics: controller, arm, Net F/T, clocks, instruments.

Field groups of :class:`loadcomp.sim.params.CellParams` (flat keys of the ``sim:`` section).
Every description ends with where its value comes from: a section/table of the study (§),
a datasheet, or ``fitted:`` and the finding it was fitted to (the plant study,
:mod:`loadcomp.analysis.plant_study`; the findings are checked by ``loadcomp thesis-check``).
"assumed" marks a value no source gives.

Units are in the field names (mm, N, s, kg, Hz, ppm = 10⁻⁶, g = 9.80665 m/s²). Signs: z up
positive, force compression positive, acceleration up positive.
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

_CFG = ConfigDict(extra="forbid", frozen=True)


class ControllerParams(BaseModel):
    """The IRC5's motion: path planning under a torque limit, servo, clock, EGM."""

    model_config = _CFG

    servo_delay_s: float = Field(
        default=0.012, ge=0,
        description=(
            "Motor-side (encoder) motion follows the controller's executed path this much later, "
            "s. Assumed: the IRC5's path-to-servo pipeline (a few 4 ms cycles)."
        ),
    )
    accel_limit_mm_s2: float = Field(
        default=6000.0, gt=0,
        description=(
            "Upward acceleration the path planner allows at the bottom of a 100 cpm stroke, "
            "mm/s² (there the joint-2 motors carry the arm's weight and its upward "
            "acceleration). The planner keeps depth and period and reshapes a stroke that "
            "demands more (flatter bottom, harder start of the down-stroke). Fitted with the "
            "sharpness, the rate exponent and the reshape bound to the uncompensated error "
            "3–8 % in every spring case (§6.1.1): TA48 50 mm at 100 cpm ≤ 8 % needs the 50 mm "
            "stroke (5.5 m/s² demanded) limited a little, TA22 80 mm at 100 cpm ≥ 3 % needs the "
            "80 mm stroke (8.8 m/s²) allowed ≈ 5.9 m/s² — a limit of 5 m/s² gave 2.55 %."
        ),
    )
    accel_limit_rate_exponent: float = Field(
        default=1.0, ge=0, le=2,
        description=(
            "The allowed acceleration scales as (100 cpm / rate)^p: p = 1 a limit on the torque's "
            "rate of change (eq. 4.1 builds the bottom acceleration over a sixth of the period), "
            "p = 0 a pure torque limit. Fitted: with p = 1 (a jerk limit) TA48 50 mm at 120 cpm "
            "stays below 100 cpm (6.7 % vs 8.0 %) and TA22 80 mm drops from 100 to 120 cpm "
            "(§5.5); p = 0.6 (with 6500 mm/s², n = 6) put TA48 at 100 and 120 cpm at 8.3 %."
        ),
    )
    accel_limit_max_reshape: float = Field(
        default=0.95, ge=0, lt=2,
        description=(
            "Most the planner reshapes a stroke (λ ≤ this; λ = 1 halves the bottom's upward "
            "acceleration); beyond it the bottom keeps the rest. Fitted: TA22 80 mm at 120 cpm "
            "below 100 cpm (§5.5) yet ≥ 3 % (§6.1.1): 3.21 % vs 3.26 % (seeds 1–3); the figure "
            "is sensitive (1.1 gave 2.3 %)."
        ),
    )
    accel_limit_sharpness: float = Field(
        default=6.0, ge=1, le=40,
        description=(
            "Sharpness n of the soft limit: bottom acceleration = a/(1 + (a/a_lim)ⁿ)^(1/n) for a "
            "demanded a. Fitted with the limit: n = 6 limits a stroke demanding 0.9 of a_lim by "
            "≈ 7 % (TA48 50 mm at 100 cpm ≤ 8 %, §6.1.1) and shaves ≈ 0.2 % off the 80 cpm "
            "strokes (≤ 0.5 of it) (TA22 50 mm at 80 cpm ≥ 3 %); a planner limits smoothly."
        ),
    )
    stroke_repeatability: float = Field(
        default=0.0022, ge=0, lt=0.1,
        description=(
            "Stroke-to-stroke depth repeatability of the executed path, standard deviation as "
            "a fraction of the commanded depth (each stroke's depth off by a seeded normal "
            "draw; the regulator sees it). Fitted: U95 of the mean peak deviation 0.1–0.15 % "
            "(§6.1.1) — 0.1–0.2 mm per stroke (unsure: no IRB 6620 path figure found)."
        ),
    )
    controller_clock_ppm: float = Field(
        default=15.0, gt=-1000, lt=1000,
        description=(
            "Rate error of the controller's oscillator, ppm (positive: its clock runs fast; "
            "the plan and the EGM cycle run on it). Assumed: a crystal of tens of ppm."
        ),
    )
    egm_period_s: float = Field(
        default=0.004032, gt=0,
        description=(
            "EGM cycle on the controller's clock, s: a real IRC5 measured 4.032 ms (≈ 248 Hz); "
            "nominal 4 ms (abb_libegm, real-cell.md)."
        ),
    )
    egm_jitter_s: float = Field(
        default=2.0e-4, ge=0,
        description=(
            "EGM send-time jitter: each message leaves |N(0, σ)| (clipped at 4σ) after its "
            "cycle tick; this is σ, s. Assumed."
        ),
    )
    egm_noise_mm: float = Field(
        default=5.0e-4, ge=0,
        description=(
            "EGM position noise (resolver), standard deviation, mm. Assumed: with the "
            "quantisation ≈ 90 dB SNR at 50 mm, inside the study's 80–100 dB (§5.2)."
        ),
    )
    egm_quantum_mm: float = Field(
        default=1.0e-3, ge=0,
        description=(
            "EGM position quantisation step, mm (0: none). Assumed (1 µm, the EGM "
            "protobuf's float positions as the controller rounds them)."
        ),
    )


class ArmParams(BaseModel):
    """The flexible arm between the motor encoders and the tool (two modes, backlash)."""

    model_config = _CFG

    arm_link_mass_kg: float = Field(
        default=620.0, gt=0,
        description=(
            "Effective mass of the arm at the TCP in z (upper arm and forearm beyond the joint-2 "
            "gear), kg. Fitted: first mode ≈ 8 Hz with arm_gear_stiffness_n_mm (real-cell.md's "
            "plant study), which makes the dynamic depth deviation at the bottom exceed the "
            "static one even on TA22 at 50 mm/80 cpm (§6.1.8); §6.1.8 gives an arm mass ≈ 900 "
            "kg."
        ),
    )
    arm_wrist_mass_kg: float = Field(
        default=20.0, gt=0,
        description=(
            "Wrist, flange and load-cell mass above the sensing plane at the TCP, kg (the tool "
            "hangs below it). Assumed."
        ),
    )
    arm_gear_stiffness_n_mm: float = Field(
        default=1900.0, gt=0,
        description=(
            "Stiffness of the engaged joint-2 gear and link at the TCP, N/mm. Fitted with the "
            "backlash to Tables 5.1/5.2: 0.34 mm at 45.5 kgf (TA48) and 0.85 mm at 73.1 kgf "
            "(TA22); TCP stiffness of large arms 0.7–2 kN/mm (real-cell.md)."
        ),
    )
    arm_wrist_stiffness_n_mm: float = Field(
        default=4000.0, gt=0,
        description=(
            "Stiffness between link and wrist at the TCP, N/mm: the second mode (≈ 60 Hz with "
            "the wrist and tool). Assumed."
        ),
    )
    arm_mode1_damping: float = Field(
        default=0.06, gt=0, lt=1,
        description=(
            "Damping ratio of the first (gear/link) mode. Assumed: a few % (real-cell.md); 6 % "
            "keeps the ringing after the backlash impacts 'slight' (§5.2)."
        ),
    )
    arm_mode2_damping: float = Field(
        default=0.05, gt=0, lt=1,
        description="Damping ratio of the second (wrist) mode. Assumed.",
    )
    arm_net_weight_n: float = Field(
        default=580.0, gt=0,
        description=(
            "Net weight of the arm at the TCP after the axis-2 balancing device, N: it keeps the "
            "gear on one flank; the gear force reverses (the backlash is crossed) when the "
            "contact force or the downward inertia exceeds it. Fitted to Tables 5.1/5.2: the "
            "deflection is not proportional to load (taken up between 446 and 717 N)."
        ),
    )
    backlash_mm: float = Field(
        default=0.30, ge=0,
        description=(
            "Joint-2 backlash (lost motion at the TCP), mm, crossed whenever the gear force "
            "reverses; its size does not depend on load (§6.1.9). Fitted to Tables 5.1/5.2."
        ),
    )
    backlash_smoothing_mm: float = Field(
        default=0.08, gt=0,
        description=(
            "Width over which a gear flank engages (tooth contact stiffens with load: a "
            "softening-to-zero force law near contact), mm. Fitted to Tables 5.1/5.2."
        ),
    )
    balancer_friction_n: float = Field(
        default=15.0, ge=0,
        description=(
            "Coulomb friction on the link (axis-2 balancing cylinder and bearings), N at the "
            "TCP. Assumed."
        ),
    )
    tip_friction_coefficient: float = Field(
        default=0.0005, ge=0, lt=0.5,
        description=(
            "Friction of the spring's guide on the tool as a fraction of the spring force "
            "(≈ 0.4 N at 730 N): the load cell sees it, the reference (rate × depth) does not. "
            "Assumed."
        ),
    )
    friction_speed_mm_s: float = Field(
        default=1.0, gt=0,
        description=(
            "Speed over which Coulomb friction reverses (F·tanh(v/v_s)), mm/s. Numerical "
            "regularisation, assumed."
        ),
    )


class NetFtParams(BaseModel):
    """The ATI load cell behind the Net F/T box."""

    model_config = _CFG

    rdt_rate_hz: float = Field(
        default=1000.0, gt=0, le=7000,
        description=(
            "RDT output rate, Hz; the box sends every n-th of its 7 kHz samples, n = "
            "round(7000/rate). §5.1 (1000 Hz), ATI Net F/T manual (7000/n)."
        ),
    )
    rdt_buffer_size: int = Field(
        default=40, ge=1, le=100,
        description="Records per datagram in RDT buffered mode (the box's comrdtbsiz in "
                    "netftapi2.xml; a box setting, assumed 40).",
    )
    counts_per_force: float = Field(
        default=100000.0, gt=0,
        description="Counts per N (cfgcpf in netftapi2.xml); ±3300 N → ±3.3e8 counts, well "
                    "inside int32. Assumed (the calibration's own figure).",
    )
    counts_per_torque: float = Field(
        default=100000.0, gt=0,
        description="Counts per N·m (cfgcpt in netftapi2.xml). Assumed.",
    )
    fz_raw_sign: Literal[-1, 1] = Field(
        default=-1,
        description=(
            "Raw Fz counts = fz_raw_sign × (compression-positive force) × counts_per_force; -1: "
            "the sensor's +z points away from the tool (free air at rest reads +m·g·cpf). "
            "Assumed mounting (netft_ingest.force_sign undoes it)."
        ),
    )
    ft_gain_error: float = Field(
        default=0.0056, gt=-0.5, lt=0.5,
        description=(
            "Static gain error of the settled reading: 73.53 kgf read for 73.12 kgf on the "
            "scale (Table 5.1, +0.41 kgf), +0.26 kgf at 45.5 kgf (Table 5.2): one gain, +0.56 %."
        ),
    )
    ft_relax_fraction: float = Field(
        default=0.0032, ge=0, lt=0.2,
        description=(
            "Fraction of a load change the reading loses after responding at once (anelastic "
            "relaxation of the gauges). Fitted: §6.2.4, after a rapid change against a spring "
            "the reading settled 3 N below (a 50 mm TA22 step of ≈ 730 N; ≈ 0.6 N of the 3 N is "
            "the arm settling)."
        ),
    )
    ft_relax_time_s: float = Field(
        default=1.5, gt=0,
        description="Time constant of that settling, s. Assumed (§6.2.4 gives no time).",
    )
    ft_creep_fraction: float = Field(
        default=0.0005, ge=0, lt=0.2,
        description=(
            "Slow creep: further fraction of a load change lost, s. Assumed (§5.4: the load "
            "cell was reset before the static tests to clear bias and creep)."
        ),
    )
    ft_creep_time_s: float = Field(
        default=120.0, gt=0, description="Time constant of the slow creep, s. Assumed.",
    )
    ft_noise_n: float = Field(
        default=0.6, ge=0,
        description=(
            "Fz gauge noise per internal 7 kHz sample, before the filter, standard deviation, "
            "N. Assumed (ATI certificate error 0.10 N at 1112 N is static)."
        ),
    )
    ft_noise_post_n: float = Field(
        default=0.02, ge=0,
        description=(
            "Fz noise added after the filter (output stage), standard deviation per record, N. "
            "Assumed."
        ),
    )
    ft_noise_xy_n: float = Field(
        default=0.3, ge=0,
        description="Fx, Fy gauge noise per 7 kHz sample, standard deviation, N. Assumed.",
    )
    ft_noise_torque_nm: float = Field(
        default=0.015, ge=0,
        description="Torque gauge noise per 7 kHz sample, standard deviation, N·m. Assumed.",
    )
    ft_filter_index: int = Field(
        default=7, ge=0, le=8,
        description=(
            "setuserfilter of the box: 0 off, 1 838, 2 326, 3 152, 4 73, 5 35, 6 18, 7 8, "
            "8 5 Hz (netftapi2.xml; real-cell.md). 7: the default of this cell (assumed)."
        ),
    )
    ft_filter_stages: int = Field(
        default=2, ge=1, le=4,
        description=(
            "Cascaded first-order sections of the box's low-pass at 7 kHz, the cascade −3 dB at "
            "the setting's cutoff. ATI does not document the filter's order or type; assumed "
            "2 (drivers model it as first-order: the compensator is not told)."
        ),
    )
    ft_clock_error: float = Field(
        default=-0.002, gt=-0.01, lt=0.01,
        description=(
            "Relative rate error of the box's 7 kHz oscillator (ft_sequence and the RDT "
            "rate). ATI: rates accurate to ±0.5 %; assumed −0.2 %."
        ),
    )
    ft_latency_s: float = Field(
        default=288e-6, ge=0,
        description="Event-to-Ethernet latency of a record, s (ATI Net F/T manual: 288 µs).",
    )
    ft_full_scale_n: float = Field(
        default=1980.0, gt=0,
        description=(
            "Fz range of the calibration: beyond it the gauges saturate (reading clipped, "
            "status saturation bit), N (real-cell.md: Fz ±1980 N)."
        ),
    )
    ft_full_scale_torque_nm: float = Field(
        default=300.0, gt=0, description="Torque full scale, N·m. Assumed.",
    )


class InstrumentParams(BaseModel):
    """The lab's reference instruments on the tool: interferometer and accelerometer."""

    model_config = _CFG

    itf_rate_hz: float = Field(
        default=1000.0, gt=0, le=100000,
        description=(
            "Interferometer output rate, Hz (the IDS3010 samples up to 500 kHz; the lab's "
            "SampleInterval, assumed 1 ms)."
        ),
    )
    itf_noise_nm: float = Field(
        default=2.0, ge=0,
        description=(
            "Displacement noise per head and sample, nm (air path of ≈ 100 mm; assumed; the "
            "IDS3010's own noise is pm-level)."
        ),
    )
    itf_scale_a_ppm: float = Field(
        default=0.8, gt=-100, lt=100,
        description="Scale error of head A, ppm (IDS3010: ±1 ppm; assumed within it).",
    )
    itf_scale_b_ppm: float = Field(
        default=-0.6, gt=-100, lt=100,
        description="Scale error of head B, ppm (IDS3010: ±1 ppm; assumed within it).",
    )
    itf_misalign_a_deg: float = Field(
        default=0.0, ge=0, lt=10,
        description="Angle between head A's beam and the motion, deg (cosine error). Assumed.",
    )
    itf_misalign_b_deg: float = Field(
        default=0.5, ge=0, lt=10,
        description=(
            "Angle between head B's beam and the motion, deg: a misaligned head (cos 0.5° = "
            "−38 ppm). Assumed."
        ),
    )
    itf_head_offset_mm: float = Field(
        default=60.0, ge=0,
        description=(
            "Distance of each head from the tool axis (either side of the boom), mm: a tilt of "
            "the tool moves them oppositely, the average cancels it. Assumed."
        ),
    )
    itf_tilt_rad_per_mm: float = Field(
        default=6.0e-4, ge=0,
        description=(
            "Tool tilt per mm of arm deflection (tool − encoder side), rad/mm (a bending arm "
            "rotates the flange). Assumed."
        ),
    )
    itf_clock_ppm: float = Field(
        default=-4.0, gt=-1000, lt=1000,
        description="Rate error of the interferometer's clock, ppm. Assumed.",
    )
    acc_interval_ms: int = Field(
        default=10, ge=1, le=1000,
        description=(
            "Accelerometer data interval, ms (Phidgets MOT1100: ≥ 10 ms, i.e. at most 100 Hz; "
            "the 1 kHz class of loadcomp.sim.instruments.ACCEL_CLASSES: 1 ms)."
        ),
    )
    acc_range_g: float = Field(
        default=8.0, gt=0,
        description="Accelerometer range, g (Phidgets MOT1100: ±8 g); readings clip there.",
    )
    acc_resolution_g: float = Field(
        default=16.0 / 65536, ge=0,
        description="Accelerometer resolution, g (16 bits over ±8 g; assumed).",
    )
    acc_noise_g: float = Field(
        default=0.002, ge=0,
        description="Accelerometer noise per reading, standard deviation, g. Assumed.",
    )
    acc_bandwidth_hz: float = Field(
        default=40.0, gt=0,
        description=(
            "Accelerometer's internal low-pass (first order) before the 100 Hz output, Hz. "
            "Assumed."
        ),
    )
    acc_tilt_deg: float = Field(
        default=1.0, ge=0, lt=45,
        description="Mounting tilt of the accelerometer's z axis from the tool axis, deg. "
                    "Assumed.",
    )
    acc_clock_ppm: float = Field(
        default=40.0, gt=-1000, lt=1000,
        description="Rate error of the accelerometer's (VINT hub's) clock, ppm. Assumed.",
    )
