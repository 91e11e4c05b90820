"""The command line itself: every listed command module is there, estimator options that need a
rate get one or are refused, and the default pipeline ships with the package."""

from __future__ import annotations

import importlib.util
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import typer

from loadcomp.commands.analysis import parse_estimators
from loadcomp.commands.cli import COMMAND_MODULES, _register_commands
from loadcomp.processing.estimation import EstimatorConfig
from loadcomp.proto import loadcomp_pb2 as pb
from loadcomp.recording.mcapio import RecordingWriter
from loadcomp.recording.replay import read_metadata
from loadcomp.runtime.config import default_pipeline_text
from tests.helpers import ROOT, loadcomp


def test_every_listed_command_module_exists() -> None:
    for mod in COMMAND_MODULES:
        assert importlib.util.find_spec(f"loadcomp.commands.{mod}") is not None, mod


def test_a_missing_command_module_fails_loudly() -> None:
    with pytest.raises(ModuleNotFoundError, match="loadcomp.commands.no_such_module"):
        _register_commands(("no_such_module",))


def test_an_estimator_that_needs_a_rate_gets_one_or_is_refused(
        capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(typer.Exit) as exc:
        parse_estimators(["harmonic"], rate_source="the recording has no test state")
    assert exc.value.exit_code == 2
    err = " ".join(capsys.readouterr().err.split())
    assert "estimator 'harmonic' needs the compression rate" in err
    assert "-e harmonic:rate_cpm=R" in err and "the recording has no test state" in err

    (got,) = parse_estimators(["harmonic_kf"], rate_cpm=120.0, rate_source="the case X") or []
    assert dict(got.params)["rate_cpm"] == 120.0
    assert "harmonic_kf: rate_cpm 120 from the case X" in capsys.readouterr().err
    (given,) = parse_estimators(["harmonic:rate_cpm=80"], rate_cpm=120.0) or []
    assert dict(given.params)["rate_cpm"] == 80 and capsys.readouterr().err == ""
    known = {"harmonic": EstimatorConfig("harmonic", "harmonic", (), delay_samples=1.5)}
    (kept,) = parse_estimators(["harmonic"], rate_cpm=100.0, rate_source="s", known=known) or []
    assert dict(kept.params)["rate_cpm"] == 100.0 and kept.delay_samples == 1.5
    (diff,) = parse_estimators(["diff"]) or []  # no rate needed: none asked for
    assert diff.params == ()


def test_simulate_takes_the_rate_from_the_case(tmp_path: Path) -> None:
    out = tmp_path / "h.mcap"
    proc = loadcomp("simulate", "--case", "free-50mm-120cpm-5x", "-e", "harmonic", "--out",
                    str(out), "--json")
    assert "harmonic: rate_cpm 120 from the case free-50mm-120cpm-5x" in proc.stderr
    node = json.loads(read_metadata(out)["node"]["json"])
    (est,) = node["estimators"]
    assert est["params"]["rate_cpm"] == 120.0  # not the estimator's default of 100


def test_replay_refuses_a_harmonic_estimator_without_a_rate(tmp_path: Path) -> None:
    src = tmp_path / "poses.mcap"
    w = RecordingWriter(src)
    w.metadata("pipeline", {"config_json": "{}"})
    for i in range(10):
        w.write("cell1/robot/pose", pb.Pose(seq=i, recv_time_ns=i * 4_000_000), i * 4_000_000)
    w.finish()
    proc = loadcomp("replay", str(src), "-e", "harmonic", "--out", str(tmp_path / "o.mcap"),
                    check=False)
    err = " ".join(proc.stderr.split())
    assert proc.returncode == 2 and "estimator 'harmonic' needs the compression rate" in err
    assert "the recording has no estimator with a rate_cpm nor a running test state" in err
    assert not (tmp_path / "o.mcap").exists()


def test_the_packaged_default_pipeline_is_the_repo_file() -> None:
    packaged = ROOT / "loadcomp" / "runtime" / "pipeline.yaml"
    assert packaged.is_symlink() and packaged.samefile(ROOT / "pipeline.yaml")
    assert default_pipeline_text() == (ROOT / "pipeline.yaml").read_text()


@pytest.mark.slow
def test_an_installed_wheel_runs_the_simulated_cell_from_anywhere(tmp_path: Path) -> None:
    """Built and installed like a user would (not editable): `check --sim` and `run --sim` find
    the default pipeline inside the installed package, from a folder with no pipeline.yaml."""
    src = tmp_path / "src"
    src.mkdir()
    for name in ("pyproject.toml", "README.md", "pipeline.yaml", "cell1.calibration.yaml"):
        shutil.copy2(ROOT / name, src / name)
    ignore = shutil.ignore_patterns("__pycache__", "*.egg-info")
    for pkg in ("loadcomp", "services"):
        shutil.copytree(ROOT / pkg, src / pkg, symlinks=True, ignore=ignore)
    pip = [sys.executable, "-m", "pip", "--disable-pip-version-check", "-q"]
    subprocess.run([*pip, "wheel", "--no-build-isolation", "--no-deps", "-w", str(tmp_path / "w"),
                    str(src)], check=True, capture_output=True, timeout=300)
    (wheel,) = (tmp_path / "w").glob("loadcomp-*.whl")
    site = tmp_path / "site"
    subprocess.run([*pip, "install", "--no-deps", "--target", str(site), str(wheel)],
                   check=True, capture_output=True, timeout=300)
    shutil.rmtree(src)  # nothing of the source tree is left to find
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    env = {**os.environ, "PYTHONPATH": str(site)}

    def cli(*args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run([sys.executable, "-m", "loadcomp.commands.cli", *args], cwd=elsewhere,
                              env=env, capture_output=True, text=True, timeout=120)

    where = subprocess.run([sys.executable, "-c", "import loadcomp; print(loadcomp.__file__)"],
                           cwd=elsewhere, env=env, capture_output=True, text=True, check=True)
    assert where.stdout.startswith(str(site))
    check = cli("check", "--sim")
    assert check.returncode == 0, check.stderr
    installed = site / "loadcomp" / "runtime" / "pipeline.yaml"
    assert check.stderr.startswith(f"{installed}: valid; services: router, robot_sim")
    assert installed.read_text() == (ROOT / "pipeline.yaml").read_text()
    calibration = installed.with_name("cell1.calibration.yaml")  # the file it names, beside it
    assert calibration.read_text() == (ROOT / "cell1.calibration.yaml").read_text()
    run = cli("run", "--sim", "--only", "no_such_service")  # loads the pipeline, starts nothing
    assert run.returncode == 2 and "--only: unknown service(s) ['no_such_service']" in run.stderr
    both = cli("run", "--sim", "--config", "x.yaml")
    assert both.returncode == 2 and "--sim and --config exclude each other" in both.stderr
    none = cli("run")
    assert none.returncode == 2 and "--sim for the simulated cell" in " ".join(none.stderr.split())


def test_the_offline_commands_outside_a_cell_folder_take_the_shipped_default_pipeline(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """`loadcomp simulate`, `campaign`, `diagnose` run where there is no ./pipeline.yaml: the
    default pipeline with its calibration file, as `run --sim` has it — a bare configuration
    would simulate an uncalibrated compensator (0.8 kgf off in the uncompensated peak)."""
    from loadcomp.commands.analysis import _config
    from loadcomp.commands.pipeline import parse_pipeline
    from loadcomp.runtime.config import default_pipeline_data

    monkeypatch.chdir(tmp_path)
    cfg = _config(None)
    assert cfg.compensator.calibration is not None
    assert cfg.compensator.calibration.name == "cell1.calibration.yaml"
    assert cfg.model_dump() == parse_pipeline(default_pipeline_data()).model_dump()
