"""Reading and writing the catalog: :class:`Catalog`.

``add`` is idempotent by the recording's sha256 (and, within it, the run id): the recording row,
its runs, steps, results and peaks go in one transaction, and a recording already there (added
before, or by another writer a moment ago: the unique index decides) changes nothing. The
calibration is shared by content hash; two writers inserting the same one at once both end up
with the one row (insert … on conflict do nothing, then select).

Queries return plain dicts (:func:`run_summary`, :func:`run_detail`) so the commands, the JSON
output, the exports and the HTML report all show the same fields.
"""

from __future__ import annotations

import json
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import sqlalchemy as sa
from sqlalchemy.dialects import postgresql, sqlite
from sqlalchemy.engine import URL, Engine
from sqlalchemy.orm import Session

from loadcomp.catalog.db import CatalogError, ensure_schema, make_engine
from loadcomp.catalog.extract import (
    REPORT_STREAM_KEYS,
    CalibrationFacts,
    RecordingEntry,
    RunFacts,
    file_digest,
    read_recording,
    software_version,
)
from loadcomp.catalog.schema import (
    UNCOMPENSATED,
    Calibration,
    PeakRow,
    Recording,
    Result,
    Run,
    Step,
    exclusion_reason,
)

_COLUMN_OF = {"pass": "passed", "pass_guarded": "passed_guarded"}


@dataclass(frozen=True)
class AddResult:
    path: str
    recording_id: int
    added: bool  # False: the recording was already catalogued (nothing changed)
    runs: list[str]
    damaged: bool
    notes: list[str]


@dataclass(frozen=True)
class RunFilter:
    since_ns: int | None = None
    until_ns: int | None = None
    cell: str | None = None
    test_object: str | None = None
    failed: bool = False
    rate_cpm: float | None = None  # a step at this rate (±0.5 cpm)
    depth_mm: float | None = None  # a step at this depth (±0.5 mm)


def iso(ns: int | None) -> str | None:
    """UTC ISO 8601 of epoch ns (second resolution, ``Z``)."""
    if ns is None:
        return None
    return datetime.fromtimestamp(ns / 1e9, UTC).strftime("%Y-%m-%dT%H:%M:%SZ")


class Catalog:
    """The catalog at one URL (schema checked, or created when the database is empty)."""

    def __init__(self, engine: Engine, *, create: bool = True) -> None:
        self.engine = engine
        ensure_schema(engine, create=create)

    @classmethod
    def open(cls, url: URL, *, create: bool = True) -> Catalog:
        """The catalog at ``url``; ``create=False``: one that is not there is an error (a
        command that only reads leaves no empty file behind)."""
        if (not create and url.get_backend_name() == "sqlite" and url.database
                and url.database != ":memory:" and not Path(url.database).exists()):
            raise CatalogError(f"no catalog at {url.database} yet: runs enter it when "
                               "`loadcomp run` ends, or with `loadcomp catalog add FILE`")
        return cls(make_engine(url), create=create)

    def close(self) -> None:
        self.engine.dispose()

    def __enter__(self) -> Catalog:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- writing ----------------------------------------------------------------------------------
    def known(self, sha256: str) -> Recording | None:
        with Session(self.engine) as s:
            return s.scalars(sa.select(Recording).where(Recording.sha256 == sha256)).first()

    def add_file(self, path: str | Path, *, live: bool = False) -> AddResult:
        """Catalogue one recording (idempotent); OSError if it cannot be read. ``live``: it
        was just recorded by this software (see :func:`read_recording`)."""
        sha, size = file_digest(path)
        rec = self.known(sha)
        if rec is not None:
            return self._existing(str(path), rec)
        return self.add(read_recording(path, digest=(sha, size), live=live))

    def _existing(self, path: str, rec: Recording) -> AddResult:
        with Session(self.engine) as s:
            runs = list(s.scalars(sa.select(Run.run_id).where(Run.recording_id == rec.id)))
        return AddResult(path, rec.id, False, runs, rec.damaged, [])

    def add(self, entry: RecordingEntry) -> AddResult:
        f = entry.recording
        with self.engine.connect() as conn:  # one transaction: all of it or nothing
            rid = conn.execute(_insert_ignore(conn, Recording, ["sha256"], [{
                "sha256": f.sha256, "path": f.path, "name": f.name, "size_bytes": f.size_bytes,
                "role": f.role, "library": f.library, "damaged": f.damaged,
                "recover_json": None if f.recover is None else json.dumps(f.recover),
                "added_ns": time.time_ns(), "added_by": software_version(),
            }]).returning(Recording.id)).scalar()
            if rid is None:  # there already (another writer, a moment ago)
                conn.rollback()
                rec = self.known(f.sha256)
                assert rec is not None
                return self._existing(f.path, rec)
            for run in entry.runs:
                _insert_run(conn, rid, run)
            conn.commit()
        return AddResult(f.path, rid, True, [r.run_id for r in entry.runs], f.damaged,
                         entry.notes)

    def set_path(self, recording_id: int, path: str) -> None:
        """Where a catalogued recording is now (``catalog rebuild`` after files moved)."""
        with self.engine.begin() as conn:
            conn.execute(sa.update(Recording).where(Recording.id == recording_id)
                         .values(path=path))

    # -- reading ----------------------------------------------------------------------------------
    def runs(self, f: RunFilter | None = None) -> list[dict[str, Any]]:
        """Run summaries, oldest first."""
        f = f or RunFilter()
        q = sa.select(Run, Recording).join(Recording, Run.recording_id == Recording.id)
        if f.since_ns is not None:
            q = q.where(Run.start_ns >= f.since_ns)
        if f.until_ns is not None:
            q = q.where(Run.start_ns < f.until_ns)
        if f.cell:
            q = q.where(Run.cell == f.cell)
        if f.test_object:
            q = q.where(sa.func.lower(Run.test_object) == f.test_object.lower())
        if f.failed:
            q = q.where(Run.passed.is_(False))
        if f.rate_cpm is not None:
            q = q.where(sa.exists().where(Step.run_pk == Run.id,
                                          sa.func.abs(Step.rate_cpm - f.rate_cpm) <= 0.5))
        if f.depth_mm is not None:
            q = q.where(sa.exists().where(Step.run_pk == Run.id,
                                          sa.func.abs(Step.depth_mm - f.depth_mm) <= 0.5))
        q = q.order_by(Run.start_ns, Run.id)
        with Session(self.engine) as s:
            rows = s.execute(q).all()
            pooled = _pooled_results(s, [r.id for r, _ in rows])
            steps = _steps(s, [r.id for r, _ in rows])
            return [run_summary(r, rec, pooled.get(r.id, []), steps.get(r.id, []))
                    for r, rec in rows]

    def find(self, key: str) -> int:
        """Catalog id of a run given its run id, its catalog id (``12`` or ``#12``), or a
        unique prefix of its run id; CatalogError otherwise."""
        with Session(self.engine) as s:
            k = key.lstrip("#")
            if k.isdigit() and s.get(Run, int(k)) is not None:
                return int(k)
            ids = list(s.scalars(sa.select(Run.id).where(Run.run_id == key)))
            if not ids:
                ids = list(s.scalars(sa.select(Run.id).where(Run.run_id.startswith(key))))
            if len(ids) == 1:
                return ids[0]
            if not ids:
                raise CatalogError(f"no run {key!r} in the catalog (see `loadcomp runs`)")
            raise CatalogError(f"{len(ids)} runs match {key!r} (catalog ids "
                               f"{', '.join(f'#{i}' for i in ids)}): give the catalog id")

    def detail(self, run_pk: int) -> dict[str, Any]:
        """Everything about one run (summary, steps with their tables, calibration, recording,
        what recover said)."""
        with Session(self.engine) as s:
            run = s.get(Run, run_pk)
            if run is None:
                raise CatalogError(f"no run #{run_pk} in the catalog")
            rec = s.get(Recording, run.recording_id)
            assert rec is not None
            results = list(s.scalars(sa.select(Result).where(Result.run_pk == run_pk)
                                     .order_by(Result.id)))
            steps = _steps(s, [run_pk]).get(run_pk, [])
            d = run_summary(run, rec, [r for r in results if r.step is None], steps)
            cal = s.get(Calibration, run.calibration_id) if run.calibration_id else None
            d["calibration"] = None if cal is None else {
                "provenance": cal.provenance, "file": cal.file, "file_sha256": cal.file_sha256,
                "sha256": cal.sha256, "values": json.loads(cal.content_json)}
            d["estimators"] = json.loads(run.estimators_json)
            d["software_version"] = run.software_version
            d["recording"]["recover"] = (None if rec.recover_json is None
                                         else json.loads(rec.recover_json))
            d["recording"]["library"] = rec.library
            d["recording"]["added_by"] = rec.added_by
            for st in d["procedure"]:
                st["results"] = [result_dict(r) for r in results if r.step == st["step"]]
            d["results"] = [result_dict(r) for r in results if r.step is None]
            d["compressions"] = s.scalar(sa.select(sa.func.count()).select_from(PeakRow)
                                         .where(PeakRow.run_pk == run_pk))
            return d

    def peaks(self, run_pks: Sequence[int]) -> list[dict[str, Any]]:
        """Every compression's peak of these runs, in run, stream, cycle order."""
        with Session(self.engine) as s:
            rows = s.scalars(sa.select(PeakRow).where(PeakRow.run_pk.in_(list(run_pks)))
                             .order_by(PeakRow.run_pk, PeakRow.estimator, PeakRow.cycle))
            return [peak_dict(p) for p in rows]

    def config_json(self, run_pk: int) -> str | None:
        with Session(self.engine) as s:
            run = s.get(Run, run_pk)
            return None if run is None else run.config_json

    def counts(self) -> dict[str, int]:
        with Session(self.engine) as s:
            return {t.__tablename__: int(s.scalar(sa.select(sa.func.count()).select_from(t))
                                         or 0)
                    for t in (Recording, Run, Step, Result, PeakRow, Calibration)}


# --------------------------------------------------------------------------- rows → dicts
def result_dict(r: Result) -> dict[str, Any]:
    """One stream's figures, keyed as ``loadcomp report --json`` keys them (plus ``excluded``)."""
    d: dict[str, Any] = {"stream": r.stream}
    for k in REPORT_STREAM_KEYS:
        d[k] = getattr(r, _COLUMN_OF.get(k, k))
    d.update(json.loads(r.extra_json))
    d["excluded"] = r.excluded
    d["excluded_reasons"] = (None if r.excluded_reasons_json is None
                             else json.loads(r.excluded_reasons_json))
    return d


def report_dict(run: Run, pooled: Iterable[Result]) -> dict[str, Any]:
    """The run's table in the shape of ``loadcomp report --json`` (without ``source``)."""
    out: dict[str, Any] = {"tolerance_kgf": run.tolerance_kgf}
    out.update(json.loads(run.report_extra_json))
    ests: dict[str, Any] = {}
    for r in pooled:
        d = {k: getattr(r, _COLUMN_OF.get(k, k)) for k in REPORT_STREAM_KEYS}
        d.update(json.loads(r.extra_json))
        if r.stream == UNCOMPENSATED:
            out["uncompensated"] = d
        else:
            ests[r.stream] = d
    out["estimators"] = ests
    return out


def run_summary(run: Run, rec: Recording, pooled: Sequence[Result], steps: Sequence[Step]
                ) -> dict[str, Any]:
    return {
        "id": run.id, "run_id": run.run_id, "cell": run.cell,
        "start": iso(run.start_ns), "end": iso(run.end_ns), "start_ns": run.start_ns,
        "end_ns": run.end_ns, "ended": run.ended, "origin": run.origin,
        "test_object": run.test_object, "passed": run.passed,
        "procedure": [{"step": s.step, "depth_mm": s.depth_mm, "rate_cpm": s.rate_cpm,
                       "count": s.count, "start": iso(s.start_ns), "end": iso(s.end_ns)}
                      for s in steps],
        "recording": {"path": rec.path, "name": rec.name, "size_bytes": rec.size_bytes,
                      "sha256": rec.sha256, "role": rec.role, "damaged": rec.damaged},
        "report": report_dict(run, pooled),
    }


def peak_dict(p: PeakRow) -> dict[str, Any]:
    return {"run": p.run_pk, "estimator": p.estimator, "cycle": p.cycle, "step": p.step,
            "cycle_in_step": p.cycle_in_step, "time_ns": p.time_ns,
            "raw_peak_force_n": p.raw_peak_force_n, "peak_force_n": p.peak_force_n,
            "depth_mm": p.depth_mm, "reference_force_n": p.reference_force_n,
            "counted": p.counted, "free_air": p.free_air, "causal": p.causal,
            "excluded_reason": p.excluded_reason}


def _pooled_results(s: Session, run_pks: list[int]) -> dict[int, list[Result]]:
    out: dict[int, list[Result]] = {}
    if run_pks:
        for r in s.scalars(sa.select(Result).where(Result.run_pk.in_(run_pks),
                                                   Result.step.is_(None)).order_by(Result.id)):
            out.setdefault(r.run_pk, []).append(r)
    return out


def _steps(s: Session, run_pks: list[int]) -> dict[int, list[Step]]:
    out: dict[int, list[Step]] = {}
    if run_pks:
        for st in s.scalars(sa.select(Step).where(Step.run_pk.in_(run_pks))
                            .order_by(Step.run_pk, Step.step)):
            out.setdefault(st.run_pk, []).append(st)
    return out


# --------------------------------------------------------------------------- inserts
def _insert_ignore(conn: sa.Connection, model: type[Any], keys: list[str],
                   rows: list[dict[str, Any]]) -> Any:
    """INSERT … ON CONFLICT (keys) DO NOTHING for SQLite and PostgreSQL."""
    name = conn.dialect.name
    if name == "postgresql":
        return postgresql.insert(model).values(rows).on_conflict_do_nothing(index_elements=keys)
    if name == "sqlite":
        return sqlite.insert(model).values(rows).on_conflict_do_nothing(index_elements=keys)
    raise CatalogError(f"catalog database {name!r}: only SQLite and PostgreSQL are supported")


def _calibration_id(conn: sa.Connection, cal: CalibrationFacts) -> int:
    conn.execute(_insert_ignore(conn, Calibration, ["sha256"], [{
        "sha256": cal.sha256, "provenance": cal.provenance, "file": cal.file,
        "file_sha256": cal.file_sha256, "content_json": json.dumps(cal.content, sort_keys=True),
    }]))
    cid = conn.execute(sa.select(Calibration.id).where(Calibration.sha256 == cal.sha256)).scalar()
    assert cid is not None
    return int(cid)


def _insert_run(conn: sa.Connection, recording_id: int, run: RunFacts) -> None:
    cal_id = None if run.calibration is None else _calibration_id(conn, run.calibration)
    pk = conn.execute(sa.insert(Run).values(
        recording_id=recording_id, run_id=run.run_id, cell=run.cell, start_ns=run.start_ns,
        end_ns=run.end_ns, ended=run.ended, origin=run.origin, test_object=run.test_object,
        software_version=run.software_version, estimators_json=json.dumps(run.estimators),
        calibration_id=cal_id, tolerance_kgf=run.tolerance_kgf, passed=run.passed,
        config_json=run.config_json, report_extra_json=json.dumps(run.report_extra),
    ).returning(Run.id)).scalar_one()
    if run.steps:
        conn.execute(sa.insert(Step), [
            {"run_pk": pk, "step": st.step, "depth_mm": st.depth_mm, "rate_cpm": st.rate_cpm,
             "count": st.count, "start_ns": st.start_ns, "end_ns": st.end_ns}
            for st in run.steps])
    if run.results:
        conn.execute(sa.insert(Result), [_result_row(pk, r.step, r.stream, r.summary,
                                                     r.excluded, r.excluded_reasons)
                                         for r in run.results])
    rows = [{"run_pk": pk, "estimator": name, "cycle": p.cycle, "step": p.step,
             "cycle_in_step": p.cycle_in_step, "time_ns": p.time_ns,
             "raw_peak_force_n": p.raw_peak_force_n, "peak_force_n": p.peak_force_n,
             "depth_mm": p.depth_mm,
             "reference_force_n": p.reference_force_n if p.HasField("reference_force_n")
             else None, "counted": p.counted, "free_air": p.free_air, "causal": p.causal,
             "excluded_reason": exclusion_reason(p.counted, p.HasField("reference_force_n"))}
            for name, lst in run.peaks.items() for p in lst]
    if rows:
        conn.execute(sa.insert(PeakRow), rows)


def _result_row(pk: int, step: int | None, stream: str, s: dict[str, Any], excluded: int,
                reasons: Any) -> dict[str, Any]:
    row: dict[str, Any] = {"run_pk": pk, "step": step, "stream": stream}
    for k in REPORT_STREAM_KEYS:
        row[_COLUMN_OF.get(k, k)] = s.get(k)
    row["free_air"] = bool(row["free_air"])
    row["extra_json"] = json.dumps({k: v for k, v in s.items() if k not in REPORT_STREAM_KEYS})
    row["excluded"] = excluded
    row["excluded_reasons_json"] = json.dumps(reasons)
    return row


__all__ = ["AddResult", "Catalog", "RunFilter", "iso", "peak_dict", "report_dict",
           "result_dict", "run_summary"]
