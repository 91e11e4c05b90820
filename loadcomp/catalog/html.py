"""``loadcomp runs report RUN --html OUT.html``: one self-contained page a test engineer can mail.

Everything comes from the catalog (the recording may have moved since): the run, its procedure,
the calibration in force, per step and stream the table with pass/fail and the excluded
compressions, two plots — peak force per compression (reference, uncompensated, each estimator)
and peak deviation per compression against ±tolerance — and the recording's name and sha256.
Inline CSS and inline SVG (matplotlib, text as paths): the page loads nothing from anywhere.
"""

from __future__ import annotations

import io
from collections.abc import Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from jinja2 import Environment, FileSystemLoader, select_autoescape
from markupsafe import Markup

from loadcomp.catalog.extract import software_version
from loadcomp.catalog.schema import UNCOMPENSATED
from loadcomp.processing.peaks import KGF_N

TEMPLATES = Path(__file__).resolve().parent / "templates"


def _svg(fig: Any) -> Markup:
    import matplotlib.pyplot as plt

    buf = io.StringIO()
    fig.savefig(buf, format="svg", metadata={"Date": None})
    plt.close(fig)
    text = buf.getvalue()
    return Markup(text[text.index("<svg"):])  # noqa: S704 - matplotlib's own SVG, no user text


def _streams(peaks: Sequence[dict[str, Any]]) -> dict[str, list[dict[str, Any]]]:
    out: dict[str, list[dict[str, Any]]] = {}
    for p in peaks:
        out.setdefault(p["estimator"], []).append(p)
    return out


def force_plot(peaks: Sequence[dict[str, Any]], title: str) -> Markup | None:
    """Peak force per compression: reference, uncompensated, compensated per estimator (N);
    filled markers for the compressions in the statistic, hollow for the excluded."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    streams = _streams(peaks)
    if not streams:
        return None
    plt.rcParams["svg.fonttype"] = "path"
    fig, ax = plt.subplots(figsize=(9, 4.2))
    first = next(iter(streams.values()))
    ref = [p for p in first if p["reference_force_n"] is not None]
    if ref:
        ax.plot([p["cycle"] for p in ref], [p["reference_force_n"] for p in ref], "k--", lw=1,
                label="reference", zorder=5)
    ax.plot([p["cycle"] for p in first], [p["raw_peak_force_n"] for p in first], color="0.55",
            lw=1, label=UNCOMPENSATED)
    for name, lst in streams.items():
        line, = ax.plot([p["cycle"] for p in lst], [p["peak_force_n"] for p in lst], lw=1,
                        label=name)
        kept = [p for p in lst if p["excluded_reason"] is None]
        gone = [p for p in lst if p["excluded_reason"] is not None]
        ax.plot([p["cycle"] for p in kept], [p["peak_force_n"] for p in kept], "o", ms=3,
                color=line.get_color())
        ax.plot([p["cycle"] for p in gone], [p["peak_force_n"] for p in gone], "o", ms=3,
                mfc="none", color=line.get_color())
    ax.set_xlabel("compression (within the run)")
    ax.set_ylabel("peak force, N (compression positive)")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return _svg(fig)


def deviation_plot(peaks: Sequence[dict[str, Any]], tolerance_kgf: float) -> Markup | None:
    """Peak − reference per compression, kgf, with the ±tolerance band (compressions with a
    reference only; hollow markers: excluded from the statistic)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    streams = {k: [p for p in v if p["reference_force_n"] is not None]
               for k, v in _streams(peaks).items()}
    streams = {k: v for k, v in streams.items() if v}
    if not streams:
        return None
    plt.rcParams["svg.fonttype"] = "path"
    fig, ax = plt.subplots(figsize=(9, 4.2))
    first = next(iter(streams.values()))
    ax.plot([p["cycle"] for p in first],
            [(p["raw_peak_force_n"] - p["reference_force_n"]) / KGF_N for p in first], ".--",
            color="0.55", lw=1, label=UNCOMPENSATED)
    for name, lst in streams.items():
        dev = [(p["peak_force_n"] - p["reference_force_n"]) / KGF_N for p in lst]
        line, = ax.plot([p["cycle"] for p in lst], dev, "-", lw=1, label=name)
        ax.plot([p["cycle"] for p, d in zip(lst, dev, strict=True)
                 if p["excluded_reason"] is None],
                [d for p, d in zip(lst, dev, strict=True) if p["excluded_reason"] is None],
                "o", ms=3, color=line.get_color())
        ax.plot([p["cycle"] for p, d in zip(lst, dev, strict=True)
                 if p["excluded_reason"] is not None],
                [d for p, d in zip(lst, dev, strict=True) if p["excluded_reason"] is not None],
                "o", ms=3, mfc="none", color=line.get_color())
    ax.axhspan(-tolerance_kgf, tolerance_kgf, color="green", alpha=0.1,
               label=f"±{tolerance_kgf:g} kgf")
    ax.set_xlabel("compression (within the run)")
    ax.set_ylabel("peak deviation from reference, kgf")
    ax.set_title("Peak deviation per compression")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, ncol=2)
    fig.tight_layout()
    return _svg(fig)


def _fmt(v: Any, spec: str) -> str:
    return "—" if v is None else format(v, spec)


def _verdict(v: bool | None) -> str:
    return "—" if v is None else ("pass" if v else "FAIL")


def render(detail: dict[str, Any], peaks: Sequence[dict[str, Any]], *,
           now: datetime | None = None) -> str:
    """The page for one run (``Catalog.detail`` and ``Catalog.peaks`` of it)."""
    env = Environment(loader=FileSystemLoader(TEMPLATES), autoescape=select_autoescape(["j2"]),
                      trim_blocks=True, lstrip_blocks=True)
    env.filters["fmt"] = _fmt
    env.filters["verdict"] = _verdict
    tol = detail["report"]["tolerance_kgf"]
    when = (now or datetime.now(UTC)).strftime("%Y-%m-%d %H:%M:%SZ")
    return env.get_template("run_report.html.j2").render(
        run=detail, tolerance_kgf=tol,
        force_svg=force_plot(peaks, f"Peak force per compression — {detail['run_id']}"),
        deviation_svg=deviation_plot(peaks, tol),
        generated=when, version=software_version())


def write_report(detail: dict[str, Any], peaks: Sequence[dict[str, Any]], out: Path) -> Path:
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(render(detail, peaks), encoding="utf-8")
    return out


__all__ = ["deviation_plot", "force_plot", "render", "write_report"]
