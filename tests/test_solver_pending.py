"""``fitting.solvers.PendingArray``: an argument of a solve computed in a thread while the solver
compiles (a light fit's eye layer, ``fitting.refresh``). The solve's outcome is the one with the
value given directly; the value is taken only once the solver is compiled; the thread's
error, or a value of another type than announced, is raised in the caller."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx
import pytest

from jaxshade.fitting import solvers
from jaxshade.fitting.solvers import CompiledSteps, PendingArray, run_solve

jax.config.update("jax_enable_x64", True)

T = jnp.linspace(0.0, 2.0, 40)
DATA = 2.0 * jnp.exp(-0.5 * T)


def residual(y, a):
    return y[0] * jnp.exp(-y[1] * a["t"]) - a["data"]


Y0 = jnp.array([1.3, 0.7])
SOLVER = optx.LevenbergMarquardt(1e-12, 1e-12)


def _solve(data, cache=None):
    # a fresh cache unless given: each solve compiles (cache_key: a given cache keeps them)
    cache = CompiledSteps() if cache is None else cache
    return run_solve(residual, SOLVER, Y0, {"t": T, "data": data}, max_steps=50,
                     cache_key="pending-test", cache=cache)  # fmt: skip


def test_pending_argument_gives_the_same_solve():
    direct = _solve(DATA)
    pending = _solve(PendingArray(lambda: DATA * 1.0, DATA.shape, DATA.dtype))
    assert pending.result == optx.RESULTS.successful
    np.testing.assert_array_equal(np.asarray(pending.y), np.asarray(direct.y))
    assert pending.steps == direct.steps
    np.testing.assert_allclose(np.asarray(pending.y), [2.0, 0.5], rtol=0, atol=1e-9)


def test_value_is_taken_after_the_solver_is_compiled(monkeypatch):
    order = []
    init = solvers._Compiled.__init__

    def compiling(self, *a, **k):
        init(self, *a, **k)
        order.append("compiled")

    result = PendingArray.result

    def taking(self):
        order.append("taken")
        return result(self)

    monkeypatch.setattr(solvers._Compiled, "__init__", compiling)
    monkeypatch.setattr(PendingArray, "result", taking)
    _solve(PendingArray(lambda: DATA, DATA.shape, DATA.dtype))
    assert order == ["compiled", "taken"]
    # a second solve of the same problem, its steps cached: the value is taken all the same
    cache = CompiledSteps()
    _solve(DATA, cache)
    order.clear()
    out = _solve(PendingArray(lambda: DATA, DATA.shape, DATA.dtype), cache)
    assert order == ["taken"] and out.result == optx.RESULTS.successful


def test_thread_error_is_raised_in_the_caller():
    def boom():
        raise ValueError("no eye image")

    with pytest.raises(ValueError, match="no eye image"):
        _solve(PendingArray(boom, DATA.shape, DATA.dtype))


def test_value_of_another_type_than_announced_is_refused():
    with pytest.raises(TypeError, match="announced float32"):
        _solve(PendingArray(lambda: DATA, DATA.shape, jnp.float32))


def test_failed_compile_waits_for_the_pending_thread(monkeypatch):
    import time

    done = []

    def slow():
        time.sleep(0.2)
        done.append(True)
        return DATA

    def broken(self, *a, **k):
        raise RuntimeError("trace failed")

    monkeypatch.setattr(solvers._Compiled, "__init__", broken)
    with pytest.raises(RuntimeError, match="trace failed"):
        _solve(PendingArray(slow, DATA.shape, DATA.dtype))
    assert done == [True]  # joined before the error left the solve
