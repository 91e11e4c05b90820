"""What of a pipeline is secret, and keeping it out of logs and recordings.

- :class:`Redactor`: replaces the configured secret values (RWS password, Zenoh password) and
  anything shaped like ``password=...``, ``token: ...`` or an ``Authorization:`` header by ``***``.
  A service process has one, built from :func:`configured_secrets`; it serves both the log bus
  (:class:`loadcomp.runtime.logbus.ZenohLogHandler`) and the process's own stdout/stderr
  (:class:`RedactingStream`), which the launcher writes to ``<recording>.logs/<service>.log``.
- :func:`recorded_config_json`: the one place that produces the pipeline JSON written into
  recordings; secret-bearing fields (:data:`REDACTED_FIELDS`) are replaced by ``***``.
"""

from __future__ import annotations

import io
import re
import threading
from collections.abc import Iterable
from typing import Any, TextIO

from loadcomp.runtime.config import MissingSecretError, PipelineConfig

REDACTED = "***"
REDACTED_FIELDS: tuple[tuple[str, str], ...] = (
    ("zenoh", "password_file"),
    ("zenoh", "extra"),  # raw Zenoh config keys: may hold credentials or key material inline
)
"""(section, field) of the pipeline never written into a recording (the value becomes ``***``;
every key of a mapping is kept, its value replaced)."""

_SECRET_FIELD = re.compile(
    r"(?i)\b((?:password|passwd|pwd|secret|token|api[_-]?key|usrpwd)\"?\s*[=:]\s*['\"]?)"
    r"[^\s'\",;&}]+"
)
_AUTH_HEADER = re.compile(r"(?i)\b(authorization\s*[:=]\s*)[^\r\n]+")


class Redactor:
    """Replaces known secret values and secret-looking fields in a text by ``***``."""

    def __init__(self, secrets: Iterable[str] = ()) -> None:
        self._secrets: list[str] = []
        self.learn(secrets)

    def learn(self, secrets: Iterable[str]) -> None:
        """Add secret values (e.g. once the pipeline file is read). Longest first, so a secret
        containing another is removed whole; values shorter than 3 characters are skipped (they
        would mangle ordinary words and cannot be meaningful passwords)."""
        merged = set(self._secrets) | {s for s in secrets if len(s) >= 3}
        self._secrets = sorted(merged, key=len, reverse=True)

    def __call__(self, text: str) -> str:
        for s in self._secrets:
            text = text.replace(s, REDACTED)
        text = _AUTH_HEADER.sub(rf"\1{REDACTED}", text)
        return _SECRET_FIELD.sub(rf"\1{REDACTED}", text)


def configured_secrets(cfg: PipelineConfig) -> list[str]:
    """The secret values this pipeline uses (read only to keep them out of the logs)."""
    out: list[str] = []
    try:
        out.append(cfg.rws_password().value)
    except (OSError, MissingSecretError):
        pass
    try:
        out.append(cfg.zenoh.password() or "")
    except OSError:
        pass
    return [s for s in out if s]


def recorded_config_json(cfg: PipelineConfig) -> str:
    """The pipeline as JSON for a recording's metadata, :data:`REDACTED_FIELDS` replaced by
    ``***`` (it still validates as a :class:`PipelineConfig`, so replay can read it)."""
    doc: dict[str, Any] = cfg.model_dump(mode="json")
    for section, name in REDACTED_FIELDS:
        value = doc[section][name]
        if isinstance(value, dict):
            doc[section][name] = {k: REDACTED for k in value}
        elif value is not None:
            doc[section][name] = REDACTED
    return PipelineConfig.model_validate(doc).model_dump_json()


class RedactingStream(io.TextIOBase):
    """A text stream that passes whole lines, redacted, to ``raw`` (a partial line waits for its
    end or for :meth:`flush`). Installed as the service's ``sys.stderr``/``sys.stdout``, it keeps
    the secrets out of the child log files whatever writes there (log records, tracebacks,
    warnings, ``print``)."""

    def __init__(self, raw: TextIO, redact: Redactor) -> None:
        super().__init__()
        self.raw = raw
        self.redact = redact
        self._buf = ""
        self._lock = threading.Lock()

    def write(self, s: str) -> int:
        with self._lock:
            self._buf += s
            if "\n" in self._buf:
                head, _, self._buf = self._buf.rpartition("\n")
                self.raw.write(self.redact(head + "\n"))
                self.raw.flush()
        return len(s)

    def flush(self) -> None:
        with self._lock:
            if self._buf:
                self.raw.write(self.redact(self._buf))
                self._buf = ""
            self.raw.flush()

    def writable(self) -> bool:
        return True

    def fileno(self) -> int:  # faulthandler writes the stack dump straight to the descriptor
        return self.raw.fileno()

    def isatty(self) -> bool:
        return self.raw.isatty()

    @property
    def encoding(self) -> str:  # type: ignore[override]
        return getattr(self.raw, "encoding", "utf-8")
