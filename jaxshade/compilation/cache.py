"""The persistent compilation cache: compiled XLA programs kept on disk between processes.

``shared/spec/cli.md``: compiled programs are stored in the user's cache folder for jaxshade
(``platformdirs.user_cache_dir("jaxshade")``, e.g. ``~/.cache/jaxshade`` on Linux);
``JAXSHADE_CACHE_DIR`` names another folder, ``JAXSHADE_CACHE_DIR=off`` disables the cache.
The command-line verbs that use JAX call :func:`enable_compilation_cache` before their first
compilation; a script may call it too. This module imports JAX only inside that function, so
:func:`cache_dir` costs nothing.
"""

from __future__ import annotations

import os
from pathlib import Path

ENV_VAR = "JAXSHADE_CACHE_DIR"
OFF = "off"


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
