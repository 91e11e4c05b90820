"""The plant study: which cell parameters reproduce the study's findings (a tuning aid).

``python -m loadcomp.analysis.plant_study [KEY=VALUE ...] [--cases free|springs|all]``
simulates the lab's cases run the study's way (:mod:`loadcomp.analysis.thesis`) with ``sim:``
overrides and prints, per case, the figures the findings are judged on, then the findings. It
is how the fitted parameters' values were chosen (their descriptions name the finding each one
was fitted to); it changes nothing. Each case costs ≈ 1 s of CPU; ``--jobs`` spreads them.
"""

from __future__ import annotations

import argparse
import json
from typing import Any

from loadcomp.runtime.config import PipelineConfig


def _value(text: str) -> Any:
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text


def study(overrides: dict[str, Any], cases: list[str] | None = None, jobs: int = 2,
          seed: int = 1) -> list[Any]:
    """Case outcomes with ``overrides`` applied to the ``sim:`` section."""
    from loadcomp.analysis.thesis import run_thesis_cases

    cfg = PipelineConfig.model_validate({"sim": overrides})
    return run_thesis_cases(cfg, cases, seed=seed, jobs=jobs)


def _print(outs: list[Any]) -> None:
    for o in outs:
        r = {row["estimator"]: row for row in o.rows}
        key = "mean_dev_kgf" if o.test_object == "free" else "mean_dev_pct"
        vals = " ".join(f"{e}={r[e][key]:+6.2f}" for e in ("none", "diff", "ldd", "fcfe", "kf"))
        u95 = r["diff"]["u95_kgf"]
        print(f"{o.case:18s} {vals}  u95 {u95:.3f}  a+{o.accel_excess[0]:+6.0f} "
              f"a-{o.accel_excess[1]:+6.0f}  dyn {o.dyn_depth_mm:+.2f}  "
              + " ".join(f"{k}:{v:.0f}" for k, v in o.accel_dev.items()))


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("set", nargs="*", help="sim overrides KEY=VALUE (JSON values)")
    ap.add_argument("--cases", default="all", help="free | springs | all | comma-separated names")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--findings", action="store_true", help="also evaluate every finding")
    a = ap.parse_args(argv)
    from loadcomp.sim import validation_cases

    ov = {k: _value(v) for k, v in (s.split("=", 1) for s in a.set)}
    allc = validation_cases()
    cases = {"all": allc, "free": [c for c in allc if c.startswith("free")],
             "springs": [c for c in allc if not c.startswith("free")]}.get(
        a.cases, a.cases.split(","))
    outs = study(ov, cases, a.jobs)
    _print(outs)
    if a.findings:
        from loadcomp.analysis.findings import evaluate_findings
        from loadcomp.analysis.thesis import lab_spring_rates, step_settling_n
        from loadcomp.sim import cell_params

        sim = cell_params({**ov})
        for f in evaluate_findings(outs, sim, lab_spring_rates(sim), step_settling_n(sim), 0.4):
            print(f"{'ok ' if f.ok else 'BAD'} {f.name}: {f.value}  [{f.thesis}]")


if __name__ == "__main__":
    main()
