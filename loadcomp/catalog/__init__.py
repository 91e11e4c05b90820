"""The run catalog: every run's results in a real database, for years (validation records,
audits), queried with ``loadcomp runs``.

Layers: :mod:`~loadcomp.catalog.schema` (tables; Alembic revisions in ``migrations/``),
:mod:`~loadcomp.catalog.db` (URL, credentials, engine, schema check and migration),
:mod:`~loadcomp.catalog.extract` (what a recording holds: runs, procedure, calibration, the
report's figures per step and stream, every peak), :mod:`~loadcomp.catalog.repository`
(idempotent ``add``, queries), :mod:`~loadcomp.catalog.export` (CSV, Parquet),
:mod:`~loadcomp.catalog.html` (the one-page run report), :mod:`~loadcomp.catalog.live`
(``loadcomp run`` adds its runs as they end).

The catalog sits above :mod:`loadcomp.analysis`: it may import analysis, recording and runtime;
nothing below imports it.
"""

from loadcomp.catalog.db import CatalogError, SchemaError, catalog_url, display_url
from loadcomp.catalog.repository import AddResult, Catalog, RunFilter

__all__ = ["AddResult", "Catalog", "CatalogError", "RunFilter", "SchemaError", "catalog_url",
           "display_url"]
