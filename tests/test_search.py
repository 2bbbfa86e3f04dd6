"""The global light search (``jaxshade.fitting.search``) on periodic occluders, and joint
selections.

Fast tests: classifying selections, the pyramid's block averages, the feasible set, the
screening ray cast against the exact renderer. The searched fits share one module-scoped
:class:`~jaxshade.fitting.search.AutoSearch` run on a small pergola (one compiled solver step):
its local stage, forced from an aliasing start, must not say ``converged``; its global stage
must recover the sun to 1e-6 rad. Point lights (a picket fence) and joint fits are ``long``.
"""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp
import numpy as np
import pytest

from jaxshade import (
    Renderer,
    select_ambient,
    select_light_direction,
    select_light_intensity,
    select_light_position,
)
from jaxshade.fitting import screen
from jaxshade.fitting.feasible import (
    default_bounds,
    pyramid_factors,
    receiver_normal,
    selected_leaves,
    target_pyramid,
)
from jaxshade.fitting.search import AutoSearch, GlobalSearch, LocalSearch, search_fit
from jaxshade.fitting.select_joint import select_lights, select_many
from jaxshade.rendering.params import params_from_scene
from jaxshade.scene.model import PointLight
from jaxshade.scene.periodic import louvre_scene, pergola_scene, picket_fence_scene

SIZE = 32
SUN = np.array([0.35, 0.15, -1.0]) / np.linalg.norm([0.35, 0.15, -1.0])


def _rotate_about_y(d: np.ndarray, angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([c * d[0] + s * d[2], d[1], -s * d[0] + c * d[2]])


def _angle(a, b) -> float:
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    return float(np.arccos(np.clip(a @ b / np.linalg.norm(a) / np.linalg.norm(b), -1.0, 1.0)))


# -- no renders ------------------------------------------------------------------------------

def test_selected_leaves_classify_what_is_searched():
    p = params_from_scene(picket_fence_scene(width=16).with_light(0, position=[0, 1, 3]))
    (leaf,) = selected_leaves(select_light_position(0), p)
    assert (leaf.kind, leaf.light) == ("position", 0)
    joint = select_many(select_light_position(0), select_light_intensity(0), select_ambient())
    kinds = [(lf.kind, lf.light, lf.coef) for lf in selected_leaves(joint, p)]
    assert kinds == [("position", 0, None), ("linear", 0, 2), ("linear", None, 0)]
    sun = params_from_scene(pergola_scene(width=16))
    assert selected_leaves(lambda q: q.lights[0].direction, sun)[0].kind == "direction"
    with pytest.raises(ValueError, match="camera"):
        selected_leaves(lambda q: q.camera.eye, sun)


def test_select_lights_builds_joint_selections():
    two = pergola_scene(width=16)
    two = dataclasses.replace(two, lights=(*two.lights, PointLight(np.ones(3), 2.0)))
    p = params_from_scene(two)
    sel = select_lights(two, "all", ("position", "direction", "intensity", "ambient"))
    got = sel(p)
    assert len(got) == 5  # direction, irradiance, position, intensity, ambient
    np.testing.assert_array_equal(got[0], p.lights[0].direction)
    np.testing.assert_array_equal(got[2], p.lights[1].position)
    assert sel == select_lights(p, [0, 1], ("geometry", "intensity", "ambient"))
    assert select_lights(two, 1, ("position",)) == select_light_position(1)
    with pytest.raises(ValueError, match="directional: it has a direction"):
        select_lights(two, 0, ("position",))
    with pytest.raises(ValueError, match="does not exist"):
        select_lights(two, 2)


def test_pyramid_is_exact_block_averages():
    assert pyramid_factors(128, 128) == (8, 4, 2, 1)
    assert pyramid_factors(32, 32) == (4, 2, 1)  # at least 8 pixels at the coarsest
    assert pyramid_factors(96, 80) == (8, 4, 2, 1)
    assert pyramid_factors(30, 32) == (2, 1)
    rng = np.random.default_rng(0)
    t = rng.random((16, 24, 3))
    coarse = target_pyramid(t, (4,))[0]
    assert coarse.shape == (4, 6, 3)
    assert coarse[1, 2, 0] == pytest.approx(t[4:8, 8:12, 0].mean(), rel=1e-15)


def test_feasible_set_of_the_scenes():
    s = pergola_scene(width=16)
    np.testing.assert_allclose(receiver_normal(s), [0, 0, 1], atol=1e-12)  # floor and slats
    wall = receiver_normal(louvre_scene(width=16))
    assert wall[1] < -0.5  # the wall faces -y, toward the camera
    lo, hi = default_bounds(s)
    blo, bhi = s.bounding_box()
    np.testing.assert_allclose(lo, blo - s.diagonal)
    np.testing.assert_allclose(hi, bhi + s.diagonal)


# -- screening ------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def pergola():
    """The truth (a 32² pergola under a sun), its exact image and a renderer of it."""
    truth = pergola_scene(width=SIZE)
    r = Renderer(truth, dtype=jnp.float64)
    return truth, r, np.asarray(r(r.params0))


def test_screening_image_approximates_the_exact_one(pergola):
    truth, r, target = pergola
    p = r.params0
    polys = screen.PolygonSet.from_scene(truth)
    f = 4  # 8 x 8 screening pixels of 4 x 4 samples (the 32² pixel centres)
    s = screen.primary_samples(polys, p, SIZE // f, SIZE // f, f)
    losses, coefs = screen.screen_one(
        polys, s, tuple(jnp.asarray(t) for t in target_pyramid(target, (f, 1))), p,
        grid=(SIZE, SIZE), blocks=(f, 1), free=(False,) * 3, scale=truth.diagonal)
    # point sampling vs exact coverage: a small error at the coarse level, more at full
    assert float(losses[0]) < 2e-3 and float(losses[0]) < float(losses[1])
    np.testing.assert_allclose(coefs[0], [truth.ambient, truth.background, 1.0])
    wrong = p.__class__(lights=(p.lights[0].__class__(
        jnp.asarray(_rotate_about_y(SUN, 0.23)), p.lights[0].irradiance),), camera=p.camera,
        ambient=p.ambient, background=p.background)
    bad, _ = screen.screen_one(
        polys, s, tuple(jnp.asarray(t) for t in target_pyramid(target, (f, 1))), wrong,
        grid=(SIZE, SIZE), blocks=(f, 1), free=(False,) * 3, scale=truth.diagonal)
    assert float(bad[0]) > 3 * float(losses[0])


# -- searched fits ----------------------------------------------------------------------------

@pytest.fixture(scope="module")
def auto_from_aliasing_start(pergola):
    """AutoSearch from the issue's trap: the sun rotated 0.23 rad (one slat period)."""
    truth, _, target = pergola
    start = truth.with_light(0, direction=_rotate_about_y(SUN, 0.23))
    r = Renderer(start, dtype=jnp.float64)
    return search_fit(r, r.params0, target, select=select_light_direction(0),
                      search=AutoSearch(GlobalSearch(starts=128, refine=2)))


@pytest.mark.long  # the CLI's test_auto_search_from_an_aliasing_start_finds_the_sun runs it
def test_auto_search_keeps_the_trapped_local_answer_as_a_local_minimum(auto_from_aliasing_start):
    out = auto_from_aliasing_start
    assert out.ran_global and out.mode == "auto"
    trapped = [m for m in out.minima if m.fit is not None and _angle(m.value, SUN) > 1e-3]
    assert trapped, "the local fit was expected to stop one period away (the issue's trap)"
    for m in trapped:
        assert m.verdict.verdict != "converged"
        assert m.verdict.residual_rms > 100 * m.verdict.sigma


@pytest.mark.long  # the CLI's test_auto_search_from_an_aliasing_start_finds_the_sun runs it
def test_global_search_recovers_the_sun(auto_from_aliasing_start):
    out = auto_from_aliasing_start
    assert _angle(out.best.value, SUN) <= 1e-6
    assert out.verdict.verdict == "converged"
    assert out.starts >= 128 and out.seconds > 0
    assert out.minima[0].fit is out.best


@pytest.mark.long  # 87 s; the default run has the CLI's (test_cli_fit_light_search.py)
def test_forced_local_fit_from_an_aliasing_start_is_not_converged(pergola):
    truth, _, target = pergola
    start = truth.with_light(0, direction=_rotate_about_y(SUN, 0.23))
    r = Renderer(start, dtype=jnp.float64)
    out = search_fit(r, r.params0, target, select=select_light_direction(0),
                     search=LocalSearch())
    assert not out.ran_global and out.starts == 0
    assert _angle(out.best.value, SUN) > 1e-3  # trapped (the issue: 0.20 rad off) ...
    assert out.best.succeeded  # ... where the solver's own criteria hold ...
    assert out.verdict.verdict == "local_minimum"  # ... so only the residual tells
    assert "local minimum" in out.verdict.describe()


# -- long: point lights, joint fits, the experiment ------------------------------------------

@pytest.mark.long
def test_global_search_recovers_a_point_light_behind_a_fence():
    truth = picket_fence_scene(width=SIZE)
    rt = Renderer(truth, dtype=jnp.float64)
    target = np.asarray(rt(rt.params0))
    true_pos = np.asarray(truth.lights[0].position)
    start = truth.with_light(0, position=true_pos + np.array([3.0, -1.5, 2.5]))  # ~0.5 diag
    r = Renderer(start, dtype=jnp.float64)
    out = search_fit(r, r.params0, target, select=select_light_position(0),
                     search=GlobalSearch(starts=256))
    assert np.linalg.norm(np.asarray(out.best.value) - true_pos) <= 1e-6 * truth.diagonal
    assert out.verdict.verdict == "converged"


@pytest.mark.long
def test_joint_fit_of_position_intensity_and_ambient():
    """A tuple-valued selection with a tuple of parameterisations is one fit (Unknowns)."""
    from jaxshade import fit

    truth = picket_fence_scene(width=SIZE)
    rt = Renderer(truth, dtype=jnp.float64)
    target = np.asarray(rt(rt.params0))
    pos = np.asarray(truth.lights[0].position)
    start = truth.with_light(0, position=pos + [0.08, -0.05, 0.06], intensity=9.5)
    start = dataclasses.replace(start, ambient=0.2)
    r = Renderer(start, dtype=jnp.float64)
    sel = select_lights(start, 0, ("position", "intensity", "ambient"))
    res = fit(r, r.params0, target, select=sel)
    got_pos, got_i, got_a = (np.asarray(v) for v in res.value)
    np.testing.assert_allclose(got_pos, pos, atol=1e-8 * truth.diagonal)
    assert float(got_i) == pytest.approx(truth.lights[0].intensity, rel=1e-8)
    assert float(got_a) == pytest.approx(truth.ambient, abs=1e-9)


@pytest.mark.long
def test_experiment_smoke(tmp_path):
    import global_search  # experiments/ is on pytest's pythonpath (pyproject.toml)

    summary = global_search.main(["--quick", "--out", str(tmp_path)])
    assert {s["mode"] for s in summary} == {"local", "auto", "global"}
    assert (tmp_path / "global_search_quick.csv").read_text().count("\n") == 4
    assert (tmp_path / "global_search_quick.png").stat().st_size > 0
    assert all(s["wrong_but_converged"] == 0 for s in summary)


@pytest.mark.parametrize("escalate, groups", [(0, 1), (2, 2)])
def test_global_search_refines_more_candidates_while_none_is_converged(monkeypatch, escalate,
                                                                       groups):  # fmt: skip
    """A coarse score can rank wrong basins first (louvres: 3 of 100 seeds). While no refined
    minimum is ``converged``, the next group of ``refine`` ranked candidates is refined, up to
    ``escalate`` times; the search stops at the first group that has a converged minimum. The
    screening and the fits are stand-ins here: this tests the control flow only."""
    from types import SimpleNamespace

    from jaxshade.fitting import search as search_mod
    from jaxshade.fitting.search_stages import Minimum

    asked, groups_refined = [], []

    def screen(strategy, problem, n=None):
        asked.append(n)
        return list(range(n)), 100

    def refine(strategy, problem, cands, prior=()):
        groups_refined.append(list(cands))
        # candidates 0-2 end in wrong basins, 3-5 hold the truth (candidate 4)
        new = [Minimum(np.array([c]), 0.0 if c == 4 else 1.0 + c,
                       SimpleNamespace(verdict="converged" if c == 4 else "local_minimum"),
                       SimpleNamespace(value=c)) for c in cands]  # fmt: skip
        return tuple(sorted([*prior, *new], key=lambda m: m.loss))

    monkeypatch.setattr(search_mod, "screen_candidates", screen)
    monkeypatch.setattr(search_mod, "refine_candidates", refine)
    out = GlobalSearch(refine=3, escalate=escalate)(problem=None)
    assert asked == [3 * (1 + escalate)]
    assert groups_refined == [[0, 1, 2], [3, 4, 5]][:groups]
    assert out.verdict.verdict == ("converged" if groups == 2 else "local_minimum")
    assert len(out.minima) == 3 * groups and out.best.value == (4 if groups == 2 else 0)
    with pytest.raises(ValueError, match="escalate"):
        GlobalSearch(escalate=-1)
