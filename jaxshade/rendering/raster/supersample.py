"""The named cheaper mode ``ssK``: K x K point samples per pixel (``--coverage ssK``).

Sample (a, b) of pixel (i, j) sits at (i + (a + 0.5) / K, j + (b + 0.5) / K): the centres of a
K x K stratification. Each sample takes the fragment whose nonzero winding number at that point
is 1 (integer arithmetic, the same crossing scheme as the exact mode's interior ids, run on the
K-times finer grid). Coverage is the fraction of samples in each fragment, so its gradient with
respect to the vertices is identically zero: that is what comparing it with ``exact`` shows.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import equinox as eqx
import jax
import jax.numpy as jnp

from ._layout import check_k
from ._winding import centre_ids, checked_overflow, edge_endpoints, fragment_orientation
from .layer import AbstractLayerCoverage, CellValuesAt, Layer, ValuesAt, check_layer_and_xy

if TYPE_CHECKING:  # annotations only: strings, never evaluated (__future__)
    from jaxtyping import Array, Bool, Float, Int


class SampledCoverage(AbstractLayerCoverage):
    """Per-sample fragment ids of one layer (``ids[HK, WK]``, -1 none) and the slot report."""

    ids: Int[Array, "HK WK"]
    k: int = eqx.field(static=True)
    needed: Int[Array, ""]
    overflow: Bool[Array, ""]

    @property
    def shape(self) -> tuple[int, int]:
        return self.ids.shape[0] // self.k, self.ids.shape[1] // self.k

    def weighted(self, s_at: CellValuesAt) -> Float[Array, "H W"]:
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

    def image(self) -> Float[Array, "H W"]:
        """Fraction of each pixel's samples that lie in some fragment of the layer."""
        h, w = self.shape
        k = self.k
        return (self.ids >= 0).reshape(h, k, w, k).mean(axis=(1, 3))

    def shade(self, values: ValuesAt, dtype) -> tuple[Float[Array, "H W 3"], Float[Array, "H W"]]:
        """Mean over each pixel's K x K samples of the value (at the pixel centre) of the
        sample's fragment; a loop over samples, so compile time is independent of K."""
        h, w = self.shape
        k = self.k
        cols_c, rows_c = self.centres(dtype)
        ids = self.ids.reshape(h, k, w, k).transpose(0, 2, 1, 3).reshape(h, w, k * k)

        def one_sample(s, carry):
            img, cnt = carry
            idx = jax.lax.dynamic_index_in_dim(ids, s, axis=2, keepdims=False)
            hit = idx >= 0
            img = img + jnp.where(hit[..., None], values(jnp.maximum(idx, 0), cols_c, rows_c), 0.0)
            return img, cnt + hit

        zero = (jnp.zeros((h, w, 3), dtype), jnp.zeros((h, w), dtype))
        img, cnt = jax.lax.fori_loop(0, k * k, one_sample, zero)
        return img / (k * k), cnt / (k * k)


def supersampled_coverage(
    layer: Layer, xy: Float[Array, "V 2"], k: int, *, throw: bool = True
) -> SampledCoverage:
    """K x K point-sampled coverage of a layer. ``layer.n_slots`` from
    :meth:`~jaxshade.rendering.raster.SupersampledCoverage.sized`; a layer without a counted size
    (``n_slots == 1``, the :class:`Layer` default) gets the static worst case E x H x K
    (always enough, but proportionally more work)."""
    check_layer_and_xy(layer, xy, "supersampled_coverage")
    k = check_k(k, "supersampled_coverage")
    if layer.n_slots == 1:
        # no data-dependent count available under tracing: the static worst case, every edge
        # crossing every sample row (correct, but pass a counted n_slots to save the work)
        layer = layer.with_slots(int(layer.edges.shape[0]) * layer.height * k)
    orient = fragment_orientation(layer, xy)
    ids, needed = centre_ids(layer, edge_endpoints(layer, xy).scaled(k), orient, k)
    ids, overflow = checked_overflow(ids, needed, layer.n_slots, throw=throw,
                                     where="supersampled_coverage", sizer="SupersampledCoverage(k)")
    return SampledCoverage(ids=ids, k=k, needed=needed, overflow=overflow)


def supersampled_ids(
    layer: Layer, xy: Float[Array, "V 2"], k: int, *, throw: bool = True
) -> Int[Array, "HK WK"]:
    """Fragment containing each of the K x K samples of every pixel (-1: none)."""
    return supersampled_coverage(layer, xy, k, throw=throw).ids


def supersampled_coverage_image(
    layer: Layer, xy: Float[Array, "V 2"], k: int, *, throw: bool = True
) -> Float[Array, "H W"]:
    """Fraction of each pixel's K x K samples inside the layer (zero gradient in ``xy``)."""
    return supersampled_coverage(layer, xy, k, throw=throw).image()
