"""A sparse Jacobian from a few JVPs: column colouring for locally supported unknowns.

A bump table's pixel sees only a few texels: the bilinear lookup of F and of its central
differences one cell apart reads a 4 × 4 block of the (periodic) table around the pixel's
(u, v). Two texels whose periodic row *or* column distance is at least 4 are therefore never
read by the same pixel, and all the texels of one *colour* (:func:`table_colouring`: row
mod p_r, column mod p_c) can share one JVP: in ``J · Σ_{j∈q} e_j`` every residual holds the
derivative by the one texel of colour q it reads (or 0). A second JVP with weights
``1, 2, 3, …`` on the texels of colour q says which texel that was (the ratio of the two).
So with C colours (16 for tables whose sides divide by 4), 2·C JVPs give J exactly, stored
sparse as (m, C) values and column indices; G = JᵀJ and Jᵀr follow in numpy.

The locality is *verified*, not assumed: the ratios must be integers in range, and a third
JVP along a random direction must equal the sparse J times that direction (to 1e-9 of its
size). A renderer that reads wider (the bicubic interpolant, a smoothing ``filter``, several
polygons with different uv maps overlapping a pixel) fails the check and raises
:class:`ColouringError`; :class:`ColouredGram` then falls back to
:class:`~jaxshade.fitting.identifiability.BlockGram` when ``fallback`` is set.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import jax
import jax.numpy as jnp
import numpy as np

from .identifiability import AbstractGram, BlockGram, as_traced_fn

if TYPE_CHECKING:  # annotations only: strings, never evaluated (__future__)
    from jaxtyping import Array, Int


class ColouringError(ValueError):
    """The colouring does not separate the unknowns that some residual reads together."""


def _period(size: int, stencil: int) -> int:
    """The smallest divisor of ``size`` that is ≥ min(stencil, size)."""
    need = min(stencil, size)
    return next(d for d in range(need, size + 1) if size % d == 0)


def table_colouring(shape: tuple[int, int], stencil: int = 4) -> Int[np.ndarray, " n"]:
    """Colours of the texels of an (h, w) periodic table (flattened row-major), shape (n,).

    Texels of one colour are at least ``stencil`` cells apart (periodically) in rows or in
    columns: colour = (r mod p_r) · p_c + (c mod p_c), p the smallest divisor of the side
    that is ≥ ``stencil`` (the side itself when none is smaller).
    """
    h, w = shape
    pr, pc = _period(h, stencil), _period(w, stencil)
    r, c = np.mgrid[0:h, 0:w]
    return ((r % pr) * pc + (c % pc)).ravel()


def _tangents(colours: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """(2C + 1, n) tangents: C indicator sums, C weighted sums (weights 1..|q|), one random;
    and the (C, max|q| + 1) table from weight to unknown index (column 0: none)."""
    n, n_col = colours.size, int(colours.max()) + 1
    rank = np.zeros(n, dtype=np.int64)
    members = []
    for q in range(n_col):
        idx = np.flatnonzero(colours == q)
        rank[idx] = np.arange(1, idx.size + 1)
        members.append(idx)
    tan = np.zeros((2 * n_col + 1, n))
    tan[colours, np.arange(n)] = 1.0
    tan[n_col + colours, np.arange(n)] = rank
    tan[-1] = rng.uniform(0.5, 1.5, n)
    lookup = np.full((n_col, max(len(m) for m in members) + 1), -1, dtype=np.int64)
    for q, idx in enumerate(members):
        lookup[q, 1 : idx.size + 1] = idx
    return tan, lookup


def _decompress(y: np.ndarray, lookup: np.ndarray, n_col: int) -> tuple[np.ndarray, np.ndarray]:
    """(values, columns), each (m, C), from the 2C compressed JVPs ``y`` (2C + 1, m)."""
    y1, y2 = y[:n_col].T, y[n_col : 2 * n_col].T
    hit = np.abs(y1) > 1e-290
    ratio = np.where(hit, y2 / np.where(hit, y1, 1.0), 0.0)
    k = np.rint(ratio).astype(np.int64)
    bad = hit & ((np.abs(ratio - k) > 1e-6 * np.maximum(1.0, np.abs(ratio)))
                 | (k < 1) | (k >= lookup.shape[1]))  # fmt: skip
    if np.any(bad):
        raise ColouringError(
            f"coloured Jacobian: {int(bad.sum())} residuals read two unknowns of one colour "
            "(the colouring's locality assumption does not hold here)"
        )
    cols = np.where(hit, lookup[np.arange(n_col)[None, :], np.where(hit, k, 0)], -1)
    return np.where(hit, y1, 0.0), cols


def _gram(vals: np.ndarray, cols: np.ndarray, r: np.ndarray, n: int, chunk_entries=1 << 24):
    """G = JᵀJ (n × n) and g = Jᵀ r (n,) from the sparse J (values, columns (m, C))."""
    m, c = vals.shape
    safe = np.maximum(cols, 0)
    g = np.bincount(safe.ravel(), (vals * r[:, None]).ravel(), minlength=n)
    gram = np.zeros(n * n)
    rows = max(1, chunk_entries // (c * c))
    for s in range(0, m, rows):
        v, k = vals[s : s + rows], safe[s : s + rows]
        idx = (k[:, :, None] * n + k[:, None, :]).ravel()
        gram += np.bincount(idx, (v[:, :, None] * v[:, None, :]).ravel(), minlength=n * n)
    gram = gram.reshape(n, n)
    return 0.5 * (gram + gram.T), g


@jax.jit
def _jvps(fn, x, tangents):
    """(fn(x), J · tangents[i] for every row i), one linearisation."""
    r, f_jvp = jax.linearize(fn, x)
    return r, jax.vmap(f_jvp)(tangents.astype(x.dtype))


class ColouredGram(AbstractGram):
    """G = JᵀJ from a colour-compressed J (module docstring): 2·C + 1 JVPs per point.

    ``colours``: shape (n,), ints 0..C−1 (:func:`table_colouring` for a bump table).
    ``fallback``: on a failed locality check use :class:`BlockGram` instead of raising.
    """

    colours: tuple[int, ...]
    fallback: bool = True

    def build(self, fn: Callable, n: int) -> Callable[[Array], tuple[Array, Array, Array]]:
        colours = np.asarray(self.colours, dtype=np.int64)
        if colours.shape != (n,) or colours.min() < 0:
            raise ValueError(f"ColouredGram: colours must be n={n} non-negative ints")
        n_col = int(colours.max()) + 1
        tan, lookup = _tangents(colours, np.random.default_rng(0))
        tan_j = jnp.asarray(tan)
        fn = as_traced_fn(fn)
        state = {"blocks": None}

        def run(x):
            if state["blocks"] is not None:
                return state["blocks"](x)
            r, y = (np.asarray(a, dtype=np.float64) for a in _jvps(fn, x, tan_j))
            try:
                vals, cols = _decompress(y, lookup, n_col)
                probe = np.sum(np.where(cols >= 0, vals * tan[-1][np.maximum(cols, 0)], 0), 1)
                err = np.max(np.abs(probe - y[-1]))
                if not err <= 1e-9 * max(np.max(np.abs(y[-1])), 1e-300):
                    raise ColouringError(
                        f"coloured Jacobian: a random-direction JVP differs from the sparse "
                        f"J by {err:.3g} (max |Jv| {np.max(np.abs(y[-1])):.3g})"
                    )
            except ColouringError:
                if not self.fallback:
                    raise
                state["blocks"] = BlockGram().build(fn, n)
                return state["blocks"](x)
            gram, g = _gram(vals, cols, r, n)
            return gram, r, g

        return run
