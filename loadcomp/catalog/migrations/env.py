"""Alembic environment: run on the connection :mod:`loadcomp.catalog.db` hands over (no ini
file, no URL here: the URL and its credentials never pass through Alembic's config)."""

from __future__ import annotations

from alembic import context

from loadcomp.catalog.schema import Base

connection = context.config.attributes["connection"]
context.configure(
    connection=connection,
    target_metadata=Base.metadata,
    render_as_batch=connection.dialect.name == "sqlite",
)
with context.begin_transaction():
    context.run_migrations()
