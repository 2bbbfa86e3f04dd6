"""Compiling jaxshade's JAX programs once: options, caches and stored programs.

* :mod:`.options`: XLA's compile options for jaxshade's programs (``JAXSHADE_XLA``) and the
  lazily made ``jit``;
* :mod:`.cache`: the persistent compilation cache (``JAXSHADE_CACHE_DIR``, ``off``);
* :mod:`.store`: lowered programs and compiled executables kept between processes;
* :mod:`.prefetch`: stored executables read ahead in a thread for a command run again.

Nothing here imports JAX at import time: the programs are made on first use, after the cache
is turned on.
"""
