"""The service tests use ``cell_factory`` from tests/conftest.py."""
