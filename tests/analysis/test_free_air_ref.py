"""The free-air reference correction's bookkeeping (no simulation)."""

from __future__ import annotations

import math

import pytest

from loadcomp.analysis.free_air_ref import METHOD, corrected_rows, reference_case, reference_cases
from loadcomp.processing.peaks import KGF_N


def _row(case: str, est: str, dev_kgf: float | None, u95: float = 0.03,
         correction: str | None = None) -> dict[str, object]:
    return {"case": case, "estimator": est, "causal": True, "correction": correction,
            "free_air": case.startswith("free"), "n": 30,
            "mean_dev_n": None if dev_kgf is None else dev_kgf * KGF_N,
            "mean_dev_kgf": dev_kgf, "mean_dev_pct": 1.0, "u95_kgf": u95,
            "max_abs_dev_kgf": 0.5, "pass": True, "method": "loadcomp", "sensors": "egm+ft"}


def test_the_reference_run_has_the_case_s_motion() -> None:
    assert reference_case("TA22-50mm-100cpm") == "free-50mm-100cpm"
    assert reference_case("TA48-80mm-120cpm-35x") == "free-80mm-120cpm-35x"
    assert reference_case("free-50mm-80cpm") == "free-50mm-80cpm"
    assert reference_cases(["TA22-50mm-80cpm", "free-50mm-80cpm", "TA48-50mm-100cpm"]) == [
        "free-50mm-80cpm", "free-50mm-100cpm"]


def test_each_case_row_less_its_reference_mean() -> None:
    rows = [_row("TA22-50mm-80cpm", "diff", 0.375), _row("TA22-50mm-80cpm", "kf", 0.2),
            _row("TA22-50mm-80cpm", "diff", 0.9, correction="no-delay-matching"),
            _row("TA48-50mm-100cpm", "diff", -0.2)]
    ref = [_row("free-50mm-80cpm", "diff", 0.25, u95=0.04),
           _row("free-50mm-80cpm", "kf", None)]  # no counted peak: nothing to subtract
    out = corrected_rows(rows, ref, 0.4)
    assert len(out) == 1  # not the ablation, not kf, not the case without a reference run
    (r,) = out
    assert r["method"] == METHOD and r["reference_run"] == "free-50mm-80cpm"
    assert r["mean_dev_kgf"] == pytest.approx(0.125)
    assert r["mean_dev_n"] == pytest.approx(0.125 * KGF_N)
    assert r["u95_kgf"] == pytest.approx(math.hypot(0.03, 0.04))
    assert r["pass"] is True and r["mean_dev_pct"] is None
    assert corrected_rows([_row("TA22-50mm-80cpm", "diff", 0.9)], ref, 0.4)[0]["pass"] is False
