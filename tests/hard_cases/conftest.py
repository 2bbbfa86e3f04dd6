"""Put ``tests/`` on sys.path so the catalogue can import the shared helpers and oracles.

``tests/`` is not a package; pytest prepends the directory of each test file to sys.path, so
for files in ``tests/hard_cases/`` it adds only this folder. The strict settings of
``tests/conftest.py`` (x64 on, rank promotion raises) still apply: pytest loads every
conftest.py from the rootdir down.
"""

from __future__ import annotations

import sys
from pathlib import Path

_TESTS = str(Path(__file__).resolve().parent.parent)
if _TESTS not in sys.path:
    sys.path.insert(0, _TESTS)


import pytest  # noqa: E402


@pytest.fixture(autouse=True, scope="module")
def _release_catalogue_programs():
    """The harness keeps its compiled loss-and-gradient programs for the whole module (the
    cases share them); release them afterwards (see tests/conftest.py for why)."""
    yield
    import harness

    harness._JIT.clear()
