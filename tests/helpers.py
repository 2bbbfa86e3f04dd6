"""Small, generic test helpers: one tolerance check with a readable report, one finite
difference, and a real ``dask scheduler`` with ``dask worker`` processes started separately.

Import as ``from helpers import ...`` (``tests/`` is on pytest's ``pythonpath``, see pyproject).
"""

from __future__ import annotations

import contextlib
import json
import os
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent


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


@contextlib.contextmanager
def dask_processes(tmp_path: Path, n_workers: int) -> Iterator[str]:
    """A ``dask scheduler`` and ``n_workers`` one-thread ``dask worker`` processes, started as
    a user would (separate processes, loopback only, the repository on their PYTHONPATH);
    yields the scheduler's address once every worker has joined, and stops them all after."""
    env = {**os.environ, "PYTHONPATH": f"{ROOT}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
    quiet = {"env": env, "stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    sf = tmp_path / "scheduler.json"
    procs = [subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--host",
                               "127.0.0.1", "--port", "0", "--no-dashboard", "--scheduler-file",
                               str(sf)], **quiet)]  # fmt: skip
    try:
        for _ in range(600):
            if sf.exists() and sf.stat().st_size:
                break
            time.sleep(0.1)
        address = json.loads(sf.read_text())["address"]
        procs += [subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", address,
                                    "--nthreads", "1", "--host", "127.0.0.1", "--no-dashboard"],
                                   **quiet) for _ in range(n_workers)]  # fmt: skip
        from distributed import Client

        with Client(address, timeout=60) as c:
            c.wait_for_workers(n_workers, timeout=120)
        yield address
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            p.wait(timeout=30)
