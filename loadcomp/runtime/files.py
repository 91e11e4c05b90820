"""Reading the small text files a user points the pipeline to (calibration, free-air reference)."""

from __future__ import annotations

from pathlib import Path


def read_text(path: Path, what: str) -> str:
    """``path``'s text; ValueError ``"<what> <path>: <reason>"`` when it cannot be read, so that
    the caller's error names the file as a parse error of it would."""
    try:
        return path.read_text()
    except OSError as err:
        raise ValueError(f"{what} {path}: {err.strerror or err}") from None


__all__ = ["read_text"]
