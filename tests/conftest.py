"""Strict test configuration shared by the whole suite.

* float64 everywhere (exactness tests compare to ~1e-12);
* implicit rank promotion raises, so a broadcasting slip is an error rather than a wrong number;
* ``data_dir``: the bundled scenes in ``data/``; ``bad_scenes_dir``: the malformed catalogue;
* the tiers: ``long`` tests (campaigns, large images, peers) run only when asked for
  (``pytest -m long``); ``slow`` ones are left out of the quick tier, ``pytest -m "not slow"``
  (``make test-fast``), and run in the full suite (``make test``, CI). A ``long`` test is
  ``slow`` too. In the modules of :data:`QUICK_SUBSET` (the ones that compile many JAX
  programs) every test but the few named there is ``slow``, so the quick tier still touches
  every module but ``test_render_hard.py``; :data:`QUICK_LEAVES_OUT` names the costly tests
  of the other modules.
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
    # each case compiles float64 and float32 images and gradients (30 s and more): none is
    # quick (the full suite runs them all)
    "tests/test_render_hard.py": (),
    "tests/test_smooth_ngons.py": (
        "test_weights_match_reference_and_reproduce_linear_functions[4-False]",
    ),
    "tests/test_area_lights.py": (  # the format, the clipper's parts, one JAX image
        "test_an_area_light_round_trips_through_its_document",
        "test_a_bad_emitter_is_refused_naming_the_light",
        "test_a_zero_radiance_emitter_is_valid_and_dark",
        "test_visible_parts_agree_with_ray_casting",
        "test_a_sample_behind_a_one_sided_emitter_sees_nothing",
        "test_points_under_a_solid_standing_on_the_floor_see_nothing",
        "test_convex_solids_are_the_closed_convex_outward_objects",
        "test_fully_lit_parts_are_where_the_clipper_sees_the_whole_emitter",
        "test_the_exact_rings_bound_the_snapped_region",
        "test_an_unoccluded_small_emitter_is_lambert_cosine_law",
        "test_the_jax_image_is_the_reference_image[slab]",
    ),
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


# module -> its costly tests (each several seconds), left out of the quick tier although the
# rest of the module stays in it; names as in QUICK_SUBSET
QUICK_LEAVES_OUT: dict[str, tuple[str, ...]] = {
    "tests/test_program_store.py": (
        "test_a_stored_render_is_the_traced_one_and_a_later_load_traces_nothing",
        "test_a_broken_executable_falls_back_to_the_lowered_program",
        "test_an_executable_read_from_the_persistent_cache_is_not_stored",
        "test_refresh_keeps_the_padded_sizes_of_the_renderer_before",
    ),
    "tests/test_program_prefetch.py": (
        "test_render_from_the_command_line_reads_ahead_the_second_time",
        "test_a_wrong_hint_costs_nothing_but_the_read",
    ),
    "tests/test_experiments_figures.py": ("test_bump_timing_quick_no_renderer",),
    "tests/test_experiments_time_to_answer.py": (
        "test_a_warm_jax_render_traces_lowers_and_compiles_nothing",
    ),
    "tests/test_xla_options.py": ("test_image_with_the_options_equals_xla_defaults",),
    "tests/test_cli_fit_light_search.py": (
        "test_auto_search_from_an_aliasing_start_finds_the_sun",
        "test_forced_local_search_from_an_aliasing_start_is_not_converged",
    ),
    "tests/test_float32_stages.py": ("test_float32_render_has_no_float64_ops",),
    "tests/test_geometry_checks.py": (
        "test_float32_gradients_are_finite",
        "test_named_kink_has_different_one_sided_derivatives[plate-shadow-edge-meets-floor-edge]",
    ),
    "tests/test_raster.py": (
        "test_overflow_is_reported_never_silent",
        "test_grad_finite_in_degenerate_cases[float64-grid_line_edges]",
        "test_grad_finite_in_degenerate_cases[float32-grid_line_edges]",
        "test_weighted_decomposition_equals_dense[0]",
        "test_grad_matches_finite_differences_of_truth[concave_hole-0]",
        "test_grad_finite_in_degenerate_cases[float64-corner_diagonal]",
        "test_grad_finite_in_degenerate_cases[float32-corner_diagonal]",
    ),
    "tests/test_sun_study.py": (
        "test_local_cluster_from_workers_matches_serial_on_loopback",
        "test_a_worker_that_dies_mid_study_loses_nothing",
        "test_the_scene_survives_the_death_of_the_only_worker_holding_it",
    ),
    "tests/test_sun_reuse.py": (
        "test_reuse_on_random_scenes",
        "test_reuse_equals_the_clipper_on_every_sun_of_a_year[two_zones-15]",
        "test_reuse_equals_the_clipper_on_every_sun_of_a_year[world-5]",
        "test_reuse_on_the_data_scenes[demo.json]",
    ),
    "tests/test_search.py": ("test_screening_image_approximates_the_exact_one",),
    "tests/test_topology.py": ("test_oracle_small_generated_site",),
    "tests/test_topology_batched.py": ("test_topology_does_not_depend_on_the_block_size[True]",),
    "tests/test_render_eye_layer.py": (
        "test_image_over_the_eye_layer_is_the_whole_render",
        "test_eye_layer_has_no_tangent_in_the_lights",
    ),
}


def _named(item, names: tuple[str, ...]) -> bool:
    return item.name in names or getattr(item, "originalname", None) in names


def pytest_collection_modifyitems(config, items):
    """``slow``: the ``long`` tests, those of :data:`QUICK_SUBSET`'s modules that it does not
    keep, and those :data:`QUICK_LEAVES_OUT` names."""
    slow = pytest.mark.slow
    for item in items:
        module = Path(item.path).resolve().relative_to(ROOT).as_posix()
        keep = QUICK_SUBSET.get(module)
        if keep is not None and not _named(item, keep):
            item.add_marker(slow)
        elif _named(item, QUICK_LEAVES_OUT.get(module, ())):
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
