"""Tests for the fit step's formed Jacobian (``fitting.solvers.with_dense_jacobian``, issue 15:
smaller programs): it is the residual's own derivative, its linear map is one matrix product
(no second copy of the residual's tangent program in the step), it is used only by solvers
that form J anyway, and a solve with it ends where the plain one does.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx

from jaxshade.fitting.solvers import (
    _DtypeBridge,
    forms_jacobian,
    matrix_free_linear_solver,
    run_solve,
    with_dense_jacobian,
)

jax.config.update("jax_enable_x64", True)

T = jnp.linspace(0.0, 2.0, 40)


def residual(y, a):
    """A nonlinear residual of a pytree of unknowns (a dict with a 2-vector and a scalar)."""
    amp, rate = y["ab"][0], y["ab"][1]
    return amp * jnp.exp(-rate * a["t"]) + jnp.sin(y["c"] * a["t"]) - a["data"]


Y = {"ab": jnp.array([1.3, 0.7]), "c": jnp.array(0.4)}
A = {"t": T, "data": 2.0 * jnp.exp(-0.5 * T) + jnp.sin(0.9 * T)}


def test_value_and_derivative_are_the_residuals():
    dense = lambda y: with_dense_jacobian(residual, y, A)
    plain = lambda y: residual(y, A)
    t = {"ab": jnp.array([0.3, -1.1]), "c": jnp.array(0.25)}
    v0, d0 = jax.jvp(plain, (Y,), (t,))
    v1, d1 = jax.jvp(dense, (Y,), (t,))
    # the same arithmetic, batched: equal to rounding (float64)
    np.testing.assert_allclose(v1, v0, rtol=0, atol=1e-15)
    np.testing.assert_allclose(d1, d0, rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(jax.jacfwd(dense)(Y)["ab"], jax.jacfwd(plain)(Y)["ab"],
                               rtol=1e-14, atol=1e-14)  # fmt: skip
    # reverse mode (the transposed map J^T w) too
    w = jnp.cos(T)
    g0 = jax.grad(lambda y: plain(y) @ w)(Y)
    g1 = jax.grad(lambda y: dense(y) @ w)(Y)
    np.testing.assert_allclose(g1["ab"], g0["ab"], rtol=1e-13, atol=1e-14)
    np.testing.assert_allclose(g1["c"], g0["c"], rtol=1e-13, atol=1e-14)


def _linear_primitives(f, y):
    _, lin = jax.linearize(f, y)
    eqns = jax.make_jaxpr(lin)(y).jaxpr.eqns
    return [e.primitive.name for e in eqns]


def test_linear_map_is_one_matrix_product():
    # The plain residual's linear map re-runs its tangent arithmetic (exp, sin, products ...);
    # the formed one is a product with J and the reshapes of the unknowns' flattening.
    plain = _linear_primitives(lambda y: residual(y, A), Y)
    dense = _linear_primitives(lambda y: with_dense_jacobian(residual, y, A), Y)
    assert "dot_general" in dense and "mul" in plain
    arithmetic = {"mul", "add", "sub", "exp", "sin", "cos", "neg", "add_any"}
    assert not arithmetic & set(dense), dense
    assert dense.count("dot_general") == 1


def test_only_solvers_that_form_the_jacobian_use_it():
    y3 = jnp.zeros(3)
    assert forms_jacobian(optx.LevenbergMarquardt(1e-8, 1e-8), y3)  # QR
    assert forms_jacobian(optx.GaussNewton(1e-8, 1e-8), y3)  # lineax's automatic choice
    assert not forms_jacobian(optx.LevenbergMarquardt(1e-8, 1e-8,
                                                      linear_solver=matrix_free_linear_solver()),
                              y3)  # fmt: skip
    assert not forms_jacobian(optx.BFGS(1e-8, 1e-8), y3)
    assert not forms_jacobian(optx.LevenbergMarquardt(1e-8, 1e-8), jnp.zeros(65))
    bridge = _DtypeBridge(Y)
    fn_dense, *_ = bridge.functions(residual, None, True, dense=True)
    fn_plain, *_ = bridge.functions(residual, None, True)
    np.testing.assert_array_equal(fn_dense(Y, A)[0], fn_plain(Y, A)[0])


def test_solve_with_formed_jacobian_recovers_the_truth():
    out = run_solve(residual, optx.LevenbergMarquardt(1e-12, 1e-12), Y, A, max_steps=100)
    assert out.result == optx.RESULTS.successful
    np.testing.assert_allclose(out.y["ab"], [2.0, 0.5], rtol=0, atol=1e-9)
    np.testing.assert_allclose(abs(float(out.y["c"])), 0.9, rtol=0, atol=1e-9)


def test_compiled_steps_are_kept_per_xla_setting(monkeypatch):
    # A local fit's steps compile with other XLA options than a global search's refinements:
    # the in-process cache must not hand one the other's program.
    from jaxshade.compilation import options as xla_options
    from jaxshade.fitting.solvers import CompiledSteps

    monkeypatch.delenv(xla_options.ENV_VAR, raising=False)
    cache = CompiledSteps()
    solver = optx.LevenbergMarquardt(1e-12, 1e-12)
    a = run_solve(residual, solver, Y, A, max_steps=3, cache_key="k", cache=cache)
    b = run_solve(residual, solver, Y, A, max_steps=3, cache_key="k", cache=cache)
    assert a.compile_seconds > 0 and b.compile_seconds == 0  # reused under one setting
    with xla_options.preferring("fastest-compile"):
        c = run_solve(residual, solver, Y, A, max_steps=3, cache_key="k", cache=cache)
    assert c.compile_seconds > 0  # its own program
    np.testing.assert_allclose(c.y["ab"], a.y["ab"], rtol=1e-12, atol=1e-12)
