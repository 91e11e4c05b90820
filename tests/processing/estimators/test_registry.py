"""The registry: names, construction, errors, the causal flag."""

from __future__ import annotations

import math

import pytest

from loadcomp.processing.estimators import (
    ESTIMATORS,
    PUBLISHED,
    Estimator,
    estimator_names,
    estimator_params,
    make_estimator,
)


def test_registry_holds_published_and_better_estimators() -> None:
    names = estimator_names()
    assert names[:4] == list(PUBLISHED) == ["diff", "ldd", "fcfe", "kf"]
    for n in ("kf_ss", "savgol", "harmonic", "harmonic_kf", "rts"):
        assert n in names
    for name, cls in ESTIMATORS.items():
        assert cls.name == name
        assert issubclass(cls, Estimator)
        assert cls.__doc__ and len(cls.__doc__) > 200  # model, equations, latency documented


def test_causal_flag_and_filter() -> None:
    assert ESTIMATORS["rts"].causal is False
    causal = estimator_names(causal_only=True)
    assert "rts" not in causal
    assert all(ESTIMATORS[n].causal for n in causal)
    assert set(estimator_names()) - set(causal) == {"rts"}


def test_make_estimator_passes_ts_and_params() -> None:
    est = make_estimator("savgol", ts_s=0.002, window=31, lag=15)
    assert est.ts_s == 0.002
    assert est.window == 31 and est.lag == 15  # type: ignore[attr-defined]
    assert est.delay_samples == pytest.approx(15.0, abs=1e-9)


def test_unknown_name_lists_known_names() -> None:
    with pytest.raises(ValueError, match="unknown estimator 'nope'") as info:
        make_estimator("nope")
    for name in ESTIMATORS:
        assert name in str(info.value)


def test_unknown_param_is_a_clear_error() -> None:
    with pytest.raises(
        ValueError, match=r"unknown parameter\(s\) windw for estimator 'savgol'"
    ) as info:
        make_estimator("savgol", windw=5)
    assert "window=21" in str(info.value)  # lists the valid ones with defaults
    with pytest.raises(ValueError, match="its parameters"):
        make_estimator("diff", r=3.0)


@pytest.mark.parametrize(
    ("name", "params"),
    [
        ("savgol", {"window": 4, "polyorder": 4}),
        ("savgol", {"polyorder": 1}),
        ("savgol", {"lag": 21}),
        ("kf", {"j_max_mm_s3": 0.0}),
        ("ldd", {"r": -1.0}),
        ("harmonic", {"rate_cpm": 0.0}),
        ("harmonic", {"rate_cpm": 100.0, "n_harmonics": 80}),  # above Nyquist
        ("harmonic", {"window": 5}),
        ("harmonic_kf", {"q_harm_mm": 0.0}),
    ],
)
def test_invalid_values_raise(name: str, params: dict[str, float]) -> None:
    with pytest.raises(ValueError):
        make_estimator(name, **params)


def test_invalid_ts() -> None:
    with pytest.raises(ValueError, match="ts_s"):
        make_estimator("diff", ts_s=0.0)


@pytest.mark.parametrize("name", list(ESTIMATORS))
def test_params_have_defaults_and_delay_is_finite(name: str) -> None:
    params = estimator_params(name)
    est = make_estimator(name, **params)  # the defaults, passed explicitly, are accepted
    assert math.isfinite(est.delay_samples)
    assert -0.5 < est.delay_samples < 20.0
