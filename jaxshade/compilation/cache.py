"""The persistent compilation cache: compiled XLA programs kept on disk between processes.

Compiled programs are stored in the user's cache folder for jaxshade
(``platformdirs.user_cache_dir("jaxshade")``, e.g. ``~/.cache/jaxshade`` on Linux);
``JAXSHADE_CACHE_DIR`` names another folder, ``JAXSHADE_CACHE_DIR=off`` disables the cache
(``docs/cli.md``). It is on by default, in Python as on the command line: the command-line
verbs that use JAX call :func:`enable_compilation_cache` before their first compilation, and
the library calls :func:`use_default_cache` when a script makes its first
:class:`~jaxshade.Renderer` or :class:`~jaxshade.LitAreas`, so a script run again compiles
nothing. A script that compiles other JAX code first (JAX decides once per process whether it
uses the cache) calls :func:`enable_compilation_cache` at its start. This module imports JAX
only inside those functions, so :func:`cache_dir` costs nothing.
"""

from __future__ import annotations

import os
from pathlib import Path

from ..io import stages

ENV_VAR = "JAXSHADE_CACHE_DIR"
OFF = "off"
_DECIDED = [False]  # whether this process has chosen its cache (on, off or the user's own)


def cache_dir(path: str | os.PathLike | None = None) -> Path | None:
    """The folder the cache would use, or ``None`` when it is disabled.

    ``path`` (when given) wins; otherwise ``$JAXSHADE_CACHE_DIR``; otherwise the user's cache
    folder for jaxshade. The value ``"off"`` (any case, either source) means no cache; an
    empty ``$JAXSHADE_CACHE_DIR`` counts as unset.
    """
    chosen = os.fspath(path) if path is not None else os.environ.get(ENV_VAR, "")
    if chosen.strip().lower() == OFF:
        return None
    if chosen.strip():
        return Path(chosen).expanduser()
    import platformdirs

    return Path(platformdirs.user_cache_dir("jaxshade"))


def enable_compilation_cache(path: str | os.PathLike | None = None) -> Path | None:
    """Turn on JAX's persistent compilation cache in :func:`cache_dir` ``(path)``.

    Creates the folder, points ``jax_compilation_cache_dir`` at it and sets the minimum
    compile time to 0 s and no minimum entry size, so the small programs of a fit step are
    cached as well as the render. Returns the folder, or ``None`` (and changes nothing) when
    the cache is off. Call it before the first compilation of the process: JAX decides once
    whether a process uses the cache. Also turns on the store of lowered programs and their
    compiled executables (:mod:`jaxshade.compilation.store`) in the folder's ``programs/``, so a
    later process skips tracing and lowering as well.
    """
    _DECIDED[0] = True
    stages.listen_to_jax()  # only with JAXSHADE_STAGE_TIMES set (measurements)
    folder = cache_dir(path)
    if folder is None:
        return None
    folder.mkdir(parents=True, exist_ok=True)
    import jax

    jax.config.update("jax_compilation_cache_dir", str(folder))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", -1)
    from . import store as program_store

    program_store.use_folder(folder / "programs")  # the lowered programs, beside the compiled
    return folder


def use_default_cache() -> Path | None:
    """The library's default, once per process: :func:`enable_compilation_cache` in its
    default folder, unless the process has already chosen (an earlier call, or a JAX cache
    folder the user set with ``jax.config.update("jax_compilation_cache_dir", ...)``, which
    is left as it is). ``JAXSHADE_CACHE_DIR=off`` opts out. Returns the folder turned on now,
    else ``None``."""
    if _DECIDED[0]:
        return None
    _DECIDED[0] = True
    import jax

    if jax.config.jax_compilation_cache_dir:  # the user's own cache: theirs to manage
        return None
    return enable_compilation_cache()
