"""What a real cell must have before anything starts: calibration, an RWS password, ingest sockets
bound to one interface. Socket-free: the decisions are pure functions of the pipeline."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import yaml

from loadcomp.commands.pipeline import parse_pipeline
from loadcomp.protocols.rws_server import ControllerState, RwsServer, RwsServerConfig
from loadcomp.runtime.config import (
    ABB_DEFAULT_RWS_PASSWORD,
    CompensatorSettings,
    ConfigError,
    MissingSecretError,
    PipelineConfig,
    parse_config,
)
from loadcomp.runtime.preflight import calibration_gap, preflight, real_devices
from tests.helpers import ROOT
from tests.services.cellproc import Cell

ENV = "LOADCOMP_RWS_PASSWORD"


def robot_pipeline(**overrides: Any) -> dict[str, Any]:
    """The shipped pipeline.robot.yaml with its two SET ME addresses filled in."""
    data = yaml.safe_load((ROOT / "pipeline.robot.yaml").read_text())
    data["egm_ingest"]["bind_host"] = "192.168.125.100"
    data["netft_ingest"]["bind_host"] = "192.168.1.100"
    for key, value in overrides.items():
        data.setdefault(key, {}).update(value)
    return data


def test_calibration_gap_is_decided_in_one_place() -> None:
    def gap(**kw: Any) -> str | None:
        return calibration_gap(CompensatorSettings.model_validate(kw))

    both = gap()
    assert both is not None and "gain is the default 1.0" in both and "no compliance" in both
    assert "compliance" in (gap(gain=1.0056) or "") and "gain" not in (gap(gain=1.0056) or "")
    assert "gain" in (gap(compliance_mm_per_kgf=0.01) or "")
    assert gap(gain=1.0056, compliance_mm_per_kgf=0.012) is None
    assert gap(gain=0.998, compliance_table=[(100.0, 0.1), (700.0, 0.8)]) is None
    assert gap(calibration_csv="static.csv") is None  # gain and compliance come from the CSV
    shipped = parse_pipeline(yaml.safe_load((ROOT / "pipeline.yaml").read_text()))
    assert calibration_gap(shipped.compensator) is None  # the simulated cell is calibrated


def test_a_real_cell_refuses_an_uncalibrated_compensator_unless_told(
        monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(ENV, "a-Real-pa55word")
    cfg = parse_pipeline(robot_pipeline())
    assert real_devices(cfg) == ["robot", "netft"]
    refused = preflight(cfg, cfg.enabled_services())
    assert len(refused.refusals) == 1 and "uncalibrated on a real cell" in refused.refusals[0]
    assert "--uncalibrated" in refused.refusals[0] and "allow_uncalibrated" in refused.refusals[0]
    by_flag = preflight(cfg, cfg.enabled_services(), allow_uncalibrated=True)
    assert not by_flag.refusals and by_flag.uncalibrated and "--uncalibrated" in by_flag.warnings[0]
    by_cfg = parse_pipeline(robot_pipeline(compensator={"allow_uncalibrated": True}))
    pre = preflight(by_cfg, by_cfg.enabled_services())
    assert not pre.refusals and "compensator.allow_uncalibrated" in pre.warnings[0]
    # a host of a split deployment that runs no compensator has nothing to calibrate
    assert not preflight(cfg, ["router", "egm_ingest", "recorder"]).refusals
    calibrated = parse_pipeline(robot_pipeline(compensator={"gain": 1.0056,
                                                             "compliance_mm_per_kgf": 0.012}))
    assert preflight(calibrated, calibrated.enabled_services()) == type(pre)()
    sim = parse_config({"compensator": {"gain": 1.0}})  # the simulators: nothing real to harm
    assert not preflight(sim, sim.enabled_services()).refusals


def test_the_rws_password_says_where_it_came_from(tmp_path: Path,
                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(ENV, raising=False)
    real = parse_pipeline(robot_pipeline())
    with pytest.raises(MissingSecretError) as exc:
        real.rws_password()
    assert f"${ENV} is not set" in str(exc.value) and "rws_password_file" in str(exc.value)
    assert ABB_DEFAULT_RWS_PASSWORD not in str(exc.value)
    refusals = preflight(real, ["rws_supervisor"]).refusals
    assert refusals == [str(exc.value)]

    sim = parse_config({})
    default = sim.rws_password()
    assert default.value == ABB_DEFAULT_RWS_PASSWORD
    assert default.source == "the simulated cell's default (robot_sim)"
    monkeypatch.setenv(ENV, "")  # set but empty: not a password
    with pytest.raises(MissingSecretError):
        real.rws_password()

    monkeypatch.setenv(ENV, "from-the-Env1")
    for cfg in (real, sim):
        got = cfg.rws_password()
        assert (got.value, got.source) == ("from-the-Env1", f"environment variable {ENV}")
        assert "from-the-Env1" not in repr(got)
    pw = tmp_path / "rws_password"
    pw.write_text("from-the-File2\n")
    with_file = parse_pipeline(robot_pipeline(robot={"rws_password_file": str(pw)}))
    got = with_file.rws_password()
    assert (got.value, got.source) == ("from-the-File2", f"file {pw}")
    pw.unlink()
    with pytest.raises(OSError):
        with_file.rws_password()
    warning = preflight(with_file, ["rws_supervisor"])
    assert not warning.refusals and "cannot read robot.rws_password_file" in warning.warnings[0]


@pytest.mark.parametrize(("field", "value", "expected"), [
    ("egm_ingest", "0.0.0.0", "egm_ingest.bind_host: 0.0.0.0 listens on every interface"),
    ("netft_ingest", "::", "netft_ingest.bind_host: :: listens on every interface"),
    ("egm_ingest", "192.168.125.x", "egm_ingest.bind_host: '192.168.125.x' is not an IP address"),
    ("netft_ingest", "cell-pc.local", "netft_ingest.bind_host: 'cell-pc.local' is not an IP"),
])
def test_ingest_sockets_bind_one_interface(field: str, value: str, expected: str) -> None:
    with pytest.raises(ConfigError) as exc:
        parse_config({field: {"bind_host": value}})
    assert expected in str(exc.value)


def test_the_shipped_robot_pipeline_names_what_to_set() -> None:
    raw = yaml.safe_load((ROOT / "pipeline.robot.yaml").read_text())
    with pytest.raises(ConfigError) as exc:
        parse_pipeline(raw)
    assert "egm_ingest.bind_host: '192.168.125.x' is not an IP address" in str(exc.value)
    raw["egm_ingest"]["bind_host"] = "192.168.125.100"
    with pytest.raises(ConfigError) as exc:
        parse_pipeline(raw)
    assert "netft_ingest.bind_host: '192.168.1.x'" in str(exc.value)
    cfg = parse_pipeline(robot_pipeline())
    assert isinstance(cfg, PipelineConfig)
    assert cfg.egm_ingest.bind_host == "192.168.125.100"
    assert not cfg.services["robot_sim"].enabled and not cfg.services["netft_sim"].enabled


def test_the_supervisor_refuses_a_real_cell_without_password_and_logs_the_source(
        cell_factory: Callable[..., Cell], monkeypatch: pytest.MonkeyPatch) -> None:
    """rws_supervisor as a real process: no password on a real cell → exit 2 before any request;
    otherwise its log says where the password came from, never what it is."""
    monkeypatch.delenv(ENV, raising=False)
    real = cell_factory(services={"robot_sim": {"enabled": False},
                                  "netft_sim": {"enabled": False}})
    server = RwsServer("127.0.0.1", real.cfg.robot.rws_port, ControllerState(),
                       RwsServerConfig()).start()
    try:
        real.start("rws_supervisor", wait=False)
        assert real.procs["rws_supervisor"].wait(30) == 2
        log = real.log("rws_supervisor")
        assert f"no RWS password for 'Default User' on 127.0.0.1: ${ENV} is not set" in log
        assert "not starting" in log and server.stats.requests == 0

        monkeypatch.setenv(ENV, "Env-pa55word")
        real.start("rws_supervisor")
        assert f"password from environment variable {ENV})" in real.log("rws_supervisor")
        assert "Env-pa55word" not in real.log("rws_supervisor")
    finally:
        server.stop()
    monkeypatch.delenv(ENV)
    sim = cell_factory()
    sim.start("rws_supervisor")
    log = sim.log("rws_supervisor")
    assert "password from the simulated cell's default (robot_sim))" in log
    assert ABB_DEFAULT_RWS_PASSWORD not in log
