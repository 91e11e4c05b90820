"""import-ref: the interferometer's own export aligned to the run's EGM stream and written as
ref/depth into a copy of the run; bad files are clear errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from loadcomp.analysis.simulate import case_session, simulate
from loadcomp.processing.settings import NodeSettings
from loadcomp.proto import loadcomp_pb2 as pb
from loadcomp.recording.import_ref import (
    ImportRefError,
    import_ref,
    read_ids_export,
    write_ids_export,
)
from loadcomp.recording.stored import iter_recorded, read_metadata
from loadcomp.runtime.config import PipelineConfig
from loadcomp.runtime.topics import REF_DEPTH, relative
from tests.helpers import loadcomp

CFG = PipelineConfig.model_validate({})


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("ref") / "run.mcap"
    simulate(case_session("TA22-50mm-120cpm-8x", 4, CFG), CFG, NodeSettings.from_config(CFG),
             output=out)
    return out


def _depth(path: Path) -> list[pb.RefDepth]:
    return [pb.RefDepth.FromString(r.data) for r in iter_recorded(path)
            if relative(r.topic) == REF_DEPTH]


def _export_of(run: Path, dst: Path, skip: int = 0) -> tuple[list[pb.RefDepth], float]:
    """What the lab's software would export of the simulated interferometer (its own clock,
    started ``skip`` samples before what it exports)."""
    ref = sorted(_depth(run), key=lambda m: m.seq)[skip:]
    interval_us = (ref[1].source_time_ns - ref[0].source_time_ns) / 1e3
    heads = np.array([[m.head_a_mm, m.head_b_mm] for m in ref])
    write_ids_export(dst, interval_us, heads)
    return ref, interval_us


def test_the_export_lands_on_the_run_where_the_instrument_took_it(run: Path,
                                                                  tmp_path: Path) -> None:
    ref, _ = _export_of(run, tmp_path / "ids.csv", skip=137)
    exp = read_ids_export(tmp_path / "ids.csv")
    assert exp.heads_mm.shape == (len(ref), 2)
    assert exp.heads_mm[5, 0] == pytest.approx(ref[5].head_a_mm, abs=1e-6)  # pm rounding
    with pytest.raises(ImportRefError, match="already has"):
        import_ref(tmp_path / "ids.csv", run, tmp_path / "out.mcap")
    size = run.stat().st_size
    dst, al = import_ref(tmp_path / "ids.csv", run, tmp_path / "out.mcap", replace=True)
    assert run.stat().st_size == size  # the input is never modified
    got = _depth(dst)
    assert len(got) == len(ref)
    # where it landed vs when the host received the original samples: the link's latency only
    err_ms = (np.array([m.recv_time_ns for m in got]) -
              np.array([m.recv_time_ns for m in ref])) / 1e6
    assert -15.0 < float(np.median(err_ms)) < 2.0, np.median(err_ms)
    assert al.scale == pytest.approx(1.0, abs=0.05) and al.correlation > 0.99
    assert al.residual_mm < 1.5  # the arm's bending: the tool is not where the EGM says
    assert abs(al.drift_ns) < 30_000_000  # an indicator (the arm's dynamics move it too)
    np.testing.assert_allclose([m.displacement_mm for m in got],
                               [m.displacement_mm for m in ref], atol=1e-6)
    assert "import_ref" in read_metadata(dst) and "pipeline" in read_metadata(dst)
    others_in = sum(1 for r in iter_recorded(run) if relative(r.topic) != REF_DEPTH)
    others_out = sum(1 for r in iter_recorded(dst) if relative(r.topic) != REF_DEPTH)
    assert others_in == others_out


def test_cli_reports_the_alignment_and_refuses_bad_files(run: Path, tmp_path: Path) -> None:
    _export_of(run, tmp_path / "ids.csv")
    out = loadcomp("import-ref", str(tmp_path / "ids.csv"), "--into", str(run), "--out",
                   str(tmp_path / "o.mcap"), "--replace", "--json")
    rep = json.loads(out.stdout)
    assert rep["output"] == str(tmp_path / "o.mcap") and rep["residual_mm"] < 1.5
    bad = tmp_path / "bad.csv"
    cases = {
        "Date: x\nSampleInterval: 100\nSampleCount: 2\n1;2\n3;4\n": "Channels",
        "Channels: 1\nSampleInterval: 100\nSampleCount: 3\n1\n2\n": "2 data rows",
        "Channels: 1\nSampleInterval: 100\nSampleCount: 2\nAxis 0 [pm]\n1,5\n2,5\n":
            "1 column titles for 2 data columns",
        "Channels: 1\nSampleInterval: 100\nSampleCount: 2\nAxis 0 [pm]\n1;x\n2;y\n": "not numbers",
        "Channels: 1\nSampleInterval: 100\nSampleCount: 2\nAxis 0 [ft]\n1\n2\n": "unknown unit",
    }
    for text, msg in cases.items():
        bad.write_text(text)
        with pytest.raises(ImportRefError, match=msg):
            read_ids_export(bad)
    proc = loadcomp("import-ref", str(bad), "--into", str(run), check=False)
    assert proc.returncode == 1 and "unknown unit" in proc.stderr
    with pytest.raises(ImportRefError, match="must not be the input"):
        import_ref(tmp_path / "ids.csv", run, run)
