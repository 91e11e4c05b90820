"""Blindness: the compensator never sees the physics; its default calibration is measured."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest
import yaml

from loadcomp.analysis.lab import static_calibration
from loadcomp.runtime.calibration_file import load_calibration
from loadcomp.sim import CellParams, cell_params
from loadcomp.sim.params import CellParams as _CellParams

ROOT = Path(__file__).resolve().parents[2]
PROVENANCE = ("§", "Table", "fitted", "Fitted", "assumed", "Assumed", "User setting", "manual",
              "datasheet", "real-cell.md", "netftapi2.xml", "IDS3010", "Phidgets", "ATI",
              "abb_libegm", "Numerical")


@pytest.mark.parametrize("layer", ["loadcomp/processing", "services/estimator.py",
                                   "services/compensator.py"])
def test_no_processing_module_imports_the_physics(layer: str) -> None:
    path = ROOT / layer
    files = sorted(path.rglob("*.py")) if path.is_dir() else [path]
    assert files
    for f in files:
        tree = ast.parse(f.read_text())
        for node in ast.walk(tree):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            for n in names:
                assert not n.startswith("loadcomp.sim"), f"{f} imports {n}"


def test_the_default_calibration_is_the_simulated_cells_static_tests() -> None:
    """pipeline.yaml names its calibration file and holds no static figures of its own; the
    file's gain and deflection table are what the lab's static tests give on the simulated cell
    (lab.static_calibration), not values copied from sim: (the whole file is regenerated and
    compared in tests/calibration/test_calibration_file.py)."""
    cfg = yaml.safe_load((ROOT / "pipeline.yaml").read_text())
    comp = cfg["compensator"]
    assert comp["calibration"] == "cell1.calibration.yaml"
    assert not {"gain", "compliance_table", "compliance_mm_per_kgf"} & set(comp)
    shipped = load_calibration(ROOT / comp["calibration"])
    cal = static_calibration(cell_params(cfg["sim"]))
    assert shipped.loadcell.gain == pytest.approx(cal.gain, abs=5e-5)
    table = shipped.compliance_table
    assert len(table) == len(cal.table)
    for (f, d), (f2, d2) in zip(table, cal.table, strict=True):
        assert f == pytest.approx(f2, abs=0.5) and d == pytest.approx(d2, abs=5e-4)


def test_every_sim_parameter_says_where_its_value_comes_from() -> None:
    for name, field in _CellParams.model_fields.items():
        if name in ("seed", "procedure"):
            continue
        desc = field.description or ""
        assert any(k in desc for k in PROVENANCE), f"sim.{name}: no provenance in {desc!r}"


def test_defaults_validate() -> None:
    assert CellParams().model_dump()["tool_mass_kg"] > 0
