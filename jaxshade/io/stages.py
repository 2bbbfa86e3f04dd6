"""Where one process spends its time, written to a file at exit: for measuring, not for users.

With ``JAXSHADE_STAGE_TIMES=FILE`` in the environment, a process adds up the seconds of its
stages and writes them to ``FILE`` as one JSON object when it exits:

* ``topology``: inside :func:`jaxshade.compute_topology` (the exact clipper, any caller);
* ``trace``, ``lower``, ``compile``: JAX's own ``jax.monitoring`` durations (tracing to a
  jaxpr, lowering to StableHLO, the backend compile or, warm, the persistent cache's read),
  counted from the moment jaxshade sets JAX up (:func:`listen_to_jax`, called before the
  first compile by :func:`jaxshade.enable_compilation_cache` and the library's default cache);
* ``hits``, ``misses``: the persistent compilation cache's lookups;
* ``jax_imported``: whether the process imported JAX at all; ``jax_listened``: whether it
  did so through jaxshade's set-up (else the JAX stages were not seen).

``experiments/time_to_answer.py`` runs each command as a fresh process with it set. Without
the variable nothing is recorded and every call here is a dictionary lookup.
"""

from __future__ import annotations

import atexit
import functools
import json
import os
import sys
import time
from collections.abc import Callable
from typing import Any, TypeVar

ENV_VAR = "JAXSHADE_STAGE_TIMES"
_JAX_STAGES = {
    "/jax/core/compile/jaxpr_trace_duration": "trace",
    "/jax/core/compile/jaxpr_to_mlir_module_duration": "lower",
    "/jax/core/compile/backend_compile_duration": "compile",
}
_TIMES: dict[str, Any] = {}
_STATE = {"on": bool(os.environ.get(ENV_VAR)), "listening": False, "depth": 0}
F = TypeVar("F", bound=Callable[..., Any])


def _write() -> None:
    import multiprocessing

    path = os.environ.get(ENV_VAR)
    if not path or multiprocessing.parent_process() is not None:
        return  # worker processes inherit the variable: only the command itself reports
    out = {"topology": 0.0, "trace": 0.0, "lower": 0.0, "compile": 0.0, "hits": 0,
           "misses": 0, **_TIMES, "jax_imported": "jax" in sys.modules,
           "jax_listened": _STATE["listening"]}  # fmt: skip
    with open(path, "w", encoding="utf-8") as f:
        json.dump(out, f)


if _STATE["on"]:
    atexit.register(_write)


def add(stage: str, amount: float) -> None:
    """Add ``amount`` (seconds, or a count) to ``stage`` when recording is on."""
    if _STATE["on"]:
        _TIMES[stage] = _TIMES.get(stage, 0) + amount


def timed(stage: str) -> Callable[[F], F]:
    """Decorator: the wrapped function's wall time counts to ``stage`` (outermost call only,
    so a function that calls itself is not counted twice)."""

    def wrap(fn: F) -> F:
        @functools.wraps(fn)
        def inner(*args, **kwargs):
            if not _STATE["on"] or _STATE["depth"]:
                return fn(*args, **kwargs)
            _STATE["depth"] += 1
            t = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                _STATE["depth"] -= 1
                add(stage, time.perf_counter() - t)

        return inner  # type: ignore[return-value]

    return wrap


def listen_to_jax() -> None:
    """Count JAX's tracing, lowering and compile times and cache lookups from now on (once
    per process; nothing when recording is off). Imports JAX: call it where jaxshade sets JAX
    up anyway, before the first compile."""
    if not _STATE["on"] or _STATE["listening"]:
        return
    import jax

    def on_duration(name: str, secs: float, **_: Any) -> None:
        if name in _JAX_STAGES:
            add(_JAX_STAGES[name], secs)

    def on_event(name: str, **_: Any) -> None:
        if name == "/jax/compilation_cache/cache_hits":
            add("hits", 1)
        elif name == "/jax/compilation_cache/cache_misses":
            add("misses", 1)

    jax.monitoring.register_event_duration_secs_listener(on_duration)
    jax.monitoring.register_event_listener(on_event)
    _STATE["listening"] = True
