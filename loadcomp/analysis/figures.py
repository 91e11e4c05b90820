"""PNG figures: matplotlib on its Agg backend (no screen needed), one way to make, save and close.

Every ``--plot`` of the analysis commands (campaign, report, study) draws through :func:`png`.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Literal

DPI = 110
"""Resolution of every figure written (dots per inch)."""


@contextmanager
def png(path: str | Path, *, figsize: tuple[float, float], nrows: int = 1,
        layout: Literal["tight", "constrained"] = "tight") -> Iterator[tuple[Any, Any]]:
    """A figure and its axes (``nrows`` stacked) to draw on in the ``with`` block; leaving it,
    the figure is laid out, written to ``path`` (its folder made) at :data:`DPI`, and closed —
    closed also when drawing fails, so a long run leaks no figures."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(nrows, 1, figsize=figsize, constrained_layout=layout == "constrained")
    try:
        yield fig, ax
        if layout == "tight":
            fig.tight_layout()
        fig.savefig(p, dpi=DPI)
    finally:
        plt.close(fig)


__all__ = ["DPI", "png"]
