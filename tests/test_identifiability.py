"""Tests for ``jaxshade.fitting.identifiability`` and ``jaxshade.fitting.min_norm``.

Toy residuals with a known rank and null space (a linear map built from chosen singular
values, unknowns that no residual reads) check the rank, the determined subspace, the
determination map and the minimum-norm solve against numpy's own SVD / ``lstsq``. Small
bump renders check the dense (``jax.jacfwd`` + SVD) and matrix-free (JᵀJ from JVP/VJP
blocks + ``eigh``) ranks against each other and against what is known of the bump lookup:
a frontal well-posed view determines all but the null modes, and a texel that no pixel
sees (a zero column of the ``jax.jacfwd`` Jacobian) is undetermined.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxshade.fitting.coloured import ColouredGram, ColouringError, table_colouring
from jaxshade.fitting.identifiability import (
    BlockGram,
    DenseSVD,
    GramEigh,
    gram_matrix,
    identifiability,
    rank_from_singular_values,
)
from jaxshade.fitting.min_norm import min_norm_least_squares

jax.config.update("jax_enable_x64", True)


def rank_deficient_matrix(rng, m, n, s, unseen=()):
    """A (m, n) matrix with singular values ``s`` (len ≤ n) whose columns ``unseen`` are 0."""
    seen = [j for j in range(n) if j not in unseen]
    u, _ = np.linalg.qr(rng.normal(size=(m, len(s))))
    v, _ = np.linalg.qr(rng.normal(size=(len(seen), len(s))))
    a = np.zeros((m, n))
    a[:, seen] = u @ np.diag(s) @ v.T
    return a


@pytest.fixture(scope="module")
def toy():
    rng = np.random.default_rng(0)
    s = np.array([3.0, 2.0, 1.0, 0.5, 1e-3, 1e-9, 1e-12])  # rank 5 at τ = 1e-6 (gap 1e-3 → 1e-9)
    a = rank_deficient_matrix(rng, 40, 12, s, unseen=(2, 7))
    b = rng.normal(size=40)
    return a, b


@pytest.mark.parametrize("method", [DenseSVD(), DenseSVD(block=5), GramEigh(block=5)])
def test_rank_and_subspace_of_a_known_matrix(toy, method):
    a, b = toy
    aj = jnp.asarray(a)
    ident = identifiability(lambda x: aj @ x - b, jnp.zeros(12), method=method)
    assert ident.unknowns == 12 and ident.determined == 5 and ident.undetermined == 7
    assert ident.rank_tolerance == 1e-6
    # the determined subspace is the span of the top-5 right singular vectors (numpy's SVD)
    _, s_np, vt = np.linalg.svd(a)
    p_np = vt[:5].T @ vt[:5]
    np.testing.assert_allclose(ident.basis @ ident.basis.T, p_np, atol=1e-9)
    np.testing.assert_allclose(ident.singular_values[:5], s_np[:5], rtol=1e-9)
    # unknowns no residual reads: determination 0 (to rounding); the map is the projector's diagonal
    d = ident.determination
    assert d[2] < 1e-18 and d[7] < 1e-18
    np.testing.assert_allclose(d, np.diag(p_np), atol=1e-9)
    assert d.sum() == pytest.approx(5.0)


def test_tolerance_moves_the_count(toy):
    a, b = toy
    aj = jnp.asarray(a)
    fn = lambda x: aj @ x - b  # noqa: E731
    assert identifiability(fn, jnp.zeros(12), tolerance=1e-2).determined == 4
    assert identifiability(fn, jnp.zeros(12), tolerance=1e-10, method=DenseSVD()).determined == 6
    with pytest.raises(ValueError, match="rank tolerance"):
        identifiability(fn, jnp.zeros(12), tolerance=1e-10, method=GramEigh())
    with pytest.raises(ValueError, match="rank tolerance"):
        identifiability(fn, jnp.zeros(12), tolerance=float("nan"))


def test_gram_matrix_is_jtj(toy):
    a, b = toy
    aj = jnp.asarray(a)
    x = jnp.asarray(np.linspace(-1, 1, 12))
    g, r, grad = gram_matrix(lambda x: aj @ x - b, x, block=5)
    np.testing.assert_allclose(g, a.T @ a, atol=1e-12)
    np.testing.assert_allclose(r, a @ np.asarray(x) - b, atol=1e-12)
    np.testing.assert_allclose(grad, a.T @ (a @ np.asarray(x) - b), atol=1e-12)


def test_rank_from_singular_values_edge_cases():
    assert rank_from_singular_values(np.zeros(3), 1e-6) == 0
    assert rank_from_singular_values(np.array([1.0, 1e-7, 0.0]), 1e-6) == 1


def test_min_norm_solve_of_a_linear_problem_is_the_pseudo_inverse(toy):
    a, b = toy
    # drop the 1e-3 singular value: the problem is rank 4 at τ = 1e-2 and the minimum-norm
    # change from x0 is pinv_τ(A) (b − A x0), computed here with numpy's lstsq
    aj = jnp.asarray(a)
    x0 = np.linspace(0.5, 1.5, 12)
    res = min_norm_least_squares(lambda x: aj @ x - b, x0, tolerance=1e-2, gram=BlockGram(4))
    assert res.converged, res.message
    change, *_ = np.linalg.lstsq(a, b - a @ x0, rcond=1e-2)
    np.testing.assert_allclose(res.x, x0 + change, atol=1e-9)
    # unseen unknowns stay at the start (to rounding)
    np.testing.assert_allclose(res.x[[2, 7]], x0[[2, 7]], rtol=0, atol=1e-13)
    assert res.identifiability.determined == 4
    assert res.loss == pytest.approx(0.5 * np.sum((a @ res.x - b) ** 2), rel=1e-12)


def test_min_norm_solve_of_a_nonlinear_rank_deficient_problem():
    # r depends on x0 + x1 (not on x0 − x1) and on x2, never on x3: rank 2 of 4
    def fn(x):
        s = x[0] + x[1]
        return jnp.stack([s**3 + s - 2.0, jnp.exp(x[2]) - 3.0, 0.1 * (s**2 - 1.0)])

    x0 = np.array([0.3, -0.1, 0.0, 5.0])
    res = min_norm_least_squares(fn, x0, max_steps=50)
    assert res.converged, res.message
    assert res.identifiability.determined == 2
    assert res.x[0] + res.x[1] == pytest.approx(1.0, abs=1e-10)
    assert res.x[2] == pytest.approx(np.log(3.0), abs=1e-10)
    # the undetermined directions keep their start values: x0 − x1 and x3
    assert res.x[0] - res.x[1] == pytest.approx(x0[0] - x0[1], abs=1e-12)
    assert res.x[3] == pytest.approx(x0[3], abs=1e-13)
    assert res.loss < 1e-25
    # a smaller max_steps stops without claiming convergence
    short = min_norm_least_squares(fn, x0, max_steps=1)
    assert not short.converged and short.iterations == 1 and "max_steps" in short.message


def test_min_norm_input_checks():
    with pytest.raises(ValueError, match="x0"):
        min_norm_least_squares(lambda x: x, np.zeros((2, 2)))
    with pytest.raises(ValueError, match="max_steps"):
        min_norm_least_squares(lambda x: x, np.zeros(2), max_steps=0)
    with pytest.raises(ValueError, match="block"):
        min_norm_least_squares(lambda x: x, np.zeros(2), gram=BlockGram(0))


def stencil_residual(x):
    """r_i reads x_{i-1}, x_i, x_{i+1} (periodic), nonlinearly: a 3-wide local stencil."""
    left, right = jnp.roll(x, 1), jnp.roll(x, -1)
    return jnp.concatenate([jnp.sin(left) + x**2 - 0.5 * right, left * right + x])


def test_coloured_gram_equals_block_gram_on_a_local_stencil():
    x = jnp.asarray(np.random.default_rng(1).normal(size=12))
    colours = tuple(i % 3 for i in range(12))  # neighbours within 2 never share a colour
    gc, rc, grc = ColouredGram(colours, fallback=False).build(stencil_residual, 12)(x)
    gb, rb, grb = BlockGram(5).build(stencil_residual, 12)(x)
    np.testing.assert_allclose(gc, gb, atol=1e-12)
    np.testing.assert_allclose(rc, rb, atol=0)
    np.testing.assert_allclose(grc, grb, atol=1e-12)


def test_coloured_gram_detects_a_colouring_that_is_too_coarse():
    x = jnp.asarray(np.random.default_rng(1).normal(size=12))
    colours = tuple(i % 2 for i in range(12))  # x_{i-1} and x_{i+1} share a colour
    with pytest.raises(ColouringError):
        ColouredGram(colours, fallback=False).build(stencil_residual, 12)(x)
    gc, _, _ = ColouredGram(colours).build(stencil_residual, 12)(x)  # falls back to blocks
    gb, _, _ = BlockGram(5).build(stencil_residual, 12)(x)
    np.testing.assert_allclose(gc, gb, atol=1e-12)


def test_table_colouring_separates_a_4x4_stencil():
    for shape in ((24, 40), (6, 7), (3, 8)):
        col = table_colouring(shape).reshape(shape)
        h, w = shape
        for r in range(h):
            for c in range(w):
                block = [col[(r + i) % h, (c + j) % w] for i in range(4) for j in range(4)]
                cells = {((r + i) % h, (c + j) % w) for i in range(4) for j in range(4)}
                assert len(set(block)) == len(cells)  # one texel per colour in each stencil
    assert table_colouring((24, 40)).max() == 15


# ------------------------------------------------------------------------ bump renders
def bump_residual(scene, shape):
    """x (flat table) -> stacked one-light images of ``scene`` (residual against zero)."""
    from jaxshade.rendering import Renderer
    from jaxshade.rendering.params import params_from_scene

    parts = []
    for light in scene.lights:
        one = dataclasses.replace(scene, lights=(light,))
        parts.append(Renderer(one, dtype=jnp.float64))
    p0 = [params_from_scene(dataclasses.replace(scene, lights=(lt,)), jnp.float64)
          for lt in scene.lights]  # fmt: skip

    def fn(x):
        t = x.reshape(shape)
        return jnp.concatenate([
            jnp.ravel(r(dataclasses.replace(p, bump_tables=(t,)))) for r, p in zip(parts, p0)
        ])  # fmt: skip

    return fn


@pytest.mark.long
def test_frontal_well_posed_rank_is_unknowns_minus_null_modes():
    from jaxshade.scene.bump_plane import frontal_bump_scene, smooth_table

    shape = (6, 6)
    scene = frontal_bump_scene(shape, size=(18, 18))
    fn = bump_residual(scene, shape)
    x = jnp.asarray(smooth_table(shape, seed=2).ravel())
    dense = identifiability(fn, x, method=DenseSVD())
    gram = identifiability(fn, x, method=GramEigh(block=12))
    coloured = identifiability(
        fn, x, method=GramEigh(gram=ColouredGram(tuple(table_colouring(shape).tolist())))
    )
    # null modes of an even 6 x 6 table: constant and three alternating patterns
    assert dense.determined == 36 - 4
    assert gram.determined == dense.determined == coloured.determined
    np.testing.assert_allclose(gram.determination, dense.determination, atol=1e-8)
    np.testing.assert_allclose(coloured.determination, dense.determination, atol=1e-8)


@pytest.mark.long
def test_unseen_texels_are_undetermined_and_methods_agree():
    from jaxshade.scene.bump_plane import bump_plane_scene, smooth_table

    # a grazing view (5° above the plane) of a fine table: rows of texels fall between pixel
    # centres. One light keeps the compile small: d_j = 0 exactly when column j of J is 0,
    # whatever the number of lights.
    shape = (8, 12)
    scene = bump_plane_scene(shape, repeat=(2.0, 2.0), size=(16, 12), elevation_deg=5.0,
                             n_lights=1)  # fmt: skip
    fn = bump_residual(scene, shape)
    x = jnp.asarray(smooth_table(shape, seed=4).ravel())
    # the independent count: numpy's SVD of the jax.jacfwd Jacobian
    jac = np.asarray(jax.jit(jax.jacfwd(fn))(x))
    s = np.linalg.svd(jac, compute_uv=False)
    independent = int(np.sum(s > 1e-6 * s[0]))
    coloured = identifiability(
        fn, x, method=GramEigh(gram=ColouredGram(tuple(table_colouring(shape).tolist())))
    )
    assert coloured.determined == independent
    unseen = np.all(jac == 0, axis=0)
    assert unseen.any()  # this view does not see every texel
    d = coloured.determination
    assert np.all(d[unseen] < 1e-12)
    assert np.all(d[~unseen] > 0)
