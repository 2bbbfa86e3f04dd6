"""Receivers shared among worker processes: the clipper's one parallel loop.

Every receiver's fragments depend only on the clipper's set-up (polygons, sources, candidate
lists), never on another receiver's, so :func:`map_receivers` may compute them in any process,
in any order and in blocks of any receivers; it returns them in receiver order, so the
topology (planes interned in fragment order) is the same, bit for bit, for any number of
workers.

Processes start with ``fork`` where the platform has it and JAX is not imported (JAX's threads
do not survive a fork), else ``spawn`` (the set-up is then pickled to each worker). The pool
lives for one call: starting it costs ~0.05 s with ``fork`` and ~1 s with ``spawn``.
"""

from __future__ import annotations

import contextlib
import gc
import multiprocessing
import os
import sys
import threading
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor
from typing import Any

import numpy as np

CHUNKS_PER_WORKER = 8  # contiguous receiver ranges per worker (balances uneven receivers)
MIN_RECEIVERS_PER_CHUNK = 16
AUTO_MIN_POLYGONS = 2000  # below this a pool's start-up costs more than it saves
AUTO_MAX_WORKERS = 4
# receivers per call of the block function: the clipper batches its array work over a block
# (a block's result does not depend on which receivers share it)
BLOCK = 256

_STATE: dict[str, Any] = {}  # in a worker: the function and set-up of the current pool


def usable_cores() -> int:
    """The cores this process may run on (its CPU affinity where the platform tells it, as in
    a container or under ``taskset``; else the machine's count), at least 1: what the worker
    pools here and the reference path's threads size themselves to."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on every platform (macOS, Windows)
        return os.cpu_count() or 1


def _init(fn: Callable, setup: Any) -> None:
    _STATE["fn"], _STATE["setup"] = fn, setup
    # A worker lives for one map and makes its fragments from acyclic objects (arrays, GEOS
    # geometries, frozen dataclasses), all freed by their reference counts: the cyclic
    # collector would only walk them, again and again, as they pile up (0.15 s of a sun's
    # 4.2 s of worker time at 10,001 polygons, 0.7 s of the camera's 12.8 s)
    gc.disable()


_FREEZE_LOCK = threading.Lock()
_FREEZE_DEPTH = [0]
_ENABLED = [True]  # the collector's state when the outermost frozen_heap began


@contextlib.contextmanager
def frozen_heap() -> Iterator[None]:
    """Within the block the cyclic garbage collector does not run, and what is alive when it
    starts (and at any nested start) is out of its reach (``gc.freeze``): a topology makes
    hundreds of thousands of acyclic objects (freed by their reference counts), and each
    collection would walk them and the whole scene; a forked worker's would also copy the
    scene's memory page by page (writing its objects' headers). At the end of the outermost
    block the heap is unfrozen, with what the block made, into the oldest generation, and the
    collector is as it was: a cycle made meanwhile (the clipper makes none) is collected by
    the next full collection. A process that froze objects itself is left as it is."""
    with _FREEZE_LOCK:
        if _FREEZE_DEPTH[0] == 0 and gc.get_freeze_count() > 0:  # someone else's freeze
            owner = None
        else:
            owner = _FREEZE_DEPTH[0] == 0
            if owner:
                _ENABLED[0] = gc.isenabled()
                gc.disable()
            _FREEZE_DEPTH[0] += 1
            gc.freeze()
    try:
        yield
    finally:
        if owner is not None:
            with _FREEZE_LOCK:
                _FREEZE_DEPTH[0] -= 1
                if _FREEZE_DEPTH[0] == 0:
                    # what the block made joins the oldest generation with the rest (freeze,
                    # then unfreeze: two list splices), so the first young collection after
                    # it does not walk the new topology's objects (0.11 s at 10,001 polygons)
                    gc.freeze()
                    gc.unfreeze()
                    if _ENABLED[0]:
                        gc.enable()


def _run(bounds: tuple[int, int]) -> list:
    return _blocks(_STATE["fn"], _STATE["setup"], *bounds)


def _blocks(fn: Callable[[Any, int, int], list], setup: Any, lo: int, hi: int) -> list:
    """``fn(setup, a, b)`` over lo..hi in blocks of at most :data:`BLOCK`, concatenated."""
    return [f for a in range(lo, hi, BLOCK) for f in fn(setup, a, min(a + BLOCK, hi))]


def _context():
    methods = multiprocessing.get_all_start_methods()
    if "fork" in methods and "jax" not in sys.modules:
        return multiprocessing.get_context("fork")
    return multiprocessing.get_context("spawn")


def auto_workers(n_polygons: int) -> int:
    """The worker count the command line uses: 1 below :data:`AUTO_MIN_POLYGONS` polygons,
    else the cores this process may use, at most :data:`AUTO_MAX_WORKERS`. (Any count gives
    the same topology; this only chooses the speed.)"""
    if n_polygons < AUTO_MIN_POLYGONS:
        return 1
    return max(1, min(usable_cores(), AUTO_MAX_WORKERS))


def chunk_bounds(n: int, workers: int) -> list[tuple[int, int]]:
    """Contiguous ranges [lo, hi) covering 0..n, about ``CHUNKS_PER_WORKER`` per worker."""
    k = max(1, min(workers * CHUNKS_PER_WORKER, n // MIN_RECEIVERS_PER_CHUNK))
    cuts = np.linspace(0, n, k + 1).round().astype(int)
    return [(int(a), int(b)) for a, b in zip(cuts[:-1], cuts[1:], strict=True) if b > a]


def map_receivers(fn: Callable[[Any, int, int], list], setup: Any, n: int, workers: int) -> list:
    """``fn(setup, lo, hi)`` (the list for receivers lo..hi-1, in order) over blocks of at
    most :data:`BLOCK` receivers covering 0..n, concatenated in receiver order.

    ``workers`` > 1 runs the ranges of :func:`chunk_bounds` in that many processes (``fn``
    must be a module-level function and ``setup`` picklable for ``spawn``); an exception in a
    worker is raised here.
    """
    bounds = chunk_bounds(n, workers)
    if workers <= 1 or len(bounds) < 2:
        return _blocks(fn, setup, 0, n)
    with frozen_heap(), ProcessPoolExecutor(min(workers, len(bounds)), mp_context=_context(),
                                            initializer=_init, initargs=(fn, setup)) as ex:
        parts = list(ex.map(_run, bounds))
    return [f for p in parts for f in p]
