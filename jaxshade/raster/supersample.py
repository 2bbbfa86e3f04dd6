"""The named cheaper mode ``ssK``: K x K point samples per pixel (``--coverage ssK``).

Sample (a, b) of pixel (i, j) sits at (i + (a + 0.5) / K, j + (b + 0.5) / K): the centres of a
K x K stratification. Each sample takes the fragment whose nonzero winding number at that point
is 1 (integer arithmetic, the same crossing scheme as the exact mode's interior ids, run on the
K-times finer grid). Coverage is the fraction of samples in each fragment, so its gradient with
respect to the vertices is identically zero: that is what comparing it with ``exact`` shows.
"""

from __future__ import annotations

from collections.abc import Callable

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, Bool, Float, Int

from ._layout import check_k
from ._winding import (
    centre_ids,
    check_layer_shapes,
    edge_endpoints,
    fragment_orientation,
    overflow_flag,
)


class SampledCoverage(eqx.Module):
    """Per-sample fragment ids of one layer (``ids[HK, WK]``, -1 none) and the slot report."""

    ids: Int[Array, "HK WK"]
    k: int = eqx.field(static=True)
    needed: Int[Array, ""]
    overflow: Bool[Array, ""]

    @property
    def shape(self) -> tuple[int, int]:
        return self.ids.shape[0] // self.k, self.ids.shape[1] // self.k

    def weighted(
        self, s_at: Callable[[Int[Array, "..."], Int[Array, "..."], Int[Array, "..."]], Array]
    ) -> Float[Array, "H W"]:
        """Mean over each pixel's samples of S(fragment of the sample, pixel); 0 where none.

        ``s_at(frag, row, col)`` gets integer arrays of shape (H K, W K) with pixel rows/cols.
        """
        h, w = self.shape
        k = self.k
        rows = jnp.repeat(jnp.arange(h), k)[:, None] * jnp.ones((1, w * k), jnp.int32)
        cols = jnp.repeat(jnp.arange(w), k)[None, :] * jnp.ones((h * k, 1), jnp.int32)
        inside = self.ids >= 0
        vals = jnp.where(inside, s_at(jnp.where(inside, self.ids, 0), rows, cols), 0)
        return vals.reshape(h, k, w, k).mean(axis=(1, 3))

    def weighted_dense(self, s: Float[Array, "F H W"]) -> Float[Array, "H W"]:
        return self.weighted(lambda f, r, c: s[f, r, c])

    def image(self) -> Float[Array, "H W"]:
        """Fraction of each pixel's samples that lie in some fragment of the layer."""
        h, w = self.shape
        k = self.k
        return (self.ids >= 0).reshape(h, k, w, k).mean(axis=(1, 3))


def supersampled_coverage(
    xy: Float[Array, "V 2"],
    edges: Int[Array, "E 2"],
    edge_frag: Int[Array, " E"],
    n_frag: int,
    height: int,
    width: int,
    k: int,
    n_slots: int | None = None,
    *,
    throw: bool = True,
) -> SampledCoverage:
    """K x K point-sampled coverage of a layer. Arguments as in ``exact_coverage``;
    ``n_slots`` from ``bucket_size(count_supersample_slots(..., k))``, or ``None`` for the
    static worst case E x height x k (always enough, but proportionally more work)."""
    check_layer_shapes(
        xy,
        edges,
        edge_frag,
        n_frag,
        height,
        width,
        1 if n_slots is None else n_slots,
        "supersampled_coverage",
    )
    k = check_k(k, "supersampled_coverage")
    if n_slots is None:
        # no data-dependent count available under tracing: the static worst case, every edge
        # crossing every sample row (correct, but pass a counted n_slots to save the work)
        n_slots = int(edges.shape[0]) * height * k
    orient = fragment_orientation(xy, edges, edge_frag, n_frag)
    x0, y0, x1, y1 = (a * k for a in edge_endpoints(xy, edges, edge_frag))
    ids, needed = centre_ids(
        x0, y0, x1, y1, edge_frag, orient, n_frag, height * k, width * k, n_slots
    )
    overflow = overflow_flag(needed, n_slots)
    if throw:
        ids = eqx.error_if(
            ids,
            overflow,
            "supersampled_coverage: the layer needs more slots than n_slots; "
            "recompute n_slots with bucket_size(count_supersample_slots(...))",
        )
    return SampledCoverage(ids, k, needed, overflow)


def supersampled_ids(
    xy: Float[Array, "V 2"],
    edges: Int[Array, "E 2"],
    edge_frag: Int[Array, " E"],
    n_frag: int,
    height: int,
    width: int,
    k: int,
    n_slots: int | None = None,
    *,
    throw: bool = True,
) -> Int[Array, "HK WK"]:
    """Fragment containing each of the K x K samples of every pixel (-1: none)."""
    return supersampled_coverage(
        xy, edges, edge_frag, n_frag, height, width, k, n_slots, throw=throw
    ).ids


def supersampled_coverage_image(
    xy: Float[Array, "V 2"],
    edges: Int[Array, "E 2"],
    edge_frag: Int[Array, " E"],
    n_frag: int,
    height: int,
    width: int,
    k: int,
    n_slots: int | None = None,
    *,
    throw: bool = True,
) -> Float[Array, "H W"]:
    """Fraction of each pixel's K x K samples inside the layer (zero gradient in ``xy``)."""
    return supersampled_coverage(
        xy, edges, edge_frag, n_frag, height, width, k, n_slots, throw=throw
    ).image()
