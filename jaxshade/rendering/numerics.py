"""Guarded arithmetic for the JAX stages: finite values *and* finite gradients everywhere.

Padded rows (zeros) and degenerate geometry reach divisions and square roots; each is guarded
with the double-``where`` pattern (the inner ``where`` keeps the untaken branch finite, so its
gradient is not NaN), and broadcasting is explicit (:func:`lift`), so the package runs under
``jax_numpy_rank_promotion="raise"``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import jax.numpy as jnp

if TYPE_CHECKING:  # annotations only: strings, never evaluated (__future__)
    from jaxtyping import Array, Float

_TINY = 1e-30


def lift(v: Array, ndim: int) -> Array:
    """``v`` with leading unit axes up to ``ndim`` dimensions: explicit broadcasting.

    The package never relies on implicit rank promotion, so it runs under
    ``jax_numpy_rank_promotion="raise"`` (the test suite's setting).
    """
    return jnp.reshape(v, (1,) * (ndim - jnp.ndim(v)) + jnp.shape(v))


def safe_norm(x: Float[Array, "... 3"], axis: int = -1) -> Float[Array, "..."]:
    """|x| with a zero (not NaN) gradient at x = 0."""
    sq = jnp.sum(x * x, axis=axis)
    ok = sq > _TINY
    return jnp.where(ok, jnp.sqrt(jnp.where(ok, sq, 1.0)), 0.0)


def safe_normalize(x: Float[Array, "... 3"], axis: int = -1) -> Float[Array, "... 3"]:
    """x / |x|, and 0 (with finite gradients) where x = 0."""
    n = safe_norm(x, axis=axis)
    ok = n > 0
    safe = jnp.expand_dims(jnp.where(ok, n, 1.0), axis)
    return jnp.where(jnp.expand_dims(ok, axis), x / safe, 0.0)


def safe_divide(num, den, fallback=0.0):
    """num / den where den != 0, else ``fallback``; gradients stay finite."""
    ok = den != 0
    return jnp.where(ok, num / jnp.where(ok, den, 1.0), fallback)
