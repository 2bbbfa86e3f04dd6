"""Release the catalogue harness's compiled programs after each module.

The shared helpers and oracles of ``tests/`` import here as everywhere (``tests/`` is on
pytest's ``pythonpath``, ``pyproject.toml``); the strict settings of ``tests/conftest.py``
(x64 on, rank promotion raises) still apply: pytest loads every conftest.py from the rootdir
down.
"""

from __future__ import annotations

import pytest


@pytest.fixture(autouse=True, scope="module")
def _release_catalogue_programs():
    """The harness keeps its compiled loss-and-gradient programs for the whole module (the
    cases share them); release them afterwards (see tests/conftest.py for why)."""
    yield
    import harness

    harness._JIT.clear()
