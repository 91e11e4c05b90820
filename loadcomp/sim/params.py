"""Parameters of the simulated test cell (the ``sim:`` section of ``pipeline.yaml``).

Units are in the field names (mm, N, s, kg, Hz, cpm = compressions per minute, kgf = 9.80665 N).
Sign conventions: z up positive; force compression positive; acceleration up positive.

The defaults reproduce the real cell (ABB IRB 6620 on an IRC5, ATI load cell behind a Net F/T,
a compression tool, the lab's interferometer and accelerometer). Every field's description says
where its value comes from (a section or table of the study this product grows from, a
datasheet) or which finding it was fitted to; the findings are checked by ``loadcomp
thesis-check`` (:mod:`loadcomp.analysis.thesis`) and ``loadcomp sim-check``
(:mod:`loadcomp.analysis.simcheck`). The physics groups live in
:mod:`loadcomp.sim.params_physics`.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from loadcomp.runtime.config import ConfigError, PipelineConfig
from loadcomp.sim.params_physics import (
    ArmParams,
    ControllerParams,
    InstrumentParams,
    NetFtParams,
)

G_M_S2 = 9.80665
"""Standard gravity, m/s²."""

KGF_N = G_M_S2
"""One kilogram-force in N."""

NETFT_FILTER_CUTOFF_HZ: dict[int, float | None] = {
    0: None, 1: 838.0, 2: 326.0, 3: 152.0, 4: 73.0, 5: 35.0, 6: 18.0, 7: 8.0, 8: 5.0,
}
"""Net F/T ``setuserfilter``: index → cutoff, Hz (0: no filter); netftapi2.xml, real-cell.md."""


class ProcedureStep(BaseModel):
    """One row of the RAPID procedure table (a "target")."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    depth_mm: float = Field(
        default=50.0, gt=0, le=150,
        description=(
            "Target compression depth below the contact zero point, mm, as the robot measures it "
            "(encoder side). §5.1: 50 and 80 mm."
        ),
    )
    rate_cpm: float = Field(
        default=100.0, ge=1, le=200,
        description=(
            "Compression rate, compressions/min. §5.1: 80, 100, 120 cpm."
        ),
    )
    count: int = Field(
        default=60, ge=1, le=100000,
        description=(
            "Number of compressions in this step. §5.1: 60 per test."
        ),
    )
    pause_s: float = Field(
        default=0.0, ge=0,
        description=(
            "Pause at the contact zero point after the step, s. Assumed."
        ),
    )
    hold_s: float = Field(
        default=0.0, ge=0, le=600,
        description=(
            "0: the step's rows are compressions (eq. 4.1). > 0: each of its ``count`` rows is a "
            "press-and-hold instead: a quintic move from the contact zero point to ``depth_mm`` "
            "in half a period of ``rate_cpm`` (rapid: 0.25 s at 120 cpm), a hold there of "
            "``hold_s`` s (the RAPID program's WaitTime at the bottom; the load cell's settling, "
            "§6.2.4, and creep), the same move back. No depth regulation (a MoveL to the "
            "depth). The calibration procedure's spring step."
        ),
    )


class CellParams(InstrumentParams, NetFtParams, ArmParams, ControllerParams):
    """Every knob of the simulated cell; every field has a default.

    Nothing here is random except through ``seed``: the same params give bit-identical streams.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    seed: int = Field(
        default=0, ge=0,
        description=(
            "Seed of all random streams (EGM noise and send jitter, F/T and instrument noise); "
            "each stream has its own generators."
        ),
    )

    # --- session timing -------------------------------------------------------------------
    idle_before_s: float = Field(
        default=3.0, ge=0.5,
        description=(
            "Idle at rest in free air before the RAPID running flag goes TRUE (long enough to "
            "tare), s. Assumed."
        ),
    )
    settle_s: float = Field(
        default=0.5, ge=0,
        description=(
            "Wait after the running flag goes TRUE before the approach, s. Assumed."
        ),
    )
    approach_s: float = Field(
        default=1.0, gt=0,
        description=(
            "Approach move from the start pose to the contact zero point (minimum-jerk), s. "
            "Assumed."
        ),
    )
    contact_dwell_s: float = Field(
        default=0.3, ge=0,
        description=(
            "Dwell at the contact zero point before the first compression, s (the study tared "
            "here with the preload on, §6.1.10). Assumed."
        ),
    )
    retract_s: float = Field(
        default=1.0, gt=0,
        description=(
            "Retract move back to the start pose, s. Assumed."
        ),
    )
    idle_after_s: float = Field(
        default=2.0, ge=0,
        description=(
            "Idle after the running flag goes FALSE, s. Assumed."
        ),
    )
    clearance_mm: float = Field(
        default=20.0, gt=0,
        description=(
            "Start pose height above the contact zero point, mm. Assumed."
        ),
    )

    # --- geometry -------------------------------------------------------------------------
    contact_zero_z_mm: float = Field(
        default=600.0,
        description=(
            "TCP z of the contact zero point, robot base frame, mm. Assumed (a stretched pose, "
            "§6.1.8)."
        ),
    )
    tcp_x_mm: float = Field(
        default=1500.0,
        description=(
            "Constant TCP x, robot base frame, mm. Assumed."
        ),
    )
    tcp_y_mm: float = Field(
        default=0.0,
        description=(
            "Constant TCP y, robot base frame, mm. Assumed."
        ),
    )
    tool_length_mm: float = Field(
        default=300.0, gt=0,
        description=(
            "Flange to TCP along the (vertical, pointing down) tool axis, mm; used for the joint "
            "angles. Assumed."
        ),
    )

    # --- test object ----------------------------------------------------------------------
    test_object: Literal["free", "TA22", "TA48", "custom"] = Field(
        default="TA22",
        description=(
            "free air; TA22 (14.60 N/mm) or TA48 (8.98 N/mm) calibration spring (§5.4: 14.599 and "
            "8.981 N/mm from the interferometer); or a user-defined spring (custom_* fields)."
        ),
    )
    preload_n: float = Field(
        default=5.0, ge=0,
        description=(
            "Spring force at the contact zero point (depth 0), N; above it the force falls to 0 "
            "over preload/rate mm. §5.1: 5 N."
        ),
    )
    custom_rate_n_mm: float = Field(
        default=10.0, gt=0,
        description=(
            "Custom spring rate, N/mm. User setting."
        ),
    )
    custom_free_length_mm: float = Field(
        default=200.0, gt=0,
        description=(
            "Custom spring free length, mm. User setting."
        ),
    )
    custom_solid_length_mm: float = Field(
        default=120.0, gt=0,
        description=(
            "Custom spring solid (fully compressed) length, mm. User setting."
        ),
    )
    solid_stiffness_n_mm: float = Field(
        default=2000.0, gt=0,
        description=(
            "Stiffness once a spring has bottomed out (coils solid), N/mm. Assumed (§5.1: TA48 "
            "bottomed out in a deeper dynamic test)."
        ),
    )

    # --- tool -----------------------------------------------------------------------------
    tool_mass_kg: float = Field(
        default=6.3, ge=0,
        description=(
            "Mass below the load cell's sensing plane, kg; the load cell reads F_contact − m·(g + "
            "a). The study never states it; fitted: uncompensated error ≥ 3 % at 80 cpm "
            "(§6.1.1; real-cell.md's rough plant study points to about 5 kg, 3.5–6)."
        ),
    )

    # --- procedure and RAPID depth regulator ----------------------------------------------
    procedure: tuple[ProcedureStep, ...] = Field(
        default=(ProcedureStep(),), min_length=1, max_length=6,
        description=(
            "RAPID procedure table, up to 6 targets, run in order (§5.1)."
        ),
    )
    loops: int = Field(
        default=1, ge=1, le=1000,
        description=(
            "Times the procedure table is run. User setting."
        ),
    )
    regulator_gain: float = Field(
        default=0.15, ge=0, le=1.5,
        description=(
            "Proportional depth regulator: commanded-depth factor += gain·(target − "
            "reached)/target after each compression (reached = encoder-side depth). Fitted: "
            "15–20 compressions to settle (§5.1)."
        ),
    )
    regulator_initial_fraction: float = Field(
        default=0.75, gt=0, le=1.5,
        description=(
            "Commanded depth of the first compression as a fraction of the target. Fitted: the "
            "first compression slightly shallow (§5.1, fig. 5.2)."
        ),
    )
    halt_delay_s: float = Field(
        default=0.02, ge=0,
        description=(
            "RAPID reaction time from a load-cell saturation to the halt (stop and retract), s. "
            "Assumed (§5.1: a bottomed-out TA48 test ended after 2 compressions)."
        ),
    )

    halt_stop_s: float = Field(
        default=0.05, gt=0,
        description=(
            "Duration of the quick stop at a halt before the retract, s. Assumed."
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
