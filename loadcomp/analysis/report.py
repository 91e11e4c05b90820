"""``loadcomp report FILE.mcap``: the per-estimator peak-deviation table of a recording.

Peaks come from the recording's ``peak/<estimator>`` channels; a recording without them (e.g.
made before the peak stage existed) gets them computed from its ``force/<estimator>`` channels,
poses, test states and truth with the node's own peak code (:mod:`loadcomp.processing.peaks`).
Statistics (:func:`loadcomp.processing.peaks.summarize`): over counted compressions, mean deviation
of the
peak from the reference in N, kgf and % of the reference (null in free air, where the reference
is 0 N), its expanded uncertainty U (k = 2), pass/fail against ±0.4 kgf; the uncompensated
(raw) peaks beside them. ``--plot DIR`` writes PNG figures (matplotlib, Agg backend).
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from loadcomp.processing.peaks import KGF_N, PeakSummary, summarize
from loadcomp.proto import loadcomp_pb2 as pb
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


@dataclass
class Report:
    source: str
    uncompensated: StreamReport
    estimators: dict[str, StreamReport]
    tolerance_kgf: float

    def to_dict(self) -> dict[str, Any]:
        def one(r: StreamReport) -> dict[str, Any]:
            d = r.summary.to_dict()
            d["causal"] = r.causal
            d["free_air"] = r.free_air
            return d

        return {"source": self.source, "tolerance_kgf": self.tolerance_kgf,
                "uncompensated": one(self.uncompensated),
                "estimators": {k: one(v) for k, v in self.estimators.items()}}


def build_report(peaks: Mapping[str, Sequence[pb.Peak]], *, source: str = "",
                 tolerance_kgf: float = 0.4, reference_u_rel: float = 0.0) -> Report:
    """Summaries of every estimator's counted peaks that have a reference, and of the raw."""
    reps: dict[str, StreamReport] = {}
    raw: StreamReport | None = None
    for name, lst in peaks.items():
        use = [p for p in lst if p.counted and p.HasField("reference_force_n")]
        free = bool(use) and all(p.free_air for p in use)
        refs = [p.reference_force_n for p in use]
        s = summarize([p.peak_force_n for p in use], refs, free_air=free,
                      tolerance_kgf=tolerance_kgf, reference_u_rel=reference_u_rel)
        causal = use[0].causal if use else (lst[0].causal if lst else None)
        reps[name] = StreamReport(name, causal, s, free)
        if raw is None or (raw.summary.n < len(use)):
            raw = StreamReport("none", None, summarize(
                [p.raw_peak_force_n for p in use], refs, free_air=free,
                tolerance_kgf=tolerance_kgf, reference_u_rel=reference_u_rel), free)
    if raw is None:
        raw = StreamReport("none", None, summarize([], [], free_air=False), False)
    return Report(source, raw, reps, tolerance_kgf)


# --------------------------------------------------------------------------- from files
def read_peaks(path: str | Path) -> dict[str, list[pb.Peak]]:
    """The recording's peak channels, decoded (empty if it has none)."""
    from mcap.reader import make_reader

    from loadcomp.recording.replay import decode_channel, read_columns

    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    if summary is not None:
        topics = [c.topic for c in summary.channels.values()
                  if relative(c.topic).startswith(PEAK + "/")]
        if not topics:
            return {}
        chans = read_columns(path, topics)
    else:
        chans = {t: c for t, c in read_columns(path).items()
                 if relative(t).startswith(PEAK + "/")}
    return {leaf(t): decode_channel(c) for t, c in sorted(chans.items())}  # type: ignore[misc]


def peaks_from_forces(path: str | Path) -> dict[str, list[pb.Peak]]:
    """Peaks computed from a recording's force channels (module docstring)."""
    from loadcomp.analysis import simulate as offline
    from loadcomp.processing.node import (
        ForceColumns,
        _batch_peaks,
    )
    from loadcomp.processing.timeline import timeline_batch
    from loadcomp.recording.replay import ColumnCodec, read_columns, read_metadata

    chans = read_columns(path)
    st = offline.settings_from_metadata(read_metadata(path))
    inp = offline.input_streams(chans)
    forces: dict[str, ForceColumns] = {}
    codec = ColumnCodec(pb.Force.DESCRIPTOR)
    tau = timeline_batch(st.egm_spec, inp.pose.seq, inp.pose.recv_time_ns)
    wr = inp.wrench
    for topic, ch in chans.items():
        rel = relative(topic)
        if not rel.startswith(FORCE + "/"):
            continue
        c = codec.decode(ch.buf, ch.starts, ch.ends,
                         ["seq", "recv_time_ns", "time_ns", "fz_mes_n", "fz_comp_n", "a_mm_s2",
                          "m_tool_kg", "tared", "fz_cal_n"])
        o = np.argsort(c["recv_time_ns"], kind="stable")
        c = {k: v[o] for k, v in c.items()}
        t = c["time_ns"]
        if not np.any(t):  # an older recording: no common timeline in the messages
            t = c["recv_time_ns"]
            tau = inp.pose.recv_time_ns
        idx = np.searchsorted(wr.recv_time_ns, c["recv_time_ns"])
        idx = np.minimum(idx, max(len(wr) - 1, 0))
        forces[leaf(topic)] = ForceColumns(idx.astype(np.int64), t, c["fz_cal_n"], c["fz_mes_n"],
                                           c["fz_comp_n"], c["a_mm_s2"], c["m_tool_kg"],
                                           c["tared"])
    if not forces:
        return {}
    from loadcomp.processing.estimation import EstimatorConfig

    names = list(forces)
    known = {e.label: e for e in st.estimators}
    st = st.with_estimators([known.get(n, EstimatorConfig(n, n if n in _registry() else "diff"))
                             for n in names])
    return _batch_peaks(inp, st, st.bank(live=False), tau, forces, wr)


def _registry() -> set[str]:
    from loadcomp.processing.estimators import ESTIMATORS

    return set(ESTIMATORS)


def report_file(path: str | Path, *, tolerance_kgf: float = 0.4, reference_u_rel: float = 0.0
                ) -> Report:
    peaks = read_peaks(path)
    if not any(peaks.values()):
        peaks = peaks_from_forces(path)
    return build_report(peaks, source=str(path), tolerance_kgf=tolerance_kgf,
                        reference_u_rel=reference_u_rel)


# --------------------------------------------------------------------------- printing
def _fmt(v: float | None, spec: str) -> str:
    return "—" if v is None else format(v, spec)


def print_report(rep: Report, console: Any = None) -> None:
    from rich.console import Console
    from rich.table import Table

    con = console or Console()
    t = Table(title=f"Peak force deviation from the reference — {rep.source}",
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
        t.add_row("uncompensated" if r.name == "none" else r.name,
                  "" if r.causal is None else ("yes" if r.causal else "no"), str(s.n),
                  _fmt(s.mean_dev_n, "+.3f"), _fmt(s.mean_dev_kgf, "+.4f"),
                  _fmt(s.mean_dev_pct, "+.3f"), _fmt(s.u95_kgf, ".4f"),
                  _fmt(s.max_abs_dev_kgf, ".4f"), ok)
    con.print(t)


def report_json(rep: Report) -> str:
    return json.dumps(rep.to_dict(), indent=2)


# --------------------------------------------------------------------------- plots
def plot_report(path: str | Path, rep: Report, out_dir: str | Path,
                peaks: dict[str, list[pb.Peak]] | None = None) -> list[Path]:
    """Force vs time over three counted compressions (raw, compensated, reference) and the
    deviation of every counted compression per estimator; returns the PNG paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from loadcomp.recording.replay import ColumnCodec, read_columns

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    peaks = peaks if peaks is not None else (read_peaks(path) or peaks_from_forces(path))
    files: list[Path] = []
    # deviation per compression
    fig, ax = plt.subplots(figsize=(9, 4.5))
    first = next((v for v in peaks.values() if v), [])
    cnt = [p for p in first if p.counted and p.HasField("reference_force_n")]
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
    f1 = out / "deviation.png"
    fig.tight_layout()
    fig.savefig(f1, dpi=110)
    plt.close(fig)
    files.append(f1)
    # force vs time around three counted compressions
    if cnt:
        t_mid = [p.time_ns for p in cnt[:3]]
        half = 0.45e9
        lo, hi = min(t_mid) - half, max(t_mid) + half
        topics = None
        chans = read_columns(path, topics)
        fig, ax = plt.subplots(figsize=(9, 4.5))
        fc = ColumnCodec(pb.Force.DESCRIPTOR)
        drew_raw = False
        for topic, ch in sorted(chans.items()):
            if not relative(topic).startswith(FORCE + "/"):
                continue
            d = fc.decode(ch.buf, ch.starts, ch.ends,
                          ["time_ns", "recv_time_ns", "fz_mes_n", "fz_comp_n"])
            t = d["time_ns"] if np.any(d["time_ns"]) else d["recv_time_ns"]
            sel = (t >= lo) & (t <= hi)
            x = (t[sel] - lo) / 1e9
            if not drew_raw:
                ax.plot(x, d["fz_mes_n"][sel], color="0.5", lw=1, label="raw (tared)")
                drew_raw = True
            ax.plot(x, d["fz_comp_n"][sel], lw=1, label=f"compensated: {leaf(topic)}")
        tr = next((c for t, c in chans.items() if relative(t) == TRUTH), None)
        if tr is not None:
            d = tr.decode(pb.Truth.DESCRIPTOR, ["recv_time_ns", "contact_force_n"])
            sel = (d["recv_time_ns"] >= lo) & (d["recv_time_ns"] <= hi)
            ax.plot((d["recv_time_ns"][sel] - lo) / 1e9, d["contact_force_n"][sel], "k--",
                    lw=1, label="reference (true contact force)")
        ax.set_xlabel("time, s")
        ax.set_ylabel("force, N (compression positive)")
        ax.set_title("Three counted compressions")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
        f2 = out / "force_vs_time.png"
        fig.tight_layout()
        fig.savefig(f2, dpi=110)
        plt.close(fig)
        files.append(f2)
    return files


__all__ = ["Report", "StreamReport", "build_report", "peaks_from_forces", "plot_report",
           "print_report", "read_peaks", "report_file", "report_json"]

