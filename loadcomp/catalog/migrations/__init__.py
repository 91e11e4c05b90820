"""Alembic migrations of the catalog (``loadcomp catalog migrate``); see ``loadcomp.catalog.db``."""
