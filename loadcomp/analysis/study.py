"""The acceleration-estimation simulation study (``loadcomp study``), and its signal generators.

Signal (one compression = one period 1/f, f = rate/60; starts with ``idle_s`` at rest)::

    x(t) = −(d/4)·(1 − cos 2πf·t)²                                      [mm]
    a(t) = 2·d·π²·f²·(−cos 2πf·t + cos² 2πf·t − sin² 2πf·t)             [mm/s²]

(t counted from the motion start; x = a = 0 before it). The acceleration peaks positive at each
compression bottom (t = (i + ½)/f) with a = 4·d·π²·f². White Gaussian noise is added at
SNR = 10·log10(mean(x²)/σ²) dB. Every estimator sees the same noisy samples of a case.

Metrics, both in mm/s², from the motion start on (the idle part covers every warm-up):

- ``rmse_mm_s2``: RMSE of â(k) against a(t_k) at the same index, as the published study did;
- ``rmse_matched_mm_s2``: RMSE of â(k) against a(t_k − delay·Ts), delay = the estimator's
  documented ``delay_samples`` (what the delay-matching compensator sees);
- ``peak_dev_mm_s2``: mean over the compressions of (max of â within ±¼ period of the analytical
  peak) − (analytical peak); ``peak_dev_ci95_mm_s2`` its 95 % confidence half-width
  t(0.975, n−1)·s/√n; ``peak_absdev_mm_s2`` the mean of |deviation|. The metric compares
  samples with the analytical peak: at 120 cpm every bottom falls half-way between two samples
  (at 80 cpm a quarter), so even the exact acceleration, sampled, scores a''·(Ts/2)²/2 with
  a'' = −5ω²·a_peak/2: −6.2 (50 mm) / −10.0 mm/s² (80 mm) at 120 cpm, a floor of the metric.

Pure functions :func:`compression_signal`, :func:`compression_acceleration`, :func:`noise_sigma`
and :func:`add_noise` are reusable elsewhere (simulators, tests).
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import stats

from loadcomp.processing.estimators import ESTIMATORS, estimator_names, make_estimator
from loadcomp.processing.estimators.base import Estimator

FloatArray = NDArray[np.float64]

DEFAULT_DEPTHS_MM: tuple[float, ...] = (50.0, 80.0)
DEFAULT_RATES_CPM: tuple[float, ...] = (80.0, 100.0, 120.0)
DEFAULT_SNRS_DB: tuple[float, ...] = (100.0, 80.0, 60.0)
DEFAULT_N_COMPRESSIONS = 30
DEFAULT_IDLE_S = 0.5
DEFAULT_TS_S = 0.004
DEFAULT_SEED = 20240611
#: Half-width of the window searched for each estimated peak, as a fraction of the period.
PEAK_WINDOW_PERIODS = 0.25


# --------------------------------------------------------------------------- signal generation
def compression_acceleration(
    t_s: FloatArray,
    depth_mm: float,
    rate_cpm: float,
    idle_s: float = DEFAULT_IDLE_S,
    n_compressions: int | None = None,
) -> FloatArray:
    """Analytical acceleration a(t) (mm/s²) of the compression motion at arbitrary times ``t_s``.

    a = 2dπ²f²·(−cos θ + cos² θ − sin² θ), θ = 2πf·(t − idle_s); 0 before the motion start and,
    if ``n_compressions`` is given, after its end.
    """
    t = np.asarray(t_s, dtype=float)
    f = rate_cpm / 60.0
    th = 2.0 * np.pi * f * (t - idle_s)
    c = np.cos(th)
    s = np.sin(th)
    a = 2.0 * depth_mm * np.pi**2 * f**2 * (-c + c * c - s * s)
    inside = t >= idle_s
    if n_compressions is not None:
        inside &= t <= idle_s + n_compressions / f
    return np.where(inside, a, 0.0)


def compression_signal(
    depth_mm: float,
    rate_cpm: float,
    n_compressions: int = DEFAULT_N_COMPRESSIONS,
    ts_s: float = DEFAULT_TS_S,
    idle_s: float = DEFAULT_IDLE_S,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Sampled compression motion: (t_s, x_mm, a_mm_s2), ``idle_s`` at rest then the compressions.

    x(t) = −(d/4)(1 − cos 2πf(t − idle))², f = rate/60; the samples run from t = 0 to the end
    of the last compression (inclusive, where it falls on the grid).
    """
    if depth_mm <= 0 or rate_cpm <= 0 or n_compressions < 1 or ts_s <= 0 or idle_s < 0:
        raise ValueError("depth, rate, ts must be > 0, n_compressions >= 1, idle_s >= 0")
    f = rate_cpm / 60.0
    t_end = idle_s + n_compressions / f
    n = int(math.floor(t_end / ts_s + 1e-9)) + 1
    t = np.asarray(np.arange(n) * ts_s, dtype=float)
    th = 2.0 * np.pi * f * (t - idle_s)
    x = np.asarray(np.where(t >= idle_s, -(depth_mm / 4.0) * (1.0 - np.cos(th)) ** 2, 0.0))
    a = compression_acceleration(t, depth_mm, rate_cpm, idle_s, n_compressions)
    return t, x, a


def noise_sigma(x_mm: FloatArray, snr_db: float) -> float:
    """σ (mm) of white noise giving SNR = 10·log10(mean(x²)/σ²) dB on the signal ``x_mm``."""
    power = float(np.mean(np.square(np.asarray(x_mm, dtype=float))))
    return math.sqrt(power / 10.0 ** (snr_db / 10.0))


def add_noise(x_mm: FloatArray, snr_db: float, rng: np.random.Generator) -> FloatArray:
    """x + white Gaussian noise at ``snr_db`` (σ from :func:`noise_sigma`), drawn from ``rng``."""
    x = np.asarray(x_mm, dtype=float)
    return x + rng.normal(0.0, noise_sigma(x, snr_db), size=x.shape)


def case_rng(seed: int, depth_mm: float, rate_cpm: float, snr_db: float) -> np.random.Generator:
    """Generator for one case, so a case's noise does not depend on which other cases are run."""
    key = [int(seed), round(depth_mm * 1000), round(rate_cpm * 1000), round(snr_db * 1000) + 10**7]
    return np.random.default_rng(key)


# --------------------------------------------------------------------------- metrics
@dataclass(frozen=True)
class Metrics:
    rmse_mm_s2: float
    rmse_matched_mm_s2: float
    peak_dev_mm_s2: float
    peak_dev_ci95_mm_s2: float
    peak_absdev_mm_s2: float
    n_peaks: int


def peak_deviations(
    t_s: FloatArray,
    a_est: FloatArray,
    depth_mm: float,
    rate_cpm: float,
    n_compressions: int,
    idle_s: float,
) -> FloatArray:
    """Per compression: max of ``a_est`` within ±¼ period of the bottom − the analytical peak."""
    f = rate_cpm / 60.0
    a_peak = 4.0 * depth_mm * np.pi**2 * f**2
    half = PEAK_WINDOW_PERIODS / f
    devs = []
    for i in range(n_compressions):
        tp = idle_s + (i + 0.5) / f
        sel = (t_s >= tp - half) & (t_s <= tp + half)
        if np.any(sel):
            devs.append(float(np.max(a_est[sel])) - a_peak)
    return np.array(devs)


def ci95_halfwidth(values: FloatArray) -> float:
    """t-distribution 95 % half-width of the mean: t(0.975, n−1)·s/√n (nan for n < 2)."""
    n = len(values)
    if n < 2:
        return float("nan")
    s = float(np.std(values, ddof=1))
    return float(stats.t.ppf(0.975, n - 1) * s / math.sqrt(n))


def evaluate(
    t_s: FloatArray,
    a_est: FloatArray,
    a_true: FloatArray,
    delay_samples: float,
    depth_mm: float,
    rate_cpm: float,
    n_compressions: int,
    idle_s: float,
    ts_s: float,
) -> Metrics:
    """Metrics of one estimate ``a_est`` (see the module docstring)."""
    sel = t_s >= idle_s
    err = a_est[sel] - a_true[sel]
    shifted = compression_acceleration(
        t_s[sel] - delay_samples * ts_s, depth_mm, rate_cpm, idle_s, n_compressions
    )
    err_m = a_est[sel] - shifted
    devs = peak_deviations(t_s, a_est, depth_mm, rate_cpm, n_compressions, idle_s)
    return Metrics(
        rmse_mm_s2=float(np.sqrt(np.mean(err**2))),
        rmse_matched_mm_s2=float(np.sqrt(np.mean(err_m**2))),
        peak_dev_mm_s2=float(np.mean(devs)) if len(devs) else float("nan"),
        peak_dev_ci95_mm_s2=ci95_halfwidth(devs),
        peak_absdev_mm_s2=float(np.mean(np.abs(devs))) if len(devs) else float("nan"),
        n_peaks=len(devs),
    )


# --------------------------------------------------------------------------- the study
@dataclass(frozen=True)
class StudyRow:
    """One (case, estimator) result; ``asdict`` gives the JSON row."""

    depth_mm: float
    rate_cpm: float
    snr_db: float
    estimator: str
    causal: bool
    delay_samples: float
    rmse_mm_s2: float
    rmse_matched_mm_s2: float
    peak_dev_mm_s2: float
    peak_dev_ci95_mm_s2: float
    peak_absdev_mm_s2: float
    n_peaks: int
    noise_sigma_mm: float
    params: dict[str, Any] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        return asdict(self)


@dataclass
class CaseTrace:
    """Signals of one case kept for plotting."""

    depth_mm: float
    rate_cpm: float
    snr_db: float
    t_s: FloatArray
    a_true: FloatArray
    a_est: dict[str, FloatArray]
    delays: dict[str, float]


def build_estimator(
    name: str, ts_s: float, rate_cpm: float, params: dict[str, Any] | None = None
) -> Estimator:
    """Estimator ``name`` with ``params``; trajectory-aware ones also get the case's rate."""
    p = dict(params or {})
    if name in ESTIMATORS and "rate_cpm" in inspect.signature(ESTIMATORS[name]).parameters:
        p.setdefault("rate_cpm", rate_cpm)
    return make_estimator(name, ts_s, **p)


def run_study(
    depths_mm: Sequence[float] = DEFAULT_DEPTHS_MM,
    rates_cpm: Sequence[float] = DEFAULT_RATES_CPM,
    snrs_db: Sequence[float] = DEFAULT_SNRS_DB,
    estimators: Sequence[str] | None = None,
    seed: int = DEFAULT_SEED,
    n_compressions: int = DEFAULT_N_COMPRESSIONS,
    idle_s: float = DEFAULT_IDLE_S,
    ts_s: float = DEFAULT_TS_S,
    params: dict[str, dict[str, Any]] | None = None,
    progress: Callable[[int, int], None] | None = None,
    traces: list[CaseTrace] | None = None,
) -> list[StudyRow]:
    """Run every (depth, rate, SNR) case through every estimator; one row per pair.

    ``params`` maps estimator name → constructor params. ``progress(done, total)`` is called
    after each estimator run. If ``traces`` is a list, each case's signals are appended to it.
    """
    names = list(estimators) if estimators is not None else estimator_names()
    unknown = [n for n in names if n not in ESTIMATORS]
    if unknown:
        raise ValueError(f"unknown estimator(s) {unknown}; known: {estimator_names()}")
    params = params or {}
    total = len(depths_mm) * len(rates_cpm) * len(snrs_db) * len(names)
    done = 0
    rows: list[StudyRow] = []
    for depth in depths_mm:
        for rate in rates_cpm:
            t, x, a_true = compression_signal(depth, rate, n_compressions, ts_s, idle_s)
            t_ns = np.round(t * 1e9).astype(np.int64)
            for snr in snrs_db:
                y = add_noise(x, snr, case_rng(seed, depth, rate, snr))
                sigma = noise_sigma(x, snr)
                trace = CaseTrace(depth, rate, snr, t, a_true, {}, {})
                for name in names:
                    est = build_estimator(name, ts_s, rate, params.get(name))
                    _, _, a_est = est.batch(t_ns, y)
                    delay = float(est.delay_samples)
                    m = evaluate(t, a_est, a_true, delay, depth, rate, n_compressions, idle_s, ts_s)
                    rows.append(
                        StudyRow(
                            depth_mm=float(depth),
                            rate_cpm=float(rate),
                            snr_db=float(snr),
                            estimator=name,
                            causal=type(est).causal,
                            delay_samples=delay,
                            rmse_mm_s2=m.rmse_mm_s2,
                            rmse_matched_mm_s2=m.rmse_matched_mm_s2,
                            peak_dev_mm_s2=m.peak_dev_mm_s2,
                            peak_dev_ci95_mm_s2=m.peak_dev_ci95_mm_s2,
                            peak_absdev_mm_s2=m.peak_absdev_mm_s2,
                            n_peaks=m.n_peaks,
                            noise_sigma_mm=sigma,
                            params=dict(params.get(name) or {}),
                        )
                    )
                    trace.a_est[name] = a_est
                    trace.delays[name] = delay
                    done += 1
                    if progress is not None:
                        progress(done, total)
                if traces is not None:
                    traces.append(trace)
    return rows


def rows_to_json(rows: Iterable[StudyRow]) -> list[dict[str, Any]]:
    return [r.to_json() for r in rows]


# --------------------------------------------------------------------------- plots
def write_plots(
    traces: Sequence[CaseTrace],
    rows: Sequence[StudyRow],
    directory: Path,
    n_compressions_shown: int = 3,
    idle_s: float = DEFAULT_IDLE_S,
) -> list[Path]:
    """PNG figures (matplotlib Agg): per case the estimates vs the analytical acceleration over the
    first compressions, and per SNR the peak deviation (± CI) and RMSE of each estimator by case.
    Returns the written paths."""
    from loadcomp.analysis.figures import png

    written: list[Path] = []
    for tr in traces:
        f = tr.rate_cpm / 60.0
        t0 = idle_s - 0.1
        t1 = idle_s + n_compressions_shown / f
        sel = (tr.t_s >= t0) & (tr.t_s <= t1)
        path = directory / f"estimates_d{tr.depth_mm:g}_r{tr.rate_cpm:g}_snr{tr.snr_db:g}.png"
        with png(path, figsize=(10, 5), layout="constrained") as (_fig, ax):
            ax.plot(tr.t_s[sel], tr.a_true[sel] / 1000.0, "k-", lw=2.2, label="analytical")
            for name, a in tr.a_est.items():
                ax.plot(tr.t_s[sel], a[sel] / 1000.0, lw=1.0,
                        label=f"{name} ({tr.delays[name]:.1f} sa)")
            ax.set_xlabel("t (s)")
            ax.set_ylabel("acceleration (m/s²)")
            ax.set_title(f"d = {tr.depth_mm:g} mm, {tr.rate_cpm:g} cpm, SNR {tr.snr_db:g} dB")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8, ncol=2)
        written.append(path)

    names = list(dict.fromkeys(r.estimator for r in rows))
    for snr in sorted({r.snr_db for r in rows}, reverse=True):
        sub = [r for r in rows if r.snr_db == snr]
        cases = list(dict.fromkeys((r.depth_mm, r.rate_cpm) for r in sub))
        labels = [f"{d:g} mm\n{c:g} cpm" for d, c in cases]
        xs = np.arange(len(cases))
        width = 0.8 / max(len(names), 1)
        path = directory / f"summary_snr{snr:g}.png"
        with png(path, figsize=(11, 8), nrows=2, layout="constrained") as (_fig, (ax1, ax2)):
            for j, name in enumerate(names):
                by_case = {(r.depth_mm, r.rate_cpm): r for r in sub if r.estimator == name}
                dev = [by_case[c].peak_dev_mm_s2 if c in by_case else np.nan for c in cases]
                ci = [by_case[c].peak_dev_ci95_mm_s2 if c in by_case else np.nan for c in cases]
                rm = [by_case[c].rmse_mm_s2 if c in by_case else np.nan for c in cases]
                rmm = [by_case[c].rmse_matched_mm_s2 if c in by_case else np.nan for c in cases]
                pos = xs - 0.4 + (j + 0.5) * width
                ax1.bar(pos, dev, width, yerr=ci, capsize=2, label=name)
                ax2.bar(pos, rm, width, label=f"{name}", alpha=0.45, color=f"C{j}")
                ax2.plot(pos, rmm, "o", color=f"C{j}", ms=4)
            ax1.axhline(0.0, color="k", lw=0.8)
            ax1.set_yscale("symlog", linthresh=10.0)
            ax1.grid(alpha=0.3, axis="y")
            ax1.set_ylabel("peak deviation (mm/s²), ±95 % CI (symlog)")
            ax1.set_xticks(xs, labels)
            ax1.legend(fontsize=8, ncol=4)
            ax1.set_title(f"Deviation at the acceleration peaks, SNR {snr:g} dB")
            ax2.set_yscale("log")
            ax2.set_ylabel("RMSE (mm/s²): bars raw, dots delay-matched")
            ax2.set_xticks(xs, labels)
            ax2.set_title(f"RMSE, SNR {snr:g} dB")
            ax2.grid(alpha=0.3, axis="y")
        written.append(path)
    return written
