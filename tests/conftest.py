"""Strict test configuration shared by the whole suite.

* float64 everywhere (exactness tests compare to ~1e-12);
* implicit rank promotion raises, so a broadcasting slip is an error rather than a wrong number;
* ``data_dir``: the bundled scenes in ``data/``; ``bad_scenes_dir``: the malformed catalogue;
* the tiers: ``long`` tests (campaigns, large images, peers) run only when asked for
  (``pytest -m long``); ``slow`` ones are left out of the quick tier, ``pytest -m "not slow"``
  (``make test-fast``), and run in the full suite (``make test``, CI). A ``long`` test is
  ``slow`` too. In the modules of :data:`QUICK_SUBSET` (the ones that compile many JAX
  programs) every test but the few named there is ``slow``, so the quick tier still touches
  every module.
"""

from __future__ import annotations

import os
from pathlib import Path

import jax
import pytest

# the suite never writes into the user's compilation cache (the CLI verbs it runs in-process
# would turn it on); a test that wants a cache names its own folder
os.environ.setdefault("JAXSHADE_CACHE_DIR", "off")

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_rank_promotion", "raise")

ROOT = Path(__file__).resolve().parent.parent

# module (relative to the repository) -> the tests it keeps in the quick tier, by name (a
# parametrized test: "name[id]" keeps one case, the bare name keeps them all)
QUICK_SUBSET: dict[str, tuple[str, ...]] = {
    "tests/test_render.py": ("test_values_match_reference_float64[cube-on-floor]",),
    "tests/test_fit.py": (
        "test_point_light_position_recovered[LM]",
        "test_unit_direction_chart_is_centred_and_isometric",
        "test_bad_arguments_raise_with_the_bad_value",
        "test_solver_api_chosen_from_type_and_bad_solver_rejected",
    ),
    "tests/test_cli_fit.py": ("test_fit_bump_bad_inputs", "test_progress_only_on_a_terminal"),
    "tests/test_render_hard.py": ("test_hard_case_values_and_finite_gradients[sliver]",),
    "tests/test_smooth_ngons.py": ("test_weights_match_reference_and_reproduce_linear_functions",),
    "tests/test_pipeline_fuzz.py": (  # all but the regression scenes (each compiles)
        "test_random_scenes_end_to_end",
        "test_piercing_scenes_end_to_end",
        "test_perturbed_data_scenes_end_to_end",
        "test_corrupted_scenes_raise_scene_error",
        "test_jax_stage_ran",
        "test_generators_make_valid_scenes_of_each_kind",
        "test_support_package_does_not_need_hypothesis",
    ),
    "tests/test_bump.py": (  # JAX vs reference per mode x interpolant, one gradient, errors
        "test_bump_normal_matches_reference[shape0-blinn-bilinear]",
        "test_bump_normal_matches_reference[shape0-blinn-bicubic]",
        "test_bump_normal_matches_reference[shape0-scale_invariant-bilinear]",
        "test_bump_normal_matches_reference[shape0-scale_invariant-bicubic]",
        "test_table_gradient_matches_reference_finite_differences[blinn-bicubic-1.2]",
        "test_bad_arguments_raise",
    ),
    "tests/hard_cases/test_catalogue.py": (
        "test_harness_rejects_a_wrong_closed_form",
        "test_harness_refuses_a_central_fd_across_a_topology_event",
        "test_harness_reports_a_kink_instead_of_a_gradient_mismatch",
        "test_every_case_is_named_and_described",
    ),
}


def pytest_collection_modifyitems(config, items):
    """``slow``: the ``long`` tests, and those of :data:`QUICK_SUBSET`'s modules that it does
    not keep."""
    slow = pytest.mark.slow
    for item in items:
        keep = QUICK_SUBSET.get(Path(item.path).resolve().relative_to(ROOT).as_posix())
        if keep is not None and item.name not in keep and item.originalname not in keep:
            item.add_marker(slow)
        elif item.get_closest_marker("long") is not None:
            item.add_marker(slow)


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
    from jaxshade.fitting import clear_caches

    clear_caches()  # the fits' compiled steps and image shapes (their own cache)
    jax.clear_caches()


def pytest_terminal_summary(terminalreporter):
    terminalreporter.write_line(f"memory mappings of the test process at the end: {_map_count()}")
