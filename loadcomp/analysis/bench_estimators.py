"""Timing benchmark of the estimators (``loadcomp bench estimators``).

Per estimator: the streaming ``update`` time per sample (µs; median over ``repeats`` runs of
``n_updates`` calls, ``time.perf_counter_ns``, the loop overhead included) and the ``batch``
throughput (samples/s; median of ``batch_repeats`` runs over ``batch_samples`` samples). Measured in
the same run, two baselines: filterpy's ``KalmanFilter.predict()`` + ``update()`` per sample on the
``kf`` model, and the FCFE fit solved with ``numpy.linalg.solve`` per sample (the straightforward
implementation of the published method). Input: the 80 mm / 100 cpm compression at 80 dB SNR.

Nothing here asserts a speed; the figures are reported beside the targets.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from loadcomp.analysis.study import add_noise, compression_signal
from loadcomp.processing.estimators import ESTIMATORS, estimator_names, make_estimator
from loadcomp.processing.estimators.fcfe import FCFE_MATRIX
from loadcomp.processing.estimators.kf import KalmanFilterCA

#: Targets of issue 3 (CPython on the project machine).
TARGET_UPDATE_US = 2.0
TARGET_BATCH_SAMPLES_PER_S = 5e6
TARGET_KF_SPEEDUP_VS_FILTERPY = 20.0
#: Per-sample figures of the published implementation (µs), for reference.
PUBLISHED_UPDATE_US: dict[str, float] = {"diff": 0.2, "ldd": 0.9, "fcfe": 36.7, "kf": 91.8}


@dataclass
class BenchResult:
    estimators: dict[str, dict[str, float | None]] = field(default_factory=dict)
    baselines: dict[str, float] = field(default_factory=dict)
    config: dict[str, Any] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        return {
            "estimators": self.estimators,
            "baselines": self.baselines,
            "targets": {
                "update_us": TARGET_UPDATE_US,
                "batch_samples_per_s": TARGET_BATCH_SAMPLES_PER_S,
                "kf_speedup_vs_filterpy": TARGET_KF_SPEEDUP_VS_FILTERPY,
            },
            "published_update_us": PUBLISHED_UPDATE_US,
            "config": self.config,
        }


def bench_signal(n: int, ts_s: float = 0.004, seed: int = 1) -> tuple[list[int], list[float]]:
    """n samples of the 80 mm / 100 cpm compression (repeated) with noise at 80 dB."""
    _, x, _ = compression_signal(80.0, 100.0, 30, ts_s, 0.5)
    reps = -(-n // len(x))
    y = add_noise(np.tile(x, reps)[:n], 80.0, np.random.default_rng(seed))
    t_ns = [int(round(k * ts_s * 1e9)) for k in range(n)]
    return t_ns, [float(v) for v in y]


def _median_per_call_us(run: Callable[[], int], repeats: int) -> float:
    """Median over ``repeats`` of (elapsed of run()) / (calls it reports), in µs."""
    per = []
    for _ in range(repeats):
        t0 = time.perf_counter_ns()
        calls = run()
        per.append((time.perf_counter_ns() - t0) / calls / 1000.0)
    return statistics.median(per)


def time_update(name: str, t_ns: Sequence[int], y: Sequence[float], repeats: int) -> float:
    """Median streaming update time per sample (µs) of estimator ``name``."""
    est = make_estimator(name)
    upd = est.update
    pairs = list(zip(t_ns, y, strict=True))

    def run() -> int:
        est.reset()
        for t, v in pairs:
            upd(t, v)
        return len(pairs)

    run()  # warm caches
    return _median_per_call_us(run, repeats)


def time_batch(name: str, n: int, repeats: int) -> float:
    """Median batch throughput (samples/s) of estimator ``name`` over ``n`` samples."""
    t_list, y_list = bench_signal(n)
    t_ns = np.array(t_list, dtype=np.int64)
    y = np.array(y_list)
    est = make_estimator(name)
    est.batch(t_ns, y)  # warm up (gain tables, caches)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter_ns()
        est.batch(t_ns, y)
        times.append((time.perf_counter_ns() - t0) / 1e9)
    return n / statistics.median(times)


def time_filterpy_kf(y: Sequence[float], repeats: int) -> float:
    """filterpy KalmanFilter predict() + update() per sample (µs), same model as ``kf``."""
    from filterpy.kalman import KalmanFilter

    ref = KalmanFilterCA()
    a, c, q, r = ref.matrices()
    kf = KalmanFilter(dim_x=3, dim_z=1)
    kf.F = a
    kf.H = c
    kf.Q = q
    kf.R = np.array([[r]])
    zs = [np.array([[v]]) for v in y]

    def run() -> int:
        kf.x = np.array([[y[0]], [0.0], [0.0]])
        kf.P = ref.initial_covariance()
        for z in zs:
            kf.predict()
            kf.update(z)
        return len(zs)

    run()
    return _median_per_call_us(run, repeats)


def time_fcfe_linalg(y: Sequence[float], repeats: int, ts_s: float = 0.004) -> float:
    """The FCFE solved per sample with ``numpy.linalg.solve`` on [i^j] (µs per sample)."""
    m = FCFE_MATRIX
    deriv = np.array([0.0, 2.0, 24.0, 192.0]) / ts_s**2
    yy = np.asarray(y, dtype=float)
    n = len(yy)

    def run() -> int:
        for k in range(4, n):
            win = yy[k - 4 : k + 1]
            coef = np.linalg.solve(m, win[1:] - win[0])
            float(deriv @ coef)
        return n - 4

    run()
    return _median_per_call_us(run, repeats)


def run_bench(
    names: Sequence[str] | None = None,
    n_updates: int = 20_000,
    repeats: int = 7,
    batch_samples: int = 1_000_000,
    batch_repeats: int = 3,
    n_baseline: int = 2_000,
    progress: Callable[[str], None] | None = None,
) -> BenchResult:
    """Time every estimator (``names``; default all) and the two baselines."""
    names = list(names) if names is not None else estimator_names()
    unknown = [n for n in names if n not in ESTIMATORS]
    if unknown:
        raise ValueError(f"unknown estimator(s) {unknown}; known: {estimator_names()}")
    t_ns, y = bench_signal(n_updates)
    res = BenchResult(
        config={
            "n_updates": n_updates,
            "repeats": repeats,
            "batch_samples": batch_samples,
            "batch_repeats": batch_repeats,
            "n_baseline": n_baseline,
        }
    )
    for name in names:
        if progress is not None:
            progress(name)
        upd: float | None = None
        if ESTIMATORS[name].causal:
            upd = time_update(name, t_ns, y, repeats)
        res.estimators[name] = {
            "update_us": upd,
            "batch_samples_per_s": time_batch(name, batch_samples, batch_repeats),
        }
    if progress is not None:
        progress("baselines")
    res.baselines["filterpy_kf_update_us"] = time_filterpy_kf(y[:n_baseline], repeats)
    res.baselines["fcfe_linalg_update_us"] = time_fcfe_linalg(y[:n_baseline], repeats)
    return res
