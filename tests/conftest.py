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
