"""Tests of loadcomp.catalog (SQLite always; PostgreSQL through a real server, pgserver)."""
