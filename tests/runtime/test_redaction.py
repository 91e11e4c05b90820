"""Secrets stay out of the child log files (the launcher's ``<recording>.logs/<service>.log``) as
they stay off the log bus, and out of the pipeline recorded into every file."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest
from mcap.reader import make_reader

from loadcomp.recording.recorder import Recorder
from loadcomp.runtime.config import PipelineConfig, load_config, parse_config
from loadcomp.runtime.diag import DiagCounters
from loadcomp.runtime.launcher import Child
from loadcomp.runtime.redaction import configured_secrets, recorded_config_json
from tests.helpers import write_pipeline

RWS_SECRET = "Rws-s3cret-42"
ZENOH_SECRET = "zenoh-s3cret-43"

LEAKY_SERVICE = """
import logging, os, sys, warnings
from loadcomp.runtime.service import run_service

log = logging.getLogger("loadcomp")

def body(svc):
    rws, zenoh = os.environ["LOADCOMP_RWS_PASSWORD"], svc.cfg.zenoh.password()
    log.info("rws password is %s, zenoh password is %s", rws, zenoh)
    print("printed:", rws)
    print("a line in", end="")
    print(" two writes:", zenoh)
    warnings.warn("warned about " + rws)
    raise RuntimeError("failed with " + rws + " and usrpwd=" + zenoh)

sys.exit(run_service("leaky", body))
"""


def test_child_log_files_are_redacted_like_the_log_bus(tmp_path: Path,
                                                       monkeypatch: pytest.MonkeyPatch) -> None:
    zfile = tmp_path / "zenoh_password"
    zfile.write_text(ZENOH_SECRET + "\n")
    cfg = write_pipeline(tmp_path, zenoh={"user": "svc", "password_file": str(zfile)})
    monkeypatch.setenv("LOADCOMP_RWS_PASSWORD", RWS_SECRET)
    log = tmp_path / "leaky.log"
    child = Child("leaky", [sys.executable, "-c", LEAKY_SERVICE, "--config", str(cfg)], log)
    child.start()  # exactly as the launcher starts a service: stdout and stderr into the file
    assert child.wait(60) and child.exit_code == 1
    text = log.read_text()
    assert RWS_SECRET not in text and ZENOH_SECRET not in text, text
    assert "rws password is ***, zenoh password is ***" in text
    assert "printed: ***" in text and "a line in two writes: ***" in text
    assert "warned about ***" in text
    assert "RuntimeError: failed with *** and usrpwd=***" in text  # the traceback too
    assert "leaky failed" in text


def test_configured_secrets_include_the_zenoh_password_file(tmp_path: Path) -> None:
    zfile = tmp_path / "zpw"
    zfile.write_text(ZENOH_SECRET)
    cfg = parse_config({"zenoh": {"user": "u", "password_file": str(zfile)}})
    assert ZENOH_SECRET in configured_secrets(cfg)


def test_the_recorded_pipeline_has_no_secrets(tmp_path: Path) -> None:
    zfile = tmp_path / "zenoh_password"
    zfile.write_text(ZENOH_SECRET)
    cfg = load_config(write_pipeline(tmp_path, zenoh={
        "user": "svc", "password_file": str(zfile),
        "extra": {"transport/auth/usrpwd/password": ZENOH_SECRET,
                  "transport/link/tls/listen_private_key_base64": "TUlJRXZ3SUJBREFO"},
    }))
    text = recorded_config_json(cfg)
    for leaked in (ZENOH_SECRET, str(zfile), "TUlJRXZ3SUJBREFO"):
        assert leaked not in text
    back = PipelineConfig.model_validate_json(text)  # replay still reads it
    assert back.zenoh.extra == {"transport/auth/usrpwd/password": "***",
                                "transport/link/tls/listen_private_key_base64": "***"}
    assert str(back.zenoh.password_file) == "***" and back.zenoh.user == "svc"
    assert back.estimator == cfg.estimator and back.compensator == cfg.compensator

    out = tmp_path / "rec.mcap"  # what the recorder writes into every file
    rec = Recorder(cfg, out, DiagCounters())
    assert rec.session is not None and rec.session.open()
    rec.close()
    with open(out, "rb") as f:
        meta = {m.name: m.metadata for m in make_reader(f).iter_metadata()}
    assert meta["pipeline"]["config_json"] == text
    assert ZENOH_SECRET not in out.read_bytes().decode("latin-1")
