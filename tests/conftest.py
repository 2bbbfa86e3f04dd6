"""Strict test configuration shared by the whole suite.

* float64 everywhere (exactness tests compare to ~1e-12);
* implicit rank promotion raises, so a broadcasting slip is an error rather than a wrong number;
* ``data_dir``: the bundled scenes in ``data/``; ``bad_scenes_dir``: the malformed catalogue.
"""

from __future__ import annotations

from pathlib import Path

import jax
import pytest

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_rank_promotion", "raise")

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="session")
def data_dir() -> Path:
    """The repository's ``data/`` folder (scene JSON files, ``bumps/*.png``)."""
    return ROOT / "data"


@pytest.fixture(scope="session")
def bad_scenes_dir() -> Path:
    """``tests/bad_scenes/``: one malformed scene per file; ``catalogue.json`` says what."""
    return ROOT / "tests" / "bad_scenes"


def _map_count() -> int:
    try:
        with open("/proc/self/maps") as f:
            return sum(1 for _ in f)
    except OSError:  # not Linux
        return -1


@pytest.fixture(autouse=True, scope="module")
def _release_compiled_programs():
    """Drop every compiled XLA program after each test module.

    Each compiled CPU executable holds memory mappings of its own; a whole-suite process that
    keeps hundreds of them can reach the kernel's ``vm.max_map_count`` (65,530 here), and
    then XLA's compiler crashes inside ``mmap`` (seen as SIGSEGV / SIGABRT in a later test).
    The suite does not rely on programs compiled by another module.
    """
    yield
    from jaxshade._fit import clear_caches

    clear_caches()  # the fits' compiled steps and image shapes (their own cache)
    jax.clear_caches()


def pytest_terminal_summary(terminalreporter):
    terminalreporter.write_line(f"memory mappings of the test process at the end: {_map_count()}")
