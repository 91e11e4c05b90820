"""What the study plotted besides the peak table, from the lab's reference instruments:

- **fig. 5.3, estimate vs accelerometer**: at the tool accelerometer's peaks (its largest and
  smallest reading of each counted compression) the mean |a_est − a_acc| per estimator, mm/s²;
  the accelerometer's reading as the study took it: ``(a_z/g₀ − 1)·g``, g₀ its mean over its
  first 100 readings at rest (:func:`accel_measures`, also the thesis replication's);
- **fig. 6.2, robot vs interferometer**: per counted compression the depth the robot reports
  (EGM: the contact zero point minus the bottom) minus the interferometer's at the bottom
  (zeroed at the contact zero point with the preload on; :func:`robot_vs_interferometer`,
  bottoms by :func:`loadcomp.analysis.reference.bottom_depths`), mm.

:func:`study_figures` computes both from a recording (``ref/accel``, ``ref/depth`` — recorded or
imported, ``loadcomp import-ref`` —, the poses and the estimates); each part is None when its
instrument is not in the file. Times integer ns (the accelerometer and the interferometer on
their receive times, as the study aligned them), accelerations mm/s² up positive, depths mm.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from loadcomp.analysis.reference import bottom_depths, zero_offset
from loadcomp.processing.peaks import KGF_N, Cycle, detect_cycles
from loadcomp.proto import loadcomp_pb2 as pb
from loadcomp.recording.reading import node_inputs, settings_from_metadata
from loadcomp.recording.stored import iter_recorded, read_metadata, topics_of
from loadcomp.runtime.topics import ESTIMATE, PEAK, REF_DEPTH, leaf, relative

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
Estimates = Mapping[str, tuple[IntArray, FloatArray]]  # name → (time ns, a mm/s²)


def accel_measures(t_a: IntArray, az_g: FloatArray, win: Sequence[tuple[int, int]],
                   depth_mm: float, rate_cpm: float, estimates: Estimates
                   ) -> tuple[tuple[float, float], dict[str, float]]:
    """Accelerometer peaks vs the generated profile (mean excess up and down, mm/s²) and each
    estimate's mean |deviation| from the accelerometer at its peaks (fig. 5.3), mm/s²."""
    o = np.argsort(t_a, kind="stable")
    t_a, az = t_a[o], az_g[o]
    rest = az[t_a < (win[0][0] if win else t_a[-1])][:100]
    g0 = float(np.mean(rest)) if len(rest) else 1.0
    acc = (az / g0 - 1.0) * KGF_N * 1000.0  # mm/s², up positive, gravity removed
    gen = 4.0 * math.pi**2 * (rate_cpm / 60.0) ** 2 * depth_mm
    ups, downs, at_up, at_dn = [], [], [], []
    for lo, hi in win:
        a0, a1 = np.searchsorted(t_a, [lo, hi])
        if a1 - a0 < 3:
            continue
        seg = acc[a0:a1]
        ups.append(float(seg.max()))
        downs.append(float(seg.min()))
        at_up.append(a0 + int(np.argmax(seg)))
        at_dn.append(a0 + int(np.argmin(seg)))
    excess = (float(np.mean(ups)) - gen, -float(np.mean(downs)) - 9.0 / 16.0 * gen) \
        if ups else (math.nan, math.nan)
    dev = {}
    idx = np.array(at_up + at_dn, dtype=np.int64)
    for name, (t_e, a_e) in estimates.items():
        if not len(idx):
            dev[name] = math.nan
            continue
        est = np.interp(t_a[idx].astype(np.float64), t_e.astype(np.float64), a_e)
        dev[name] = float(np.mean(np.abs(est - acc[idx])))
    return excess, dev


def robot_vs_interferometer(cycles: Sequence[Cycle], t_d: IntArray, depth_mm: FloatArray
                            ) -> tuple[FloatArray, FloatArray]:
    """Per compression: the robot's depth (contact zero point − bottom, EGM) and the robot's
    minus the interferometer's at the bottom (fig. 6.2), mm."""
    win = [(c.t_top0, c.t_top1) for c in cycles]
    bottoms = bottom_depths(t_d, depth_mm, win)
    enc = np.array([c.z_ref - c.z_bottom for c in cycles], dtype=np.float64)
    return enc, enc - bottoms


def zero_at_contact(t_p: IntArray, z_p: FloatArray, first: Cycle, t_d: IntArray,
                    disp_mm: FloatArray) -> tuple[float, float]:
    """The interferometer's zero: its mean over the last 0.2 s at rest at the contact zero point
    before the first compression (mm, and its standard uncertainty)."""
    at_zero = np.flatnonzero((t_p >= first.t_top0) & (t_p <= first.t_bottom)
                             & (np.abs(z_p - first.z_ref) < 0.02))
    end = int(t_p[at_zero[-1]]) if len(at_zero) else int(first.t_top0)
    return zero_offset(t_d, disp_mm, end - 200_000_000, end)


@dataclass
class StudyFigures:
    """The two figures' numbers (module docstring); a part is None without its instrument."""

    accel_dev_mm_s2: dict[str, float] | None
    accel_excess_mm_s2: tuple[float, float] | None
    depth_robot_mm: list[float] | None
    depth_dev_mm: list[float] | None

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        dev = self.depth_dev_mm
        d["depth_mean_dev_mm"] = (float(np.nanmean(dev)) if dev else None)
        d["depth_u95_mm"] = (float(2 * np.nanstd(dev, ddof=1) / math.sqrt(len(dev)))
                             if dev and len(dev) > 1 else None)
        return d


def study_figures(path: str | Path) -> StudyFigures:
    """Both figures' numbers from a recording (module docstring)."""
    st = settings_from_metadata(read_metadata(path))
    inp = node_inputs(path)
    from loadcomp.processing.timeline import StreamTimeline

    t_p = StreamTimeline(st.egm_spec).map(inp.pose.seq, inp.pose.recv_time_ns)
    z_p = inp.pose.z_mm
    cycles = detect_cycles(t_p, z_p, st.peaks.hysteresis_mm, st.peaks.close_after_ns)
    topics = topics_of(path)
    est_t = [t for t in topics if relative(t).startswith(ESTIMATE + "/")]
    pk_t = [t for t in topics if relative(t).startswith(PEAK + "/")]
    ref_t = [t for t in topics if relative(t) == REF_DEPTH]
    ests: dict[str, tuple[list[int], list[float]]] = {}
    counted: list[int] = []  # the first estimator's counted compressions
    first_pk = leaf(pk_t[0]) if pk_t else None
    disp: list[tuple[int, float]] = []
    for r in iter_recorded(path, [*est_t, *pk_t, *ref_t]):
        rel = relative(r.topic)
        if rel.startswith(ESTIMATE + "/"):
            m = pb.Estimate.FromString(r.data)
            e = ests.setdefault(leaf(r.topic), ([], []))
            e[0].append(m.time_ns)
            e[1].append(m.a_mm_s2)
        elif rel.startswith(PEAK + "/"):
            if leaf(r.topic) == first_pk:
                p = pb.Peak.FromString(r.data)
                if p.counted:
                    counted.append(p.time_ns)
        else:
            m2 = pb.RefDepth.FromString(r.data)
            disp.append((m2.recv_time_ns, m2.displacement_mm))
    use = [c for c in cycles if any(c.t_top0 <= t <= c.t_top1 for t in counted)] or cycles
    win = [(c.t_top0, c.t_top1) for c in use]
    acc_dev = acc_exc = None
    if inp.accel is not None and len(inp.accel) and use:
        step = next((s for s in inp.states if s.running and s.rate_cpm > 0), None)
        rate = step.rate_cpm if step is not None else math.nan
        depth = step.depth_mm if step is not None else math.nan
        arrays = {k: (np.array(v[0], dtype=np.int64), np.array(v[1])) for k, v in ests.items()}
        acc_exc, acc_dev = accel_measures(inp.accel.recv_time_ns, inp.accel.g_xyz[:, 2], win,
                                          depth, rate, arrays)
    robot = dev = None
    if disp and use:
        d = np.array(sorted(disp))
        t_d, x_d = d[:, 0].astype(np.int64), d[:, 1]
        zero, _ = zero_at_contact(t_p, z_p, cycles[0], t_d, x_d)
        enc, diff = robot_vs_interferometer(use, t_d, x_d - zero)
        robot, dev = enc.tolist(), diff.tolist()
    return StudyFigures(acc_dev, acc_exc, robot, dev)


def plot_study(fig: StudyFigures, out_dir: str | Path, title: str = "") -> list[Path]:
    """fig. 5.3 (bars: mean |a_est − a_acc| per estimator) and fig. 6.2 (per compression:
    robot − interferometer depth); PNGs for the parts present."""
    from loadcomp.analysis.figures import png

    out = Path(out_dir)
    files = []
    if fig.accel_dev_mm_s2:
        names = list(fig.accel_dev_mm_s2)
        p = out / "fig5_3_accel_deviation.png"
        with png(p, figsize=(8, 4.5)) as (_f, ax):
            ax.bar(names, [fig.accel_dev_mm_s2[n] / 1000.0 for n in names])
            ax.set_ylabel("mean |a_est − a_accelerometer| at its peaks, m/s²")
            ax.set_title(f"Estimate vs accelerometer (study fig. 5.3) {title}")
            ax.grid(alpha=0.3, axis="y")
        files.append(p)
    if fig.depth_dev_mm:
        p = out / "fig6_2_depth_deviation.png"
        with png(p, figsize=(8, 4.5)) as (_f, ax):
            ax.plot(range(1, len(fig.depth_dev_mm) + 1), fig.depth_dev_mm, "o-")
            ax.axhline(0, color="k", lw=0.5)
            ax.set_xlabel("compression")
            ax.set_ylabel("robot − interferometer depth at the bottom, mm")
            ax.set_title(f"Robot vs interferometer (study fig. 6.2) {title}")
            ax.grid(alpha=0.3)
        files.append(p)
    return files


__all__ = ["StudyFigures", "accel_measures", "plot_study", "robot_vs_interferometer",
           "study_figures", "zero_at_contact"]
