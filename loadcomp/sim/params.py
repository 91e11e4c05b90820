"""Parameters of the simulated test cell (the ``sim:`` section of ``pipeline.yaml``).

Units are in the field names (mm, N, s, kg, Hz, cpm = compressions per minute, kgf = 9.80665 N).
Sign conventions: z up positive; force compression positive; acceleration up positive.

The defaults reproduce the real cell (ABB IRB 6620 + ATI load cell + 4.5 kg compression tool);
the figures they were tuned against are checked by ``loadcomp sim-check``
(:mod:`loadcomp.analysis.simcheck`).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from loadcomp.runtime.config import ConfigError, PipelineConfig

G_M_S2 = 9.80665
"""Standard gravity, m/s²."""

KGF_N = G_M_S2
"""One kilogram-force in N."""

NETFT_FILTER_CUTOFF_HZ: dict[int, float | None] = {
    0: None, 1: 838.0, 2: 326.0, 3: 152.0, 4: 73.0, 5: 35.0, 6: 18.0, 7: 8.0,
}
"""Net F/T selectable low-pass filter: index → cutoff, Hz (0: no filter)."""


class ProcedureStep(BaseModel):
    """One row of the RAPID procedure table (a "target")."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    depth_mm: float = Field(
        default=50.0, gt=0, le=150,
        description=(
            "Target compression depth below the contact zero point, mm, as the robot measures it "
            "(encoder side)."
        ),
    )
    rate_cpm: float = Field(
        default=100.0, ge=1, le=200,
        description=(
            "Compression rate, compressions/min."
        ),
    )
    count: int = Field(
        default=60, ge=1, le=100000,
        description=(
            "Number of compressions in this step."
        ),
    )
    pause_s: float = Field(
        default=0.0, ge=0,
        description=(
            "Pause at the contact zero point after the step, s."
        ),
    )


class CellParams(BaseModel):
    """Every knob of the simulated cell; every field has a default.

    Nothing here is random except through ``seed``: the same params give bit-identical streams.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    seed: int = Field(
        default=0, ge=0,
        description=(
            "Seed of all random streams (EGM noise and send jitter, F/T noise); each stream has "
            "its own generators."
        ),
    )

    # --- session timing -------------------------------------------------------------------
    idle_before_s: float = Field(
        default=3.0, ge=0.5,
        description=(
            "Idle at rest in free air before the RAPID running flag goes TRUE (long enough to "
            "tare), s."
        ),
    )
    settle_s: float = Field(
        default=0.5, ge=0,
        description=(
            "Wait after the running flag goes TRUE before the approach, s."
        ),
    )
    approach_s: float = Field(
        default=1.0, gt=0,
        description=(
            "Approach move from the start pose to the contact zero point (minimum-jerk), s."
        ),
    )
    contact_dwell_s: float = Field(
        default=0.3, ge=0,
        description=(
            "Dwell at the contact zero point before the first compression, s."
        ),
    )
    retract_s: float = Field(
        default=1.0, gt=0,
        description=(
            "Retract move back to the start pose, s."
        ),
    )
    idle_after_s: float = Field(
        default=2.0, ge=0,
        description=(
            "Idle after the running flag goes FALSE, s."
        ),
    )
    clearance_mm: float = Field(
        default=20.0, gt=0,
        description=(
            "Start pose height above the contact zero point, mm."
        ),
    )

    # --- geometry -------------------------------------------------------------------------
    contact_zero_z_mm: float = Field(
        default=600.0,
        description=(
            "TCP z of the contact zero point, robot base frame, mm."
        ),
    )
    tcp_x_mm: float = Field(
        default=1500.0,
        description=(
            "Constant TCP x, robot base frame, mm."
        ),
    )
    tcp_y_mm: float = Field(
        default=0.0,
        description=(
            "Constant TCP y, robot base frame, mm."
        ),
    )
    tool_length_mm: float = Field(
        default=300.0, gt=0,
        description=(
            "Flange to TCP along the (vertical, pointing down) tool axis, mm; used for the joint "
            "angles."
        ),
    )

    # --- test object ----------------------------------------------------------------------
    test_object: Literal["free", "TA22", "TA48", "custom"] = Field(
        default="TA22",
        description=(
            "free air; TA22 (14.60 N/mm) or TA48 (8.98 N/mm) calibration spring; or a user-defined"
            " spring (custom_* fields)."
        ),
    )
    preload_n: float = Field(
        default=5.0, ge=0,
        description=(
            "Spring force at the contact zero point (depth 0), N; above it the force falls to 0 "
            "over preload/rate mm."
        ),
    )
    custom_rate_n_mm: float = Field(
        default=10.0, gt=0,
        description=(
            "Custom spring rate, N/mm."
        ),
    )
    custom_free_length_mm: float = Field(
        default=200.0, gt=0,
        description=(
            "Custom spring free length, mm."
        ),
    )
    custom_solid_length_mm: float = Field(
        default=120.0, gt=0,
        description=(
            "Custom spring solid (fully compressed) length, mm."
        ),
    )
    solid_stiffness_n_mm: float = Field(
        default=2000.0, gt=0,
        description=(
            "Stiffness once a spring has bottomed out (coils solid), N/mm."
        ),
    )

    # --- tool -----------------------------------------------------------------------------
    tool_mass_kg: float = Field(
        default=4.5, ge=0,
        description=(
            "Mass below the load cell's sensing plane, kg; the load cell reads F_contact − m·(g + "
            "a)."
        ),
    )

    # --- procedure and RAPID depth regulator ----------------------------------------------
    procedure: tuple[ProcedureStep, ...] = Field(
        default=(ProcedureStep(),), min_length=1, max_length=6,
        description=(
            "RAPID procedure table, up to 6 targets, run in order."
        ),
    )
    loops: int = Field(
        default=1, ge=1, le=1000,
        description=(
            "Times the procedure table is run."
        ),
    )
    regulator_gain: float = Field(
        default=0.15, ge=0, le=1.5,
        description=(
            "Proportional depth regulator: commanded-depth factor += gain·(target − "
            "reached)/target after each compression (reached = encoder-side depth)."
        ),
    )
    regulator_initial_fraction: float = Field(
        default=0.75, gt=0, le=1.5,
        description=(
            "Commanded depth of the first compression as a fraction of the target."
        ),
    )
    halt_delay_s: float = Field(
        default=0.02, ge=0,
        description=(
            "RAPID reaction time from a load-cell saturation to the halt (stop and retract), s."
        ),
    )

    halt_stop_s: float = Field(
        default=0.05, gt=0,
        description=(
            "Duration of the quick stop at a halt before the retract, s."
        ),
    )

    # --- robot motion errors --------------------------------------------------------------
    servo_delay_s: float = Field(
        default=0.012, ge=0,
        description=(
            "Encoder-side motion lags the planned (EGM-commanded) path by this delay, s."
        ),
    )
    servo_rounding_s2: float = Field(
        default=8.0e-4, ge=0,
        description=(
            "Servo rounding T²: encoder z = planned z + T²·planned a (delayed), s²; it makes the "
            "robot fall short of deep fast targets (the regulator makes up)."
        ),
    )
    arm_dynamic_compliance_s2: float = Field(
        default=1.2e-5, ge=0,
        description=(
            "Dynamic deviation at motion reversal: true z = encoder z − C·a, s² (mm per mm/s²); "
            "≈0.1 mm at 50 mm/120 cpm."
        ),
    )
    compliance_mm_per_n: float = Field(
        default=6.38e-4, ge=0,
        description=(
            "Arm compliance: the true tool rises c·F above the encoder-side z (F contact force, "
            "N), mm/N (0.0063 mm/kgf); with the backlash: 0.85 mm at 73 kgf, 0.34 mm at 45 kgf."
        ),
    )
    compliance_mm_per_n2: float = Field(
        default=0.0, ge=0,
        description=(
            "Optional quadratic (softening) compliance term: δ += c2·F², mm/N²."
        ),
    )
    backlash_mm: float = Field(
        default=0.486, ge=0,
        description=(
            "Joint backlash (lost motion at the TCP) taken up when the contact force reverses the "
            "net, gravity-preloaded joint torque: the tool rises this much more, mm."
        ),
    )
    backlash_force_n: float = Field(
        default=600.0, gt=0,
        description=(
            "Contact force at which the net joint torque reverses (centre of the backlash take-"
            "up), N."
        ),
    )
    backlash_width_n: float = Field(
        default=80.0, gt=0,
        description=(
            "Force width of the smooth (logistic) backlash take-up, N."
        ),
    )

    # --- EGM ------------------------------------------------------------------------------
    egm_period_s: float = Field(
        default=0.004, gt=0,
        description=(
            "Nominal EGM cycle, s (a real IRC5 measured 4.032 ms, ≈248 Hz)."
        ),
    )
    egm_jitter_s: float = Field(
        default=2.0e-4, ge=0,
        description=(
            "EGM send-time jitter: each message leaves |N(0, σ)| (clipped at 4σ) after its "
            "cycle tick k·egm_period_s; this is σ, s."
        ),
    )
    egm_noise_mm: float = Field(
        default=5.0e-4, ge=0,
        description=(
            "EGM position noise, standard deviation, mm (with the quantisation ≈ 90 dB SNR at 50 "
            "mm)."
        ),
    )
    egm_quantum_mm: float = Field(
        default=1.0e-3, ge=0,
        description=(
            "EGM position quantisation step, mm (0: none)."
        ),
    )

    # --- load cell / Net F/T --------------------------------------------------------------
    rdt_rate_hz: float = Field(
        default=1000.0, gt=0, le=7000,
        description=(
            "Net F/T RDT output rate, Hz."
        ),
    )
    rdt_buffer_size: int = Field(
        default=40, ge=1, le=100,
        description=(
            "Records per datagram in RDT buffered mode (the box's comrdtbsiz)."
        ),
    )
    counts_per_force: float = Field(
        default=100000.0, gt=0,
        description=(
            "Counts per N (cfgcpf); ±3300 N → ±3.3e8 counts, well inside int32."
        ),
    )
    counts_per_torque: float = Field(
        default=100000.0, gt=0,
        description=(
            "Counts per N·m (cfgcpt)."
        ),
    )
    fz_raw_sign: Literal[-1, 1] = Field(
        default=-1,
        description=(
            "Raw Fz counts = fz_raw_sign × (compression-positive force) × counts_per_force; -1: "
            "the sensor's +z points away from the tool (free air at rest reads +m·g·cpf)."
        ),
    )
    ft_gain_error: float = Field(
        default=0.0056, gt=-0.5, lt=0.5,
        description=(
            "Static gain error of the force reading (+0.0056: 73.53 kgf read for a true 73.12 "
            "kgf)."
        ),
    )
    ft_noise_n: float = Field(
        default=0.15, ge=0,
        description=(
            "Fz noise, standard deviation per sample before the filter, N."
        ),
    )
    ft_noise_xy_n: float = Field(
        default=0.08, ge=0,
        description=(
            "Fx, Fy noise, standard deviation, N."
        ),
    )
    ft_noise_torque_nm: float = Field(
        default=0.004, ge=0,
        description=(
            "Torque noise, standard deviation, N·m."
        ),
    )
    ft_filter_index: int = Field(
        default=7, ge=0, le=7,
        description=(
            "Net F/T low-pass filter index: 0 none, 1 838 Hz, 2 326 Hz, 3 152 Hz, 4 73 Hz, 5 35 "
            "Hz, 6 18 Hz, 7 8 Hz (first order)."
        ),
    )
    ft_full_scale_n: float = Field(
        default=3300.0, gt=0,
        description=(
            "Force full scale; beyond it the gauges saturate (reading clipped, status saturation "
            "bit), N."
        ),
    )
    ft_full_scale_torque_nm: float = Field(
        default=300.0, gt=0,
        description=(
            "Torque full scale, N·m."
        ),
    )


def cell_params(cfg: PipelineConfig | Mapping[str, Any]) -> CellParams:
    """The simulated cell of a pipeline (its ``sim:`` section, or that mapping), validated.

    Raises :class:`~loadcomp.runtime.config.ConfigError` naming each bad field as ``sim.<field>``.
    """
    data = cfg.sim if isinstance(cfg, PipelineConfig) else cfg
    try:
        return CellParams.model_validate(dict(data))
    except ValidationError as err:
        lines = [f"sim: {err.error_count()} problem(s)"]
        for e in err.errors():
            path = ".".join(["sim", *(str(p) for p in e["loc"])])
            msg = "unknown key; remove it or check its spelling" \
                if e["type"] == "extra_forbidden" else e["msg"]
            lines.append(f"  {path}: {msg} (got {e.get('input')!r})")
        raise ConfigError("\n".join(lines)) from None


def with_sim(cfg: PipelineConfig, params: CellParams) -> PipelineConfig:
    """``cfg`` with its ``sim:`` section replaced by ``params``."""
    return cfg.model_copy(update={"sim": params.model_dump(mode="json")})
