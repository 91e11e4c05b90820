"""A self-signed TLS certificate for 127.0.0.1, made at test time with the ``openssl`` CLI."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest


def self_signed(directory: Path) -> tuple[Path, Path]:
    """(cert.pem, key.pem) for CN/SAN 127.0.0.1, valid one day; skips the test without openssl."""
    exe = shutil.which("openssl")
    if exe is None:
        pytest.skip("the openssl CLI is needed to make a test certificate")
    cert, key = directory / "rws-cert.pem", directory / "rws-key.pem"
    subprocess.run(
        [exe, "req", "-x509", "-newkey", "rsa:2048", "-nodes", "-keyout", str(key), "-out",
         str(cert), "-days", "1", "-subj", "/CN=127.0.0.1", "-addext",
         "subjectAltName=IP:127.0.0.1"],
        check=True, capture_output=True, timeout=60,
    )
    return cert, key
