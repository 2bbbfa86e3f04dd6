"""Small, generic test helpers: one tolerance check with a readable report, one finite difference.

Import as ``from helpers import ...`` (``tests/`` is on pytest's ``pythonpath``, see pyproject).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np


def assert_allclose_with_report(actual, expected, *, rtol: float, atol: float, what: str) -> None:
    """Assert |actual − expected| ≤ atol + rtol·|expected| elementwise (shapes must match).

    On failure the message names ``what``, how many entries fail, the worst absolute and
    relative errors and where they are, and the tolerances used.
    """
    a = np.asarray(actual, dtype=np.float64)
    e = np.asarray(expected, dtype=np.float64)
    if a.shape != e.shape:
        raise AssertionError(f"{what}: shape {a.shape} != expected shape {e.shape}")
    nan_mismatch = np.isnan(a) != np.isnan(e)
    err = np.abs(a - e)
    err = np.where(np.isnan(a) & np.isnan(e), 0.0, err)
    bound = atol + rtol * np.abs(e)
    bad = nan_mismatch | ~(err <= bound)
    if not bad.any():
        return
    rel = err / np.maximum(np.abs(e), np.finfo(np.float64).tiny)
    worst = np.unravel_index(int(np.nanargmax(np.where(bad, err, -1.0))), a.shape) if a.ndim else ()
    raise AssertionError(
        f"{what}: {int(bad.sum())} of {a.size} entries out of tolerance "
        f"(rtol={rtol:g}, atol={atol:g}); worst abs error {float(np.nanmax(err[bad])):.3e} "
        f"at index {tuple(int(i) for i in worst)}: actual {float(a[worst]):.17g}, "
        f"expected {float(e[worst]):.17g}; worst rel error {float(np.nanmax(rel[bad])):.3e}"
    )


def central_fd(f: Callable[[np.ndarray], np.ndarray], x, h: float) -> np.ndarray:
    """Central finite-difference derivative of f at x: (f(x + h e_i) − f(x − h e_i)) / 2h.

    Args:
        f: maps an array shaped like x to an array (or a scalar); evaluated 2·x.size times.
        x: the point (any shape), copied to float64.
        h: the step, in the units of x.

    Returns:
        The Jacobian, shape ``f(x).shape + x.shape`` (the gradient for a scalar f).
    """
    x = np.array(x, dtype=np.float64)
    cols = []
    for i in range(x.size):
        step = np.zeros(x.size)
        step[i] = h
        step = step.reshape(x.shape)
        fp = np.asarray(f(x + step), dtype=np.float64)
        fm = np.asarray(f(x - step), dtype=np.float64)
        cols.append((fp - fm) / (2.0 * h))
    jac = np.stack(cols, axis=-1)
    return jac.reshape(jac.shape[:-1] + x.shape)
