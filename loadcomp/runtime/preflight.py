"""What a pipeline must have before ``loadcomp run`` starts anything on a real cell.

- :func:`calibration_gap`: the one place that decides whether the compensator is calibrated.
- :func:`real_devices`: which of the cell's devices the pipeline talks to for real (its simulator
  is not enabled in the file; ``--only`` does not change it).
- :func:`preflight`: refusals (nothing starts) and warnings (the run starts, loudly) for the
  services about to run. A real cell refuses an uncalibrated compensator unless allowed
  (``compensator.allow_uncalibrated`` or ``loadcomp run --uncalibrated``) and an RWS supervisor
  without a configured password (ABB's factory default is for the simulated cell only).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

from loadcomp.runtime.config import CompensatorSettings, MissingSecretError, PipelineConfig

DEVICES = (("robot", "robot_sim"), ("netft", "netft_sim"))  # device, the service simulating it


def calibration_gap(comp: CompensatorSettings) -> str | None:
    """What the compensator's static calibration lacks, or None when it has one.

    Calibrated: a calibration file (``calibration``, ``loadcomp calibrate``: static test and
    identification), a ``calibration_csv`` (gain and compliance from the lab's static test,
    ``loadcomp spring-rate``), or a measured gain (not the default 1.0 exactly) *and* a compliance
    (``compliance_table`` or ``compliance_mm_per_kgf`` > 0). Either part missing is enough to fail
    the target: the gain error seen on the cell (+0.56 %) is 0.41 kgf at 73 kgf, the unmodelled arm
    deflection 0.3–0.9 mm of depth.
    """
    if comp.calibration is not None or comp.calibration_csv is not None:
        return None
    missing = []
    if comp.gain == 1.0:
        missing.append("compensator.gain is the default 1.0")
    if comp.compliance_table is None and comp.compliance_mm_per_kgf == 0.0:
        missing.append("no compliance (compensator.compliance_table or compliance_mm_per_kgf)")
    if not missing:
        return None
    return "; ".join(missing) + " (calibrate the cell: `loadcomp calibrate`, then "\
        "compensator.calibration; or the static test alone: `loadcomp spring-rate`, then "\
        "compensator.calibration_csv)"


def real_devices(cfg: PipelineConfig) -> list[str]:
    """The devices of the cell this pipeline reaches for real: ``robot`` unless ``robot_sim`` is
    enabled, ``netft`` unless ``netft_sim`` is."""
    return [dev for dev, sim in DEVICES if not cfg.services[sim].enabled]


@dataclass
class Preflight:
    refusals: list[str] = field(default_factory=list)  # nothing may start
    warnings: list[str] = field(default_factory=list)  # starts, and says so loudly
    uncalibrated: str | None = None  # the calibration gap of a real cell allowed to run anyway


def preflight(cfg: PipelineConfig, services: Iterable[str], *,
              allow_uncalibrated: bool = False) -> Preflight:
    """Check the pipeline for the ``services`` about to start (``allow_uncalibrated``: the run's
    ``--uncalibrated``)."""
    names = set(services)
    out = Preflight()
    real = real_devices(cfg)
    gap = calibration_gap(cfg.compensator)
    if "compensator" in names and real and gap is not None:
        allowed_by = ("compensator.allow_uncalibrated" if cfg.compensator.allow_uncalibrated
                      else "--uncalibrated" if allow_uncalibrated else None)
        if allowed_by is None:
            out.refusals.append(
                f"the compensator is uncalibrated on a real cell ({', '.join(real)}): {gap}. "
                "Calibrate it, or run uncalibrated on purpose with `loadcomp run --uncalibrated` "
                "or compensator.allow_uncalibrated: true"
            )
        else:
            out.uncalibrated = gap
            out.warnings.append(
                f"UNCALIBRATED compensator on a real cell ({allowed_by}): {gap}; forces and "
                "peaks of this run are not traceable"
            )
    if "rws_supervisor" in names:
        try:
            cfg.rws_password()
        except MissingSecretError as err:
            out.refusals.append(str(err))
        except OSError as err:  # the supervisor retries: the file may be fixed while it runs
            out.warnings.append(
                f"cannot read robot.rws_password_file ({err.strerror or type(err).__name__}); "
                "rws_supervisor retries every rws_supervisor.auth_retry_s"
            )
    return out
