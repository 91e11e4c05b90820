"""``loadcomp report FILE.mcap``: the per-estimator peak-deviation table of a recording.

Peaks come from the recording's ``peak/<estimator>`` channels; a recording without them (e.g.
made before the peak stage existed) gets them computed from its ``force/<estimator>`` channels,
poses, test states and truth by the node's own peak stage (:mod:`loadcomp.processing.peak_stage`).
Statistics (:func:`loadcomp.processing.peaks.summarize`): over counted compressions, mean deviation
of the peak from the reference in N, kgf and % of the reference (null in free air, where the
reference is 0 N), its expanded uncertainty U (k = 2) including the reference's own relative
uncertainty (``peaks.reference_u_rel``), pass/fail against ``peaks.tolerance_kgf`` (both from the
recording's pipeline unless given); the uncompensated (raw) peaks beside them; the compressions
excluded because their data was incomplete, with the reason; and what the study plotted from its
reference instruments when the recording has them (``study``:
:mod:`loadcomp.analysis.study_figures`, fig. 5.3 estimate vs accelerometer, fig. 6.2 robot vs
interferometer depth). ``--plot DIR`` writes PNG figures (matplotlib, Agg backend).

**Free-air reference** (:mod:`loadcomp.processing.free_air`): with one — the run's own
(``peaks.free_air_reference``, recorded with it) or one given — every stream's peaks are taken
less the reference's mean deviation for their step's programmed motion, the reference's U95
combined into theirs; a stream the reference lacks stays as measured (and says so), and a run
with a motion the reference lacks is refused (:class:`FreeAirMismatch`): it must be a free-air
run of the same program.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from loadcomp.processing.free_air import (
    RAW,
    FreeAirReference,
    Motions,
    less_reference,
    motion_at,
    motion_label,
    with_reference_u95,
)
from loadcomp.processing.peak_stage import LATE, UNTARED
from loadcomp.processing.peaks import KGF_N, PeakSummary, summarize
from loadcomp.proto import loadcomp_pb2 as pb
from loadcomp.recording.reading import node_inputs, recorded_motions, settings_from_metadata
from loadcomp.recording.stored import iter_recorded, read_metadata, topics_of
from loadcomp.runtime.config import PipelineConfig
from loadcomp.runtime.topics import FORCE, PEAK, TRUTH, leaf, relative

IntArray = NDArray[np.int64]
FloatArray = NDArray[np.float64]


@dataclass
class StreamReport:
    """One stream's summary (estimator or ``none`` = uncompensated)."""

    name: str
    causal: bool | None
    summary: PeakSummary
    free_air: bool
    corrected: bool = False  # less the free-air reference (a stream it lacks: as measured)


@dataclass(frozen=True)
class Excluded:
    """A compression left out of the statistics because its data was incomplete."""

    estimator: str
    cycle: int
    step: int
    cycle_in_step: int
    reason: str


@dataclass
class Report:
    source: str
    uncompensated: StreamReport
    estimators: dict[str, StreamReport]
    tolerance_kgf: float
    reference_u_rel: float = 0.0
    excluded: list[Excluded] = field(default_factory=list)
    study: dict[str, Any] | None = None  # the study's figures 5.3 and 6.2 (study_figures)
    free_air_reference: dict[str, Any] | None = None  # the reference's source and motions

    def to_dict(self) -> dict[str, Any]:
        """JSON-able; ``study`` only when it was computed."""

        def one(r: StreamReport) -> dict[str, Any]:
            d = r.summary.to_dict()
            d["causal"] = r.causal
            d["free_air"] = r.free_air
            if self.free_air_reference is not None:
                d["free_air_corrected"] = r.corrected
            return d

        return {"source": self.source, "tolerance_kgf": self.tolerance_kgf,
                "reference_u_rel": self.reference_u_rel,
                "uncompensated": one(self.uncompensated),
                "estimators": {k: one(v) for k, v in self.estimators.items()},
                "excluded": [asdict(e) for e in self.excluded],
                **({"study": self.study} if self.study is not None else {}),
                **({"free_air_reference": self.free_air_reference}
                   if self.free_air_reference is not None else {})}


class FreeAirMismatch(ValueError):
    """The free-air reference has no run of a motion the run has (not the same program)."""


def build_report(peaks: Mapping[str, Sequence[pb.Peak]], *, source: str = "",
                 tolerance_kgf: float = 0.4, reference_u_rel: float = 0.0,
                 free_air: FreeAirReference | None = None, motions: Motions = ()) -> Report:
    """Summaries of every estimator's counted peaks that have a reference, and of the raw;
    ``free_air``: less that reference (module docstring), the peaks' motions from ``motions``
    (the run's)."""
    reps: dict[str, StreamReport] = {}
    raw: StreamReport | None = None

    def summary(stream: str, values: list[float], refs: list[float], free: bool,
                use: list[pb.Peak]) -> PeakSummary:
        ref_u95 = 0.0
        if corrects(stream):
            assert free_air is not None
            values, ref_u95 = _less_free_air(free_air, motions, stream, use, values)
        s = summarize(values, refs, free_air=free, tolerance_kgf=tolerance_kgf,
                      reference_u_rel=reference_u_rel)
        return with_reference_u95(s, ref_u95, tolerance_kgf) if corrects(stream) else s

    def corrects(stream: str) -> bool:
        return free_air is not None and stream in free_air.streams

    for name, lst in peaks.items():
        use = [p for p in lst if p.counted and p.HasField("reference_force_n")]
        free = bool(use) and all(p.free_air for p in use)
        refs = [p.reference_force_n for p in use]
        s = summary(name, [p.peak_force_n for p in use], refs, free, use)
        causal = use[0].causal if use else (lst[0].causal if lst else None)
        reps[name] = StreamReport(name, causal, s, free, corrects(name))
        if raw is None or (raw.summary.n < len(use)):
            raw = StreamReport(RAW, None, summary(RAW, [p.raw_peak_force_n for p in use], refs,
                                                  free, use), free, corrects(RAW))
    if raw is None:
        raw = StreamReport(RAW, None, summarize([], [], free_air=False), False)
    excluded = [Excluded(name, p.cycle, p.step, p.cycle_in_step, p.incomplete_reason)
                for name, lst in peaks.items() for p in lst if p.incomplete and p.step >= 0]
    rep = Report(source, raw, reps, tolerance_kgf, reference_u_rel, excluded)
    if free_air is not None:
        rep.free_air_reference = free_air.describe()
    return rep


def _less_free_air(ref: FreeAirReference, motions: Motions, stream: str,
                   peaks: Sequence[pb.Peak], values: Sequence[float]) -> tuple[list[float], float]:
    """``values`` (N, one per peak) less ``stream``'s reference mean for each peak's motion, and
    the largest reference U95 they used (N); FreeAirMismatch when a motion has no reference."""
    out: list[float] = []
    u95 = 0.0
    missing: set[str] = set()
    for p, v in zip(peaks, values, strict=True):
        m = motion_at(motions, p.time_ns)
        e = None if m is None else ref.entry(stream, *m)
        if e is None:
            missing.add("no programmed motion" if m is None else motion_label(*m))
            continue
        out.append(less_reference(v, e[0]))
        u95 = max(u95, e[1])
    if missing:
        has = ", ".join(m.label for m in ref.motions) or "none"
        raise FreeAirMismatch(
            f"the free-air reference {ref.source} has no run of {', '.join(sorted(missing))} "
            f"(it has {has}): record a free-air run of the same program")
    return out, u95


# --------------------------------------------------------------------------- from files
def read_peaks(path: str | Path) -> dict[str, list[pb.Peak]]:
    """The recording's peak channels, decoded (empty if it has none)."""
    topics = [t for t in topics_of(path) if relative(t).startswith(PEAK + "/")]
    out: dict[str, list[pb.Peak]] = {leaf(t): [] for t in sorted(topics)}
    for r in iter_recorded(path, topics):
        out[leaf(r.topic)].append(pb.Peak.FromString(r.data))
    return out


def peaks_from_forces(path: str | Path) -> dict[str, list[pb.Peak]]:
    """Peaks computed from a recording's force channels by the node's peak stage: its poses (on
    the common timeline), test states, truth and each estimator's recorded forces."""
    from loadcomp.processing.peak_stage import PeakStage
    from loadcomp.processing.timeline import StreamTimeline

    st = settings_from_metadata(read_metadata(path))
    inp = node_inputs(path)
    topics = [t for t in topics_of(path) if relative(t).startswith(FORCE + "/")]
    forces: dict[str, list[pb.Force]] = {leaf(t): [] for t in topics}
    for r in iter_recorded(path, topics):
        forces[leaf(r.topic)].append(pb.Force.FromString(r.data))
    forces = {k: v for k, v in forces.items() if v}
    if not forces:
        return {}
    causal = {n: True for n in forces}
    stage = PeakStage(st.peaks, st.compliance, causal)
    for s in inp.states:
        stage.add_state(s)
    old = not any(m.time_ns for v in forces.values() for m in v)  # no common timeline then
    tau = inp.pose.recv_time_ns if old else StreamTimeline(st.egm_spec).map(
        inp.pose.seq, inp.pose.recv_time_ns)
    out: dict[str, list[pb.Peak]] = {n: [] for n in forces}
    for pk in stage.add_poses(tau, inp.pose.z_mm, inp.pose.flags):
        out[pk.estimator].append(pk)
    if inp.reference is not None:
        for pk in stage.add_reference(inp.reference.t_ns, inp.reference.force_n):
            out[pk.estimator].append(pk)
    for name, msgs in forces.items():
        t = np.array([(m.recv_time_ns if old else m.time_ns) for m in msgs], dtype=np.int64)
        o = np.argsort(t, kind="stable")
        cols = {"t": t[o], "f_mes": np.array([m.fz_mes_n for m in msgs])[o],
                "f_comp": np.array([m.fz_comp_n for m in msgs])[o],
                "src": np.array([m.source_time_ns for m in msgs], dtype=np.int64)[o],
                "recv": np.array([m.recv_time_ns for m in msgs], dtype=np.int64)[o],
                "flags": np.array([(LATE if m.late else 0) | (0 if m.tared else UNTARED)
                                   for m in msgs], dtype=np.int64)[o]}
        for pk in stage.add_forces(name, cols):
            out[pk.estimator].append(pk)
    return out


def report_file(path: str | Path, *, tolerance_kgf: float | None = None,
                reference_u_rel: float | None = None, study: bool = False,
                free_air: FreeAirReference | None = None, recorded_free_air: bool = True
                ) -> Report:
    """The report of a recording; tolerance and the reference's relative uncertainty from its
    pipeline (``peaks.tolerance_kgf``, ``peaks.reference_u_rel``) unless given. ``free_air``:
    less that reference; else, with ``recorded_free_air``, less the run's own (if it had one)."""
    meta = read_metadata(path)
    if free_air is None and recorded_free_air:
        free_air = settings_from_metadata(meta).free_air_reference
    cfg = None
    if "pipeline" in meta and "config_json" in meta["pipeline"]:
        cfg = PipelineConfig.model_validate_json(meta["pipeline"]["config_json"])
    tol = tolerance_kgf if tolerance_kgf is not None else (
        cfg.peaks.tolerance_kgf if cfg is not None else 0.4)
    u_rel = reference_u_rel if reference_u_rel is not None else (
        cfg.peaks.reference_u_rel if cfg is not None else 0.0)
    peaks = read_peaks(path)
    if not any(peaks.values()):
        peaks = peaks_from_forces(path)
    rep = build_report(peaks, source=str(path), tolerance_kgf=tol, reference_u_rel=u_rel,
                       free_air=free_air,
                       motions=recorded_motions(path) if free_air is not None else ())
    if study:  # the study's figures (``--study``; the run catalog keeps the peak report only)
        from loadcomp.analysis.study_figures import study_figures

        rep.study = study_figures(path).to_dict()
    return rep


# --------------------------------------------------------------------------- printing
def _fmt(v: float | None, spec: str) -> str:
    return "—" if v is None else format(v, spec)


def print_report(rep: Report, console: Any = None) -> None:
    from rich.console import Console
    from rich.table import Table

    con = console or Console()
    fr = rep.free_air_reference
    t = Table(title=f"Peak force deviation from the reference — {rep.source}"
                    + ("" if fr is None else f", less the free-air run {fr['source']}"),
              caption=f"counted compressions; U: expanded uncertainty of the mean (k = 2); "
                      f"pass: |mean| ≤ {rep.tolerance_kgf:g} kgf")
    for col in ("stream", "causal", "n", "mean dev N", "mean dev kgf", "mean dev %",
                "U95 kgf", "max |dev| kgf", "pass"):
        t.add_column(col, justify="right" if col not in ("stream",) else "left")
    rows = [rep.uncompensated] + list(rep.estimators.values())
    for r in rows:
        s = r.summary
        ok = "—" if s.passed is None else ("[green]pass[/green]" if s.passed else
                                           "[red]FAIL[/red]")
        name = "uncompensated" if r.name == RAW else r.name
        if fr is not None and not r.corrected:
            name += " (as measured: not in the reference)"
        t.add_row(name,
                  "" if r.causal is None else ("yes" if r.causal else "no"), str(s.n),
                  _fmt(s.mean_dev_n, "+.3f"), _fmt(s.mean_dev_kgf, "+.4f"),
                  _fmt(s.mean_dev_pct, "+.3f"), _fmt(s.u95_kgf, ".4f"),
                  _fmt(s.max_abs_dev_kgf, ".4f"), ok)
    con.print(t)
    if fr is not None:
        for m in fr["motions"]:
            means = ", ".join(f"{'uncompensated' if k == RAW else k} {v / KGF_N:+.3f}"
                              for k, v in m["mean_dev_n"].items())
            con.print(f"free-air reference, {motion_label(m['depth_mm'], m['rate_cpm'])} "
                      f"({m['peaks']} peaks), mean deviation kgf: {means}")
    by_cycle: dict[tuple[int, int, int], dict[str, str]] = {}
    for e in rep.excluded:
        by_cycle.setdefault((e.cycle, e.step, e.cycle_in_step), {})[e.estimator] = e.reason
    if by_cycle:
        con.print(f"excluded compressions ({len(by_cycle)}: incomplete data, never counted):")
        for (cycle, step, k), reasons in sorted(by_cycle.items()):
            why = "; ".join(sorted(set(reasons.values())))
            con.print(f"  compression {cycle} (step {step}, #{k} in step): {why}")
    sd = rep.study or {}
    if sd.get("accel_dev_mm_s2"):
        dev = ", ".join(f"{k} {v / 1000:.3f}" for k, v in sd["accel_dev_mm_s2"].items())
        con.print(f"estimate vs accelerometer at its peaks (fig. 5.3), mean |Δa| m/s²: {dev}")
    if sd.get("depth_mean_dev_mm") is not None:
        u = sd.get("depth_u95_mm")
        con.print(f"robot − interferometer depth at the bottoms (fig. 6.2): "
                  f"{sd['depth_mean_dev_mm']:+.3f} mm"
                  + (f" (U95 {u:.3f} mm)" if u is not None else "")
                  + f" over {len(sd['depth_dev_mm'])} compressions")


def report_json(rep: Report) -> str:
    return json.dumps(rep.to_dict(), indent=2)


# --------------------------------------------------------------------------- plots
def plot_report(path: str | Path, rep: Report, out_dir: str | Path,
                peaks: dict[str, list[pb.Peak]] | None = None) -> list[Path]:
    """Force vs time over three counted compressions (raw, compensated, reference) and the
    deviation of every counted compression per estimator; returns the PNG paths."""
    from loadcomp.analysis.figures import png

    out = Path(out_dir)
    peaks = peaks if peaks is not None else (read_peaks(path) or peaks_from_forces(path))
    files: list[Path] = []
    # deviation per compression
    first = next((v for v in peaks.values() if v), [])
    cnt = [p for p in first if p.counted and p.HasField("reference_force_n")]
    f1 = out / "deviation.png"
    with png(f1, figsize=(9, 4.5)) as (_fig, ax):
        if cnt:
            ax.plot([p.cycle for p in cnt],
                    [(p.raw_peak_force_n - p.reference_force_n) / KGF_N for p in cnt], "k.--",
                    label="uncompensated")
        for name, lst in peaks.items():
            c = [p for p in lst if p.counted and p.HasField("reference_force_n")]
            if c:
                ax.plot([p.cycle for p in c],
                        [(p.peak_force_n - p.reference_force_n) / KGF_N for p in c], ".-",
                        label=name)
        tol = rep.tolerance_kgf
        ax.axhspan(-tol, tol, color="green", alpha=0.1, label=f"±{tol:g} kgf")
        ax.set_xlabel("compression")
        ax.set_ylabel("peak deviation from reference, kgf")
        ax.set_title(f"Peak deviation per compression — {Path(path).name}")
        ax.legend(fontsize=8, ncol=2)
        ax.grid(alpha=0.3)
    files.append(f1)
    # force vs time around three counted compressions
    if cnt:
        t_mid = [p.time_ns for p in cnt[:3]]
        half = 0.45e9
        lo, hi = min(t_mid) - half, max(t_mid) + half
        ftopics = [tp for tp in topics_of(path) if relative(tp).startswith(FORCE + "/")]
        series: dict[str, list[pb.Force]] = {leaf(tp): [] for tp in sorted(ftopics)}
        truth: list[pb.Truth] = []
        for r in iter_recorded(path, [*ftopics, *(tp for tp in topics_of(path)
                                                  if relative(tp) == TRUTH)]):
            if relative(r.topic) == TRUTH:
                truth.append(pb.Truth.FromString(r.data))
            else:
                series[leaf(r.topic)].append(pb.Force.FromString(r.data))
        f2 = out / "force_vs_time.png"
        with png(f2, figsize=(9, 4.5)) as (_fig, ax):
            drew_raw = False
            for name, msgs in series.items():
                t = np.array([m.time_ns or m.recv_time_ns for m in msgs], dtype=np.int64)
                sel = (t >= lo) & (t <= hi)
                x = (t[sel] - lo) / 1e9
                if not drew_raw:
                    ax.plot(x, np.array([m.fz_mes_n for m in msgs])[sel], color="0.5", lw=1,
                            label="raw (tared)")
                    drew_raw = True
                ax.plot(x, np.array([m.fz_comp_n for m in msgs])[sel], lw=1,
                        label=f"compensated: {name}")
            if truth:
                tt = np.array([m.recv_time_ns for m in truth], dtype=np.int64)
                sel = (tt >= lo) & (tt <= hi)
                ax.plot((tt[sel] - lo) / 1e9, np.array([m.contact_force_n for m in truth])[sel],
                        "k--", lw=1, label="reference (true contact force)")
            ax.set_xlabel("time, s")
            ax.set_ylabel("force, N (compression positive)")
            ax.set_title("Three counted compressions")
            ax.legend(fontsize=8)
            ax.grid(alpha=0.3)
        files.append(f2)
    from loadcomp.analysis.study_figures import StudyFigures, plot_study, study_figures

    sd = rep.study
    fig_s = (study_figures(path) if sd is None else
             StudyFigures(sd["accel_dev_mm_s2"], sd["accel_excess_mm_s2"], sd["depth_robot_mm"],
                          sd["depth_dev_mm"]))
    files += plot_study(fig_s, out, Path(path).name)
    return files


__all__ = ["Excluded", "Report", "StreamReport", "build_report", "peaks_from_forces",
           "plot_report", "print_report", "read_peaks", "report_file", "report_json"]

