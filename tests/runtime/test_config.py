"""pipeline.yaml validation: every problem names its field and what was expected; nothing starts."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from loadcomp.commands.pipeline import load_pipeline, parse_pipeline
from loadcomp.runtime.config import ConfigError
from tests.helpers import ROOT, loadcomp


def test_the_shipped_pipeline_is_valid() -> None:
    cfg = load_pipeline(ROOT / "pipeline.yaml")
    assert cfg.key("robot", "pose") == "cell1/robot/pose"
    assert cfg.egm_ingest.bind_host == "127.0.0.1"
    assert all("127.0.0.1" in ep for ep in cfg.zenoh.connect + cfg.zenoh.router_listen)


@pytest.mark.parametrize(
    ("data", "expected"),
    [
        ({"egm_ingest": {"prot": 1}}, "egm_ingest.prot: unknown key"),
        ({"egm_ingest": {"port": "six"}}, "egm_ingest.port: Input should be a valid integer"),
        (
            {"netft": {"rdt_port": 70000}},
            "netft.rdt_port: Input should be less than or equal to 65535",
        ),
        ({"estimator": {"estimators": [{"name": "magic"}]}}, "unknown estimator 'magic'"),
        ({"services": {"robot_simm": {}}}, "unknown service(s) ['robot_simm']"),
        ({"estimator": {"estimators": [{"name": "rts"}]}}, "'rts' is non-causal"),
        (
            {"estimator": {"estimators": [{"name": "ldd", "params": {"gain": 1}}]}},
            "estimator.estimators[0].params: unknown parameter(s) ['gain']",
        ),
        ({"netft": {"rdt_port": 6510}}, "port clash: egm_ingest.port and netft.rdt_port"),
        ({"sim": {"tool_mass_kg": "heavy"}}, "sim.tool_mass_kg"),
    ],
)
def test_errors_name_the_field(data: dict, expected: str) -> None:
    with pytest.raises(ConfigError) as exc:
        parse_pipeline(data)
    assert expected in str(exc.value)


def test_run_refuses_an_invalid_file_and_starts_nothing(tmp_path: Path) -> None:
    bad = tmp_path / "pipeline.yaml"
    bad.write_text(
        yaml.safe_dump({"recorder": {"directory": str(tmp_path / "rec")}, "cell": "a b"})
    )
    proc = loadcomp("run", "--config", str(bad), "--duration", "1", "--quiet", check=False)
    assert proc.returncode == 2
    assert "cell" in proc.stderr and "pattern" in proc.stderr
    assert not (tmp_path / "rec").exists()


def test_check_command(tmp_path: Path) -> None:
    assert loadcomp("check", str(ROOT / "pipeline.yaml")).returncode == 0
    missing = loadcomp("check", str(tmp_path / "nope.yaml"), check=False)
    assert missing.returncode == 2 and "no such file" in missing.stderr


def test_a_file_name_is_relative_to_the_pipeline_file(tmp_path: Path,
                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    """compensator.calibration / calibration_csv: relative to the pipeline file's folder, not to
    where the command runs; an absolute name is kept."""
    from loadcomp.processing.settings import NodeSettings
    from loadcomp.runtime.calibration_file import load_calibration

    cell = tmp_path / "cell"
    cell.mkdir()
    (cell / "mine.calibration.yaml").write_text((ROOT / "cell1.calibration.yaml").read_text())
    data = yaml.safe_load((ROOT / "pipeline.yaml").read_text())
    data["compensator"]["calibration"] = "mine.calibration.yaml"
    data["compensator"]["calibration_csv"] = str(ROOT / "tests/data/spring_rate_ta22.csv")
    (cell / "pipeline.yaml").write_text(yaml.safe_dump(data))
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    cfg = load_pipeline(Path("../cell/pipeline.yaml"))
    assert cfg.compensator.calibration == cell / "mine.calibration.yaml"
    assert cfg.compensator.calibration_csv == ROOT / "tests/data/spring_rate_ta22.csv"
    st = NodeSettings.from_config(cfg)
    assert st.ts_s == load_calibration(cell / "mine.calibration.yaml").egm_period_s


def test_a_free_air_reference_that_is_not_one_stops_the_check(tmp_path: Path) -> None:
    """peaks.free_air_reference is read before anything starts: a missing or broken file is a
    configuration error naming it, not a compensator that fails once the cell runs."""
    (tmp_path / "broken.yaml").write_text("motions: 3\n")
    for name, said in (("broken.yaml", "not a free-air reference"), ("gone.yaml", "gone.yaml")):
        data = yaml.safe_load((ROOT / "pipeline.yaml").read_text())
        data["compensator"]["calibration"] = str(ROOT / "cell1.calibration.yaml")
        data["peaks"] = {**data.get("peaks", {}), "free_air_reference": name}
        (tmp_path / "pipeline.yaml").write_text(yaml.safe_dump(data))
        with pytest.raises(ConfigError, match="peaks.free_air_reference") as e:
            load_pipeline(tmp_path / "pipeline.yaml")
        assert said in str(e.value) and str(tmp_path) in str(e.value)
