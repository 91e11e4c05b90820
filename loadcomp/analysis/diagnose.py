"""``loadcomp diagnose``: why a case's peaks deviate, on the simulated cell, from its truth.

The compensated force is F_comp = F_mes + m·a_est (N, compression positive; a in mm/s², up
positive). Against the simulator's truth — the contact force F_c and the tool's acceleration
a_tool — each counted peak's deviation (compensated peak − reference, N) splits, at the force
sample the peak was taken at, into three parts:

- **acceleration**: m·(a_est − a_tool), what the estimator got wrong about the tool's motion;
- **force front**: F_mes − (F_c − m·a_tool), what the calibrated, de-filtered, tared load cell
  got wrong about the force on it (the filter inversion, the settling, the gain, the tare);
- **peak shape**: the rest, F_comp's maximum against the reference's — the reference peaks
  elsewhere in the stroke, or sharper than what the estimate reconstructs (a ringing that the
  EGM does not see).

The truth is sampled at the poses' receive times. The offset that puts it on the force samples'
timeline is fitted (the shift of F_c − m·a_tool that best explains F_mes, on a 0.25 ms grid
within ±30 ms) and reported. Diagnosis only: this reads the simulator's truth, so nothing in the
estimators, the compensator or the calibration may use it.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from loadcomp.analysis.campaign import estimator_configs
from loadcomp.processing.estimation import EstimatorConfig
from loadcomp.processing.offline import NodeResult, run_node
from loadcomp.processing.peaks import KGF_N
from loadcomp.processing.settings import NodeSettings
from loadcomp.runtime.config import PipelineConfig

DIAGNOSED = ("diff", "harmonic", "arm", "accel_kfl")
"""The estimators diagnosed unless told: the study's baseline, the best of ours with EGM + load
cell, the one the calibration deploys with them, and the fusion it deploys with the
accelerometer."""
OFFSET_SPAN_NS = 30_000_000
OFFSET_STEP_NS = 250_000


@dataclass(frozen=True)
class Diagnosis:
    """One estimator's mean parts over a case's counted peaks (kgf; module docstring), and the
    rms of its acceleration error over the tared force samples (mm/s²)."""

    estimator: str
    n: int
    deviation_kgf: float
    acceleration_kgf: float
    force_front_kgf: float
    peak_shape_kgf: float
    accel_rms_mm_s2: float


@dataclass(frozen=True)
class CaseDiagnosis:
    case: str  # the case's name, or the recording's path
    seed: int | None  # None: a recording
    tool_mass_kg: float
    truth_offset_ms: float  # truth time + offset = the force samples' time
    front_rms_n: float  # F_mes − (F_c − m·a_tool) over the tared samples at that offset
    rows: list[Diagnosis]

    def describe(self) -> dict[str, object]:
        return asdict(self)


def truth_offset(t_ns: np.ndarray, f_mes: np.ndarray, t_truth: np.ndarray,
                 f_expected: np.ndarray) -> tuple[int, float]:
    """The shift d (ns) of the truth's F_c − m·a_tool that best explains F_mes (least rms), and
    that rms (N)."""
    best: tuple[float, int] | None = None
    for d in range(-OFFSET_SPAN_NS, OFFSET_SPAN_NS + 1, OFFSET_STEP_NS):
        e = f_mes - np.interp(t_ns + d, t_truth, f_expected)
        v = float(np.mean(e ** 2))
        if best is None or v < best[0]:
            best = (v, d)
    assert best is not None
    return best[1], best[0] ** 0.5


def decompose(res: NodeResult, t_truth: np.ndarray, a_tool: np.ndarray, f_contact: np.ndarray
              ) -> tuple[float, int, float, list[Diagnosis]]:
    """The tool mass the node tared (kg), the truth's offset, the front's rms and each
    estimator's parts (module docstring) from a node's result and the truth (host ns, mm/s², N);
    ValueError when no force sample was tared."""
    first = next(iter(res.forces.values()), None)
    if first is None or not first.tared.any():
        raise ValueError("no tared force sample: nothing to diagnose")
    ok = first.tared
    m_kg = float(np.median(first.m_tool_kg[ok]))
    expected = f_contact - m_kg * a_tool * 1e-3
    off, front_rms = truth_offset(first.time_ns[ok], first.fz_mes_n[ok], t_truth, expected)
    rows = []
    for name, fc in res.forces.items():
        t = fc.time_ns + off
        a_true = np.interp(t, t_truth, a_tool)
        f_c = np.interp(t, t_truth, f_contact)
        dev, acc, front = [], [], []
        for p in res.peaks.get(name, []):
            if not (p.counted and p.HasField("reference_force_n")):
                continue
            i = min(int(np.searchsorted(fc.time_ns, p.time_ns)), len(t) - 1)
            dev.append(p.peak_force_n - p.reference_force_n)
            acc.append(fc.m_tool_kg[i] * (fc.a_mm_s2[i] - a_true[i]) * 1e-3)
            front.append(fc.fz_mes_n[i] - (f_c[i] - fc.m_tool_kg[i] * a_true[i] * 1e-3))
        if not dev:
            continue
        d, a, f = (float(np.mean(x)) / KGF_N for x in (dev, acc, front))
        err = (fc.a_mm_s2 - a_true)[fc.tared]
        rows.append(Diagnosis(name, len(dev), d, a, f, d - a - f,
                              float(np.sqrt(np.mean(err ** 2))) if len(err) else float("nan")))
    return m_kg, off, front_rms, rows


def diagnose_case(cfg: PipelineConfig, case: str, seed: int, names: Sequence[str] = DIAGNOSED,
                  adjust: Callable[[NodeSettings], NodeSettings] | None = None) -> CaseDiagnosis:
    """Simulate ``case`` (``seed``) and diagnose ``names`` as the pipeline runs them (its
    calibration file's delays and arm mode fill theirs); ``adjust``: a change to the settings
    first (an ablation of the campaign's)."""
    from loadcomp.analysis.simulate import case_session, simulate_session

    params = case_session(case, seed, cfg)
    sess = simulate_session(params, cfg, with_raw=False)
    st = NodeSettings.from_config(
        cfg, estimators=estimator_configs(names, params.procedure[0].rate_cpm))
    res = run_node(sess.inputs, adjust(st) if adjust is not None else st)
    m, off, front_rms, rows = decompose(res, sess.truth_t_ns, sess.truth.a_true_mm_s2,
                                        sess.truth.contact_force_n)
    return CaseDiagnosis(case, seed, m, off / 1e6, front_rms, rows)


def diagnose_recording(path: Path, estimators: Sequence[EstimatorConfig] | None = None,
                       meta: dict[str, dict[str, str]] | None = None) -> CaseDiagnosis:
    """A recording of the simulated cell (a live run's or ``simulate``'s) replayed through the
    node settings it was made with (``estimators`` instead of its own) and diagnosed against its
    ``sim/truth``; ValueError for a recording without one (a real cell's) or without a tare.
    ``meta``: the file's metadata records when the caller has read them already."""
    from loadcomp.proto import loadcomp_pb2 as pb
    from loadcomp.recording.reading import node_inputs, settings_from_metadata, with_estimators
    from loadcomp.recording.stored import iter_recorded, read_metadata, topics_of
    from loadcomp.runtime.topics import TRUTH, relative

    truth = [pb.Truth.FromString(r.data) for r in iter_recorded(
        path, [t for t in topics_of(path) if relative(t) == TRUTH])]
    if not truth:
        raise ValueError(f"{path}: no {TRUTH} channel — the diagnosis needs the simulated "
                         f"cell's truth (a real cell's recording has none)")
    meta = read_metadata(path) if meta is None else meta
    st = settings_from_metadata(meta)
    res = run_node(node_inputs(path), with_estimators(st, estimators, meta) if estimators else st)
    try:
        m, off, front_rms, rows = decompose(
            res, np.array([x.recv_time_ns for x in truth], dtype=np.int64),
            np.array([x.a_true_mm_s2 for x in truth]),
            np.array([x.contact_force_n for x in truth]))
    except ValueError as e:
        raise ValueError(f"{path}: {e}") from None
    return CaseDiagnosis(str(path), None, m, off / 1e6, front_rms, rows)


__all__ = ["DIAGNOSED", "CaseDiagnosis", "Diagnosis", "decompose", "diagnose_case",
           "diagnose_recording", "truth_offset"]
