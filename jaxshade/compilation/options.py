"""XLA's compile options for jaxshade's programs: compile fast, they run for milliseconds.

A render or a fit step runs for milliseconds, but XLA's CPU compiler spends seconds on it: its
default pipeline (the fusion emitters, LLVM at -O3) is tuned for programs that run long.
jaxshade's programs are compiled once per process (or read from the persistent cache), so on
the CPU they are compiled with ``xla_cpu_use_fusion_emitters=False`` (XLA's older loop emitter
for fusions) and ``xla_backend_optimization_level=1`` (LLVM at -O1). Measured on the 2-core
machine (``experiments/README.md``, "Time to first answer"; ``experiments/compile_stages.py``):
the cube-on-floor 128² image compiles in 4.0-4.4 s instead of 6.1-6.7 s and runs in 6.0 ms
(6.5 ms with XLA's defaults); the fit's solver step in 5.9-8.2 s instead of 11.4 s, running
20.6 ms a step instead of 14.0. Images agree with XLA's defaults to rounding
(tests/test_xla_options.py).

``JAXSHADE_XLA`` chooses: ``fast-compile`` (the default) the options above; ``fastest-compile``
LLVM at -O0 as well (the step compiles in 3.7-4.7 s and a cold ``fit-light`` takes 10.9-12.7 s
instead of 14.2-15.8 s, but the image runs 3x slower and the step 2.6x: a poor trade for a
global search or a sun study, which run their programs thousands of times); ``default``
XLA's own defaults (for long batch runs, where run time counts more than compile time). When
``JAXSHADE_XLA`` is unset, a single local fit (``fitting.search.LocalSearch``, the first stage of
``fit-light``) prefers ``fastest-compile`` (:func:`preferring`): its steps run a few dozen
times. Other backends (GPU) always get XLA's defaults. The options are part of the persistent
cache's key, so the settings never share a compiled program.
"""

from __future__ import annotations

import contextlib
import contextvars
import functools
import os
from typing import Any

ENV_VAR = "JAXSHADE_XLA"
FAST_COMPILE = "fast-compile"
FASTEST_COMPILE = "fastest-compile"
DEFAULT = "default"
CPU_FAST_COMPILE: dict[str, Any] = {
    "xla_cpu_use_fusion_emitters": False,
    "xla_backend_optimization_level": 1,
}
_CPU_OPTIONS = {FAST_COMPILE: CPU_FAST_COMPILE,
                FASTEST_COMPILE: {**CPU_FAST_COMPILE, "xla_backend_optimization_level": 0},
                DEFAULT: {}}  # fmt: skip


_PREFERRED: contextvars.ContextVar[str | None] = contextvars.ContextVar("jaxshade_xla",
                                                                       default=None)


def setting() -> str:
    """``$JAXSHADE_XLA`` lower-cased when it names a setting (ValueError on another value);
    when unset or empty, the innermost :func:`preferring`'s, else ``fast-compile``."""
    value = os.environ.get(ENV_VAR, "").strip().lower()
    if not value:
        return _PREFERRED.get() or FAST_COMPILE
    if value not in _CPU_OPTIONS:
        raise ValueError(f"{ENV_VAR}={os.environ[ENV_VAR]!r}: expected one of "
                         + ", ".join(repr(k) for k in _CPU_OPTIONS))  # fmt: skip
    return value


@contextlib.contextmanager
def preferring(value: str):
    """Within the block, programs compile with setting ``value`` unless ``$JAXSHADE_XLA``
    names one (the user's choice wins). For work that runs its programs a few dozen times
    only, where compile time is all: a single local fit (``fitting.search.LocalSearch``) prefers
    ``fastest-compile``."""
    if value not in _CPU_OPTIONS:
        raise ValueError(f"preferring({value!r}): expected one of "
                         + ", ".join(repr(k) for k in _CPU_OPTIONS))  # fmt: skip
    token = _PREFERRED.set(value)
    try:
        yield
    finally:
        _PREFERRED.reset(token)


@functools.cache
def _for(value: str, backend: str) -> tuple[tuple[str, Any], ...]:
    opts = dict(_CPU_OPTIONS[value])
    if not opts or backend != "cpu":
        return ()
    import jax
    import numpy as np

    from . import folder as program_folder

    # a jaxlib that took the options once takes them again: with the program store on, its
    # acceptance is noted there, and a later process skips the probe's trace, lowering and
    # compile (~45 ms of a warm render, whose own program then needs no compiler at all)
    mark = program_folder.note_path("xla-options", f"{value};{sorted(opts.items())!r};{backend}")
    if mark is not None and mark.exists():
        return tuple(opts.items())
    try:  # an XLA without these options (older or newer jaxlib) rejects them: use its defaults
        jax.jit(lambda x: x + 1, compiler_options=opts).lower(np.float32(0)).compile()
    except Exception:  # noqa: BLE001 - any refusal means: compile with XLA's defaults
        return ()
    if mark is not None:
        program_folder.write_note(mark)
    return tuple(opts.items())


def options_key() -> tuple[tuple[str, Any], ...]:
    """:func:`compiler_options` as a hashable tuple: what tells compiled programs apart."""
    import jax

    return _for(setting(), jax.default_backend())


def compiler_options() -> dict[str, Any]:
    """The ``compiler_options`` for ``jax.jit`` of jaxshade's programs (see the module doc)."""
    return dict(options_key())


def jit(fun=None, /, **kwargs):
    """``jax.jit(fun, compiler_options=compiler_options(), **kwargs)``, made on first use (so
    that importing a module compiles nothing: the persistent cache must be turned on before a
    process's first compile); usable as a decorator (``functools.partial(jit, static_argnums=0)``).
    """
    if fun is None:
        return functools.partial(jit, **kwargs)
    return _LazyJit(fun, kwargs)


class _LazyJit:
    """A ``jax.jit`` of ``fun`` made on the first call or attribute access (``.lower`` ...).

    JAX accepts ``compiler_options`` on a top-level jit only: called inside another trace (the
    image inside a fit step, whose own jit carries the options), the plain ``jax.jit`` is used.
    """

    def __init__(self, fun, kwargs: dict[str, Any]) -> None:
        self._fun, self._kwargs = fun, kwargs
        self._tops: dict[tuple, Any] = {}  # per options (the setting may change in a process)
        self._nested = None
        functools.update_wrapper(self, fun)

    def _get(self):
        key = options_key()
        if key not in self._tops:
            import jax

            self._tops[key] = jax.jit(self._fun, compiler_options=dict(key), **self._kwargs)
        return self._tops[key]

    def __call__(self, *args, **kwargs):
        if _tracing(args, kwargs):
            if self._nested is None:
                import jax

                self._nested = jax.jit(self._fun, **self._kwargs)
            return self._nested(*args, **kwargs)
        return self._get()(*args, **kwargs)

    def __getattr__(self, name: str):
        if name.startswith("_"):
            raise AttributeError(name)
        return getattr(self._get(), name)


def _tracing(args, kwargs) -> bool:
    """Whether a call happens inside a JAX trace (jit, vmap, grad ...)."""
    import jax

    try:
        from jax._src.core import trace_state_clean
    except ImportError:  # no such private helper: a traced argument says it
        leaves = jax.tree_util.tree_leaves((args, kwargs))
        return any(isinstance(x, jax.core.Tracer) for x in leaves)
    return not trace_state_clean()
