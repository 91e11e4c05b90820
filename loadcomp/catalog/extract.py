"""What the catalog keeps of a recording, read from the file alone.

- **The file**: size and sha256 of its bytes (its identity: adding it again changes nothing);
  an unfinished file (SIGKILLed recorder, power loss) is read through
  :func:`loadcomp.recording.recover.recover` into a temporary file, and what ``recover`` said is
  kept with it.
- **Runs** (:func:`run_segments`): a run is the span of ``TestState`` from ``running`` rising
  (its ``run_id``) to ``running`` falling while the controller is reachable; its steps are the
  (step, depth mm, rate cpm, count) the controller announced while it ran. A file holding
  several runs gets its peaks split by time (:func:`split_peaks`). The session file of a
  ``recorder.split_runs`` recording has the TestStates but not the data: its runs are catalogued
  from their own files.
- **Figures**: :mod:`loadcomp.analysis.report` is the one source, called as a black box
  (:func:`results_of`): the whole run (what ``loadcomp report --json`` gives for the file) and
  each step alone, per stream, against ``peaks.tolerance_kgf`` of the recorded pipeline.
- **Calibration** (:func:`calibration_of`), **test object** (:func:`object_under_test`) and the
  estimators come from the pipeline recorded in the file's ``pipeline`` metadata.
"""

from __future__ import annotations

import hashlib
import json
import subprocess
import tempfile
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from loadcomp.catalog.schema import UNCOMPENSATED, exclusion_reason
from loadcomp.processing.free_air import FreeAirReference, Motions
from loadcomp.proto import loadcomp_pb2 as pb
from loadcomp.runtime.config import PipelineConfig
from loadcomp.runtime.topics import TEST_STATE, relative

MAGIC = b"\x89MCAP0\r\n"
REPORT_STREAM_KEYS = ("n", "mean_dev_n", "mean_dev_kgf", "mean_dev_pct", "u95_n", "u95_kgf",
                      "max_abs_dev_kgf", "mean_reference_n", "pass", "pass_guarded", "causal",
                      "free_air")
"""Keys of one stream in ``Report.to_dict()`` that have their own column; others are kept as
JSON (``extra_json``) and given back unchanged."""


# --------------------------------------------------------------------------- facts
@dataclass(frozen=True)
class RecordingFacts:
    path: str
    name: str
    size_bytes: int
    sha256: str
    role: str  # session | run | simulated | replay | unknown
    library: str
    damaged: bool
    recover: dict[str, Any] | None  # recover's report (to_dict + lines), or its error


@dataclass(frozen=True)
class CalibrationFacts:
    sha256: str
    provenance: str
    file: str | None
    file_sha256: str | None
    content: dict[str, Any]


@dataclass(frozen=True)
class StepFacts:
    step: int
    depth_mm: float
    rate_cpm: float
    count: int
    start_ns: int
    end_ns: int | None


@dataclass(frozen=True)
class ResultFacts:
    step: int | None  # None: the whole run
    stream: str  # estimator name or UNCOMPENSATED
    summary: dict[str, Any]  # the report's dict of this stream
    excluded: int
    excluded_reasons: dict[str, int]


@dataclass
class RunFacts:
    run_id: str
    cell: str
    start_ns: int
    end_ns: int | None
    ended: bool
    origin: str  # live | simulated | replay
    test_object: str | None
    software_version: str
    estimators: list[dict[str, Any]]
    calibration: CalibrationFacts | None
    tolerance_kgf: float
    passed: bool | None
    config_json: str | None
    report_extra: dict[str, Any]
    steps: list[StepFacts]
    results: list[ResultFacts]
    peaks: dict[str, list[pb.Peak]]


@dataclass
class RecordingEntry:
    recording: RecordingFacts
    runs: list[RunFacts] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


# --------------------------------------------------------------------------- the file
def file_digest(path: str | Path) -> tuple[str, int]:
    """(sha256 hex, size in bytes) of a file's content."""
    h = hashlib.sha256()
    size = 0
    with open(path, "rb") as f:
        while block := f.read(1 << 20):
            h.update(block)
            size += len(block)
    return h.hexdigest(), size


def is_finished(path: str | Path) -> bool:
    """The file ends with its footer and magic and its summary reads."""
    from mcap.reader import make_reader

    try:
        with open(path, "rb") as f:
            f.seek(0, 2)
            if f.tell() < 2 * len(MAGIC):
                return False
            f.seek(-len(MAGIC), 2)
            if f.read(len(MAGIC)) != MAGIC:
                return False
            f.seek(0)
            return make_reader(f).get_summary() is not None
    except Exception:  # noqa: BLE001 - any failure to read the summary: not finished
        return False


@cache
def software_version() -> str:
    """``loadcomp`` version, with the git commit when run from a checkout (``0.1.0+g5577801``)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        v = version("loadcomp")
    except PackageNotFoundError:
        v = "unknown"
    try:
        out = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                             text=True, timeout=5, cwd=Path(__file__).resolve().parent)
        if out.returncode == 0 and out.stdout.strip():
            v += f"+g{out.stdout.strip()}"
    except (OSError, subprocess.SubprocessError):
        pass
    return v


UNKNOWN_VERSION = "unknown"


def read_recording(path: str | Path, *, digest: tuple[str, int] | None = None,
                   live: bool = False) -> RecordingEntry:
    """Everything the catalog keeps of one file (module docstring). Raises OSError when the
    file cannot be read at all.

    ``live``: the file was just recorded by this software (``loadcomp run``), so its version
    is this one; otherwise the version is what the recording says, else ``unknown`` (the
    cataloguing version is kept apart, ``recordings.added_by``)."""
    p = Path(path)
    sha, size = digest if digest is not None else file_digest(p)
    if is_finished(p):
        return _entry(p, p, sha, size, damaged=False, recover_info=None, live=live)
    from loadcomp.recording.recover import RecoverError, recover

    with tempfile.TemporaryDirectory(prefix="loadcomp-catalog-") as tmp:
        out = Path(tmp) / p.name
        try:
            rep = recover(p, out)
        except RecoverError as err:
            facts = RecordingFacts(str(p.resolve()), p.name, size, sha, "unknown", "", True,
                                   {"error": str(err)})
            return RecordingEntry(facts, [], [f"unreadable: {err}"])
        info: dict[str, Any] = {**rep.to_dict(), "lines": rep.lines()}
        info.pop("output", None)  # a temporary file
        entry = _entry(out, p, sha, size, damaged=True, recover_info=info, live=live)
        entry.notes.insert(0, "damaged: read through recover (" + "; ".join(
            line for line in rep.lines() if line.startswith("lost")) + ")")
        return entry


def _entry(readable: Path, original: Path, sha: str, size: int, *, damaged: bool,
           recover_info: dict[str, Any] | None, live: bool) -> RecordingEntry:
    from loadcomp.recording.stored import read_metadata

    meta = read_metadata(readable)
    cfg_json = meta.get("pipeline", {}).get("config_json")
    cfg = _config(cfg_json)
    role = origin = "live"
    if "replay" in meta:
        role = origin = "replay"
    elif "simulate" in meta:
        role, origin = "simulated", "simulated"
    else:
        role = meta.get("recording", {}).get("role", "unknown") or "unknown"
    facts = RecordingFacts(str(original.resolve()), original.name, size, sha, role,
                           _library(readable), damaged, recover_info)
    entry = RecordingEntry(facts)
    if role == "session" and cfg is not None and cfg.recorder.split_runs:
        entry.notes.append("session file of a split recording: its runs are in their own files")
        return entry
    states = _test_states(readable)
    peaks = _peaks(readable)
    segments = run_segments(states)
    if not segments and any(peaks.values()):  # no TestState: the file is one run
        times = [p.time_ns or p.recv_time_ns for lst in peaks.values() for p in lst]
        segments = [Segment(original.stem, min(times), max(times), False, [])]
    if not segments:
        entry.notes.append("no test run in it (no TestState with running set)")
        return entry
    cell = cfg.cell if cfg is not None else _cell_of(readable)
    calibration = calibration_of(json.loads(cfg_json)) if cfg_json else None
    tol = cfg.peaks.tolerance_kgf if cfg is not None else 0.4
    u_rel = cfg.peaks.reference_u_rel if cfg is not None else 0.0
    free_air = _free_air_reference(meta, entry)
    motions = [(m.recv_time_ns, m.depth_mm, m.rate_cpm) for m in states if m.running]
    for seg, seg_peaks in zip(segments, split_peaks(peaks, segments), strict=True):
        extra, results = _results(seg_peaks, str(original), tol, u_rel, free_air, motions,
                                  entry)
        entry.runs.append(RunFacts(
            run_id=seg.run_id, cell=cell, start_ns=seg.start_ns, end_ns=seg.end_ns,
            ended=seg.ended, origin=origin, test_object=object_under_test(cfg),
            software_version=meta.get("recording", {}).get("software_version")
            or (software_version() if live else UNKNOWN_VERSION),
            estimators=_estimators(cfg), calibration=calibration, tolerance_kgf=tol,
            passed=verdict(results), config_json=cfg_json, report_extra=extra,
            steps=seg.steps, results=results, peaks=seg_peaks))
    return entry


def _config(cfg_json: str | None) -> PipelineConfig | None:
    if not cfg_json:
        return None
    try:
        return PipelineConfig.model_validate_json(cfg_json)
    except ValidationError:  # an older or newer pipeline schema: keep the JSON only
        return None


def _library(path: Path) -> str:
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        return make_reader(f).get_header().library


def _channels(path: Path) -> list[str]:
    from loadcomp.recording.stored import topics_of

    return topics_of(path)


def _cell_of(path: Path) -> str:
    topics = _channels(path)
    return topics[0].split("/", 1)[0] if topics else ""


def _free_air_reference(meta: dict[str, dict[str, str]], entry: RecordingEntry
                        ) -> FreeAirReference | None:
    """The free-air reference the run had (``peaks.free_air_reference``, recorded with it), as
    ``loadcomp report`` applies it; None (and a note) when its record is unreadable."""
    from loadcomp.recording.reading import settings_from_metadata

    try:
        return settings_from_metadata(meta).free_air_reference
    except (ValueError, KeyError, TypeError) as e:  # pydantic's ValidationError is a ValueError
        entry.notes.append(f"free-air reference not applied: {e}")
        return None


def _results(peaks: Mapping[str, Sequence[pb.Peak]], source: str, tol: float, u_rel: float,
             free_air: FreeAirReference | None, motions: Motions, entry: RecordingEntry
             ) -> tuple[dict[str, Any], list[ResultFacts]]:
    """:func:`results_of`, less the run's free-air reference when it had one (as measured, and
    a note, when the reference lacks one of the run's motions)."""
    from loadcomp.analysis.report import FreeAirMismatch

    try:
        return results_of(peaks, source=source, tolerance_kgf=tol, reference_u_rel=u_rel,
                          free_air=free_air, motions=motions)
    except FreeAirMismatch as e:
        entry.notes.append(f"results as measured: {e}")
        return results_of(peaks, source=source, tolerance_kgf=tol, reference_u_rel=u_rel)


def _test_states(path: Path) -> list[pb.TestState]:
    from loadcomp.recording.reading import decode
    from loadcomp.recording.stored import iter_recorded

    topics = [t for t in _channels(path) if relative(t) == TEST_STATE]
    if not topics:
        return []
    out = decode(iter_recorded(path, topics))
    return sorted((m for m in out if isinstance(m, pb.TestState)),
                  key=lambda m: m.recv_time_ns)


def _peaks(path: Path) -> dict[str, list[pb.Peak]]:
    from loadcomp.analysis.report import peaks_from_forces, read_peaks

    peaks = read_peaks(path)
    return peaks if any(peaks.values()) else peaks_from_forces(path)


def _estimators(cfg: PipelineConfig | None) -> list[dict[str, Any]]:
    if cfg is None:
        return []
    return [e.model_dump(mode="json") for e in cfg.estimator.estimators]


# --------------------------------------------------------------------------- runs
@dataclass
class Segment:
    run_id: str
    start_ns: int
    end_ns: int | None
    ended: bool
    steps: list[StepFacts]


def run_segments(states: Iterable[pb.TestState]) -> list[Segment]:
    """The runs of a TestState stream in time order (module docstring). A state whose
    controller was unreachable says nothing (its values are the last good ones)."""
    out: list[Segment] = []
    cur: Segment | None = None
    last = 0
    for s in states:
        if not s.reachable:
            continue
        t = int(s.recv_time_ns)
        if s.running:
            if cur is None or (s.run_id and s.run_id != cur.run_id):
                if cur is not None:
                    _close(cur, t, ended=False)
                    out.append(cur)
                cur = Segment(s.run_id, t, None, False, [])
            if s.step >= 0 and (not cur.steps or cur.steps[-1].step != s.step):
                if cur.steps:
                    cur.steps[-1] = _end_step(cur.steps[-1], t)
                cur.steps.append(StepFacts(int(s.step), float(s.depth_mm), float(s.rate_cpm),
                                           int(s.count), t, None))
            last = t
        elif cur is not None:
            _close(cur, t, ended=True)
            out.append(cur)
            cur = None
    if cur is not None:
        _close(cur, last, ended=False)
        out.append(cur)
    return out


def _end_step(st: StepFacts, t: int) -> StepFacts:
    return StepFacts(st.step, st.depth_mm, st.rate_cpm, st.count, st.start_ns, t)


def _close(seg: Segment, t: int, *, ended: bool) -> None:
    seg.end_ns, seg.ended = t, ended
    if seg.steps and seg.steps[-1].end_ns is None:
        seg.steps[-1] = _end_step(seg.steps[-1], t)


def split_peaks(peaks: Mapping[str, Sequence[pb.Peak]], segments: Sequence[Segment]
                ) -> list[dict[str, list[pb.Peak]]]:
    """Each run's peaks: all of them for a single run, else those whose time falls in the run
    (a peak before the first run goes to the first)."""
    if len(segments) == 1:
        return [{k: list(v) for k, v in peaks.items()}]
    out: list[dict[str, list[pb.Peak]]] = [{k: [] for k in peaks} for _ in segments]
    starts = [s.start_ns for s in segments]
    for name, lst in peaks.items():
        for p in lst:
            t = p.time_ns or p.recv_time_ns
            i = max((j for j, s in enumerate(starts) if s <= t), default=0)
            out[i][name].append(p)
    return out


# --------------------------------------------------------------------------- figures
def results_of(peaks: Mapping[str, Sequence[pb.Peak]], *, source: str, tolerance_kgf: float,
               reference_u_rel: float, free_air: FreeAirReference | None = None,
               motions: Motions = ()) -> tuple[dict[str, Any], list[ResultFacts]]:
    """The report of the whole run and of each step (``build_report`` of the peaks, less
    ``free_air`` with the run's ``motions`` when given), as (top-level report keys without a
    column, one ResultFacts per step and stream)."""
    from loadcomp.analysis.report import build_report

    def one(subset: Mapping[str, Sequence[pb.Peak]], step: int | None
            ) -> tuple[dict[str, Any], list[ResultFacts]]:
        d = build_report(subset, source=source, tolerance_kgf=tolerance_kgf,
                         reference_u_rel=reference_u_rel, free_air=free_air,
                         motions=motions).to_dict()
        streams = {UNCOMPENSATED: d.pop("uncompensated"), **d.pop("estimators")}
        raw_from = _raw_source(subset)
        res = []
        for name, s in streams.items():
            reasons = _reasons(subset.get(raw_from if name == UNCOMPENSATED else name, []))
            excl = s.get("excluded")
            res.append(ResultFacts(step, name, s, int(excl) if isinstance(excl, int)
                                   else sum(reasons.values()),
                                   s.get("excluded_reasons") or reasons))
        return d, res

    top, results = one(peaks, None)
    steps = sorted({p.step for lst in peaks.values() for p in lst if p.step >= 0})
    for st in steps:  # a compression before the first step was announced is in none
        results += one({k: [p for p in v if p.step == st] for k, v in peaks.items()}, st)[1]
    top.pop("source", None)
    top.pop("tolerance_kgf", None)
    return top, results


def _raw_source(peaks: Mapping[str, Sequence[pb.Peak]]) -> str:
    """The stream whose raw peaks the report's uncompensated row uses (the first with the most
    compressions in the statistic)."""
    best, n = "", -1
    for name, lst in peaks.items():
        k = sum(1 for p in lst if exclusion_reason(p.counted, p.HasField("reference_force_n"))
                is None)
        if k > n:
            best, n = name, k
    return best


def _reasons(lst: Iterable[pb.Peak]) -> dict[str, int]:
    out: dict[str, int] = {}
    for p in lst:
        why = exclusion_reason(p.counted, p.HasField("reference_force_n"))
        if why is not None:
            out[why] = out.get(why, 0) + 1
    return dict(sorted(out.items()))


def verdict(results: Iterable[ResultFacts]) -> bool | None:
    """Every estimator passes in every step (and overall): True; any fails: False; no
    estimator has counted compressions: None. The uncompensated stream is the baseline."""
    flags = [r.summary.get("pass") for r in results if r.stream != UNCOMPENSATED]
    flags = [f for f in flags if f is not None]
    return None if not flags else all(flags)


# --------------------------------------------------------------------------- settings
CALIBRATION_KEYS = ("gain", "offset_n", "calibration_csv", "loadcell_filter_hz",
                    "loadcell_rate_hz", "compliance_mm_per_kgf", "compliance_table")


def calibration_of(config: Mapping[str, Any]) -> CalibrationFacts:
    """The static calibration in the recorded pipeline (``compensator``): its figures, the file
    it came from (``calibration_csv``) with that file's sha256 now, if it is still there."""
    comp = dict(config.get("compensator") or {})
    content = {k: comp[k] for k in CALIBRATION_KEYS if k in comp}
    file = comp.get("calibration_csv")
    file_sha: str | None = None
    if file:
        try:
            file_sha = file_digest(file)[0]
        except OSError:
            file_sha = None
        provenance = f"compensator.calibration_csv: {file} (loadcomp spring-rate)"
    else:
        given = [k for k in ("gain", "offset_n", "compliance_table", "compliance_mm_per_kgf")
                 if comp.get(k) not in (None, 0.0, 1.0, [])]
        provenance = ("pipeline compensator: " + ", ".join(given)) if given else \
            "pipeline compensator defaults (no static calibration)"
    canon = json.dumps({"content": content, "file_sha256": file_sha}, sort_keys=True)
    return CalibrationFacts(hashlib.sha256(canon.encode()).hexdigest(), provenance, file,
                            file_sha, content)


def object_under_test(cfg: PipelineConfig | None) -> str | None:
    """``catalog.test_object``, else the simulated cell's object when the simulators ran."""
    if cfg is None:
        return None
    if cfg.catalog.test_object:
        return cfg.catalog.test_object
    if cfg.sim and any(cfg.services[n].enabled for n in ("robot_sim", "netft_sim")):
        from loadcomp.sim.params import CellParams

        obj = cfg.sim.get("test_object", CellParams.model_fields["test_object"].default)
        return str(obj) if obj is not None else None
    return None


__all__ = ["CalibrationFacts", "RecordingEntry", "RecordingFacts", "ResultFacts", "RunFacts",
           "Segment", "StepFacts", "calibration_of", "file_digest", "is_finished",
           "read_recording", "results_of", "run_segments", "software_version", "split_peaks",
           "object_under_test", "verdict"]
