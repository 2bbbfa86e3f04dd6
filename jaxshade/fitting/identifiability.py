"""What the images determine: the numerical rank of a residual's Jacobian and its row space.

For a residual r(x) (x: n unknowns, e.g. a flattened bump table; r: m values) with Jacobian
J = ∂r/∂x at a point, the images determine the directions of x along J's right singular
vectors whose singular values are not negligible:

    determined = #{ i : s_i > τ · s_max }            (τ: the relative rank tolerance)

and the *determined subspace* is the span of those k right singular vectors V_k (n × k,
orthonormal). Every other direction changes the residual by at most τ · s_max per unit step:
to first order the data say nothing about it. The *determination map* of unknown j is
‖V_kᵀ e_j‖², the squared length of the projection of its unit vector on the determined
subspace: 1 when x_j is fully determined, 0 when no datum sees it (a texel no pixel centre
falls near), in between when x_j is only seen in combination with others.

Two strategies (:class:`DenseSVD`, :class:`GramEigh`) compute the same thing:

- :class:`DenseSVD`: J by ``jax.jacfwd`` (m × n, formed), then its SVD. Exact to rounding;
  for small problems (the default up to 2**22 Jacobian entries).
- :class:`GramEigh`: the n × n Gram matrix G = JᵀJ accumulated from blocks of ``block``
  basis vectors, each block one vmapped JVP (J E_b, m × block) and one vmapped VJP
  (Jᵀ (J E_b)); then ``eigh(G)``, s_i = sqrt(λ_i). The m × n Jacobian is never formed
  (memory: n² for G plus m × block), so it serves large tables (64 × 64 = 4,096 unknowns:
  G is 134 MB). Squaring J squares its condition number: eigenvalues below about
  1e-14 · λ_max are rounding noise, so τ must be ≥ 1e-7 here (:data:`MIN_GRAM_TOLERANCE`).

The default τ = 1e-6 (:data:`DEFAULT_TOLERANCE`) sits far above both methods' rounding
floors and far below the singular values of anything a pixel sees in float64 renders; in the
bump views measured (``experiments/bump_identifiability.py``) the spectrum mostly has a gap
of many decades around it, so the count does not depend on its exact value — but not always:
seen 10° above the plane, 38 of 960 singular values lie between 1e-6 and 1e-5 of the largest
(weakly seen directions), and the count is 938 at τ = 1e-6, 900 at 1e-5. Compare counts at
the same τ (``fit-bump`` reports it as ``rank_tolerance``).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import equinox as eqx
import jax
import jax.numpy as jnp
import jax.tree_util as jtu
import numpy as np

if TYPE_CHECKING:  # annotations only: strings, never evaluated (__future__)
    from jaxtyping import Array, Float

DEFAULT_TOLERANCE = 1e-6
MIN_GRAM_TOLERANCE = 1e-7
_DENSE_ENTRIES = 2**22


@dataclass(frozen=True)
class Identifiability:
    """The rank analysis of a Jacobian J (m × n) at one point.

    - ``singular_values``: shape (n,), descending (s_i of J; zeros padded when m < n).
    - ``basis``: shape (n, k), orthonormal columns spanning the determined subspace.
    - ``rank_tolerance``: τ; ``method``: the strategy's name (``"dense-svd"``, ``"gram-eigh"``).
    """

    singular_values: Float[np.ndarray, " n"]
    basis: Float[np.ndarray, "n k"]
    rank_tolerance: float
    method: str

    @property
    def unknowns(self) -> int:
        return int(self.basis.shape[0])

    @property
    def determined(self) -> int:
        return int(self.basis.shape[1])

    @property
    def undetermined(self) -> int:
        return self.unknowns - self.determined

    @property
    def determination(self) -> Float[np.ndarray, " n"]:
        """Per unknown, ‖V_kᵀ e_j‖² ∈ [0, 1] (1: fully determined, 0: unseen). Shape (n,)."""
        return np.clip(np.sum(self.basis**2, axis=1), 0.0, 1.0)

    def project(self, v: Float[np.ndarray, " n"]) -> Float[np.ndarray, " n"]:
        """The component of ``v`` (shape (n,)) in the determined subspace."""
        return self.basis @ (self.basis.T @ np.asarray(v, dtype=np.float64))


def rank_from_singular_values(s: Float[np.ndarray, " n"], tolerance: float) -> int:
    """#{s_i > tolerance · max(s)} (0 when every s_i is 0)."""
    s = np.asarray(s, dtype=np.float64)
    top = float(np.max(s)) if s.size else 0.0
    if top <= 0:
        return 0
    return int(np.sum(s > tolerance * top))


def _check_tolerance(tolerance: float, minimum: float, where: str) -> float:
    if not (isinstance(tolerance, int | float) and math.isfinite(tolerance)):
        raise ValueError(f"{where}: rank tolerance must be a finite number, got {tolerance!r}")
    if not minimum <= tolerance < 1:
        raise ValueError(
            f"{where}: rank tolerance {tolerance:g} must be in [{minimum:g}, 1) (below "
            f"{minimum:g} the method's rounding noise would count as determined)"
        )
    return float(tolerance)


class AbstractRankMethod(eqx.Module):
    """A strategy that computes the :class:`Identifiability` of ``fn`` at ``x``."""

    def __call__(self, fn: Callable, x: Array, tolerance: float) -> Identifiability:
        raise NotImplementedError


def as_traced_fn(fn: Callable) -> jtu.Partial:
    """``fn`` as an argument a ``jax.jit``-ed function can take: a ``jax.tree_util.Partial``.

    The compiled programs here are module-level functions of ``(fn, x)``, so they compile once
    per *kind* of residual: a ``Partial(f, *data)`` whose ``f`` compares equal across calls
    (a module-level function, or a frozen dataclass of static keys) and whose ``data`` are
    arrays of the same shapes reuses the compiled program, new values and all. Any other
    callable is wrapped as ``Partial(fn)``: a closure made afresh traces afresh.
    """
    return fn if isinstance(fn, jtu.Partial) else jtu.Partial(fn)


@jax.jit
def _jacfwd(fn, x):
    return jax.jacfwd(fn)(x).reshape(-1, x.size)


@functools.partial(jax.jit, static_argnums=(2,))
def _jac_blocks(fn, x, block: int):
    n = x.size
    n_blocks = -(-n // block)
    _, f_jvp = jax.linearize(fn, x)

    def cols(start):
        e = jax.nn.one_hot(start + jnp.arange(block), n, dtype=x.dtype)
        return jax.vmap(f_jvp)(e)

    jt = jax.lax.map(cols, jnp.arange(n_blocks) * block)  # (blocks, block, m)
    return jt.reshape(n_blocks * block, -1)[:n].T


def dense_jacobian(fn: Callable, x: Array, block: int | None = None) -> Float[Array, "m n"]:
    """J = ∂fn/∂x at x, formed: ``jax.jacfwd`` (``block=None``), or the same columns in
    ``lax.map``-ed blocks of ``block`` vmapped JVPs (bounded memory for the tangents)."""
    fn = as_traced_fn(fn)
    if block is None:
        return _jacfwd(fn, x)
    return _jac_blocks(fn, x, int(block))


class DenseSVD(AbstractRankMethod):
    """J (m × n, formed densely by :func:`dense_jacobian`), then ``numpy.linalg.svd``.

    ``block``: ``None`` for ``jax.jacfwd``; an int for JVPs in blocks of that many columns.
    """

    block: int | None = None

    def __call__(self, fn: Callable, x: Array, tolerance: float) -> Identifiability:
        tolerance = _check_tolerance(tolerance, np.finfo(np.float64).eps * 16, "DenseSVD")
        jac = np.asarray(dense_jacobian(fn, x, self.block), dtype=np.float64)
        _, s, vt = np.linalg.svd(jac, full_matrices=False)
        s = np.concatenate([s, np.zeros(x.size - s.size)])
        k = rank_from_singular_values(s, tolerance)
        return Identifiability(s, vt[:k].T.copy(), tolerance, "dense-svd")


class AbstractGram(eqx.Module):
    """A strategy for G = JᵀJ without forming J densely: ``build(fn, n)`` returns a
    callable ``x -> (G, r, g)`` with G (n × n), r = fn(x) (m,), g = Jᵀ r (n,)."""

    def build(self, fn: Callable, n: int) -> Callable[[Array], tuple[Array, Array, Array]]:
        raise NotImplementedError


class BlockGram(AbstractGram):
    """G's columns in blocks of ``block`` basis vectors: per block one vmapped JVP (J E_b,
    m × block) and one vmapped transpose (Jᵀ J E_b), in a ``lax.map`` loop after one
    ``jax.linearize``. n JVPs and n VJPs; memory m × block, never m × n. Works for any fn."""

    block: int = 64

    def build(self, fn: Callable, n: int) -> Callable[[Array], tuple[Array, Array, Array]]:
        return gram_function(fn, n, self.block)


def gram_function(
    fn: Callable, n: int, block: int = 64
) -> Callable[[Array], tuple[Array, Array, Array]]:
    """A compiled ``x -> (G, r, g)`` by :class:`BlockGram` (build once, call often)."""
    if isinstance(block, bool) or not isinstance(block, int) or block < 1:
        raise ValueError(f"gram_function: block must be a positive int, got {block!r}")
    fn, block = as_traced_fn(fn), min(block, n)
    return functools.partial(_block_gram, fn, block=block)


@functools.partial(jax.jit, static_argnames=("block",))
def _block_gram(fn, x, *, block: int):
    n = x.size
    n_blocks = -(-n // block)
    r, f_jvp = jax.linearize(fn, x)
    f_t = jax.linear_transpose(f_jvp, x)

    def cols(start):
        e = jax.nn.one_hot(start + jnp.arange(block), n, dtype=x.dtype)  # rows ≥ n: zero
        jv = jax.vmap(f_jvp)(e)
        return jax.vmap(lambda u: f_t(u)[0])(jv)

    g_blocks = jax.lax.map(cols, jnp.arange(n_blocks) * block)
    gram = g_blocks.reshape(n_blocks * block, n)[:n]
    return 0.5 * (gram + gram.T), r, f_t(r)[0]


def gram_matrix(fn: Callable, x: Array, block: int = 64) -> tuple[Array, Array, Array]:
    """``gram_function(fn, x.size, block)(x)``: (G, r, g) at one point."""
    return gram_function(fn, x.size, block)(x)


class GramEigh(AbstractRankMethod):
    """G = JᵀJ by the strategy ``gram`` (default :class:`BlockGram`), then ``eigh(G)``.
    ``block`` is a shorthand for ``gram=BlockGram(block)``."""

    block: int = 64
    gram: AbstractGram | None = None

    def __call__(self, fn: Callable, x: Array, tolerance: float) -> Identifiability:
        strategy = self.gram if self.gram is not None else BlockGram(self.block)
        gram, _, _ = strategy.build(fn, x.size)(x)
        return identifiability_from_gram(np.asarray(gram), tolerance)


def identifiability_from_gram(
    gram: Float[np.ndarray, "n n"], tolerance: float
) -> Identifiability:
    """The :class:`Identifiability` of any J with JᵀJ = ``gram`` (symmetric, n × n)."""
    tolerance = _check_tolerance(tolerance, MIN_GRAM_TOLERANCE, "GramEigh")
    lam, vec = np.linalg.eigh(np.asarray(gram, dtype=np.float64))
    lam, vec = lam[::-1], vec[:, ::-1]
    s = np.sqrt(np.maximum(lam, 0.0))
    k = rank_from_singular_values(s, tolerance)
    return Identifiability(s, vec[:, :k].copy(), tolerance, "gram-eigh")


def default_rank_method(n_unknowns: int, n_residuals: int) -> AbstractRankMethod:
    """:class:`DenseSVD` up to 2**22 Jacobian entries, else :class:`GramEigh`."""
    if n_unknowns * n_residuals <= _DENSE_ENTRIES:
        return DenseSVD()
    return GramEigh()


def identifiability(
    fn: Callable[[Float[Array, " n"]], Float[Array, " m"]],
    x: Float[Array, " n"],
    *,
    tolerance: float = DEFAULT_TOLERANCE,
    method: AbstractRankMethod | None = None,
) -> Identifiability:
    """The rank analysis of ``fn``'s Jacobian at ``x`` (see the module docstring).

    **Arguments:** ``fn``, a jit-able map from a flat vector of n unknowns to m residuals;
    ``x``, shape (n,); ``tolerance``, τ (relative to the largest singular value);
    ``method``, :class:`DenseSVD` or :class:`GramEigh` (``None``: by size).
    """
    x = jnp.asarray(x)
    if x.ndim != 1 or x.size == 0:
        raise ValueError(f"identifiability: x must be a non-empty flat vector, got {x.shape}")
    if method is None:
        m = int(np.prod(jax.eval_shape(fn, x).shape))
        method = default_rank_method(x.size, m)
    return method(fn, x, tolerance)
