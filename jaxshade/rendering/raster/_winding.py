"""Integer winding at sample centres: which fragment contains each sample point.

Shared by the exact mode (one sample per pixel, at its centre, for the interior ids) and the
``ssK`` mode (K x K samples per pixel). Purely integer and discrete: its gradient is zero.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp

from ._layout import cross_layout, tiny_for
from .layer import Layer

if TYPE_CHECKING:  # annotations only: strings, never evaluated (__future__)
    from jaxtyping import Array, Bool, Float, Int


def fragment_orientation(layer: Layer, xy: Float[Array, "V 2"]) -> Int[Array, " F"]:
    """+1 or -1 per fragment so that (sign) x (raw Green integral) is a non-negative area.

    The raw integral Σ_e ∫ clamp(i + 1 - x, 0, 1) dy sums, over all columns, to -∮ x dy, the
    negated shoelace area; so the sign is -sign(shoelace). Degenerate (zero-area) fragments get
    +1. Holes need no special case: within a fragment their rings run opposite to the outer one.
    """
    area2 = signed_areas(layer, jax.lax.stop_gradient(xy))
    return jnp.where(area2 > 0, -1, 1).astype(jnp.int32)


def signed_areas(layer: Layer, xy: Float[Array, "V 2"]) -> Float[Array, " F"]:
    """Twice the signed (shoelace) area of every fragment, in pixels² (y down)."""
    n_frag = layer.n_frag
    p0, p1 = xy[layer.edges[:, 0]], xy[layer.edges[:, 1]]
    term = p0[:, 0] * p1[:, 1] - p1[:, 0] * p0[:, 1]
    seg = jnp.where(layer.edge_frag >= 0, layer.edge_frag, n_frag)
    return jax.ops.segment_sum(term, seg, num_segments=n_frag + 1)[:n_frag]


def centre_ids(
    layer: Layer, ends: Endpoints, orient: Int[Array, " F"], k: int = 1
) -> tuple[Int[Array, "rows cols"], Int[Array, ""]]:
    """Fragment containing each sample centre (m + 0.5, n + 0.5) of the layer's image refined
    k times (rows = k H, cols = k W), or -1.

    ``ends`` are the edge endpoints in *sample* units (pixel coordinates times k). Each edge
    crossing the line y = m + 0.5 under the half-open rule min(y0, y1) <= y < max(y0, y1), at
    x_c, adds sign(dy) * orient at column clip(ceil(x_c - 0.5), 0, cols) of an integer
    accumulator, so the cumulative sum along the row is the winding number of the sample
    (nonzero rule). One int32 carries two counts: each crossing adds sign * (f + 1 + M) with M =
    n_frag + 1, so the sum is v + M * nw with nw the number of fragments containing the point
    and v = Σ (f + 1) of them; a sample belongs to fragment v - 1 exactly when the sum lies in
    [M + 1, M + n_frag] (one fragment). Zero or several fragments (overlap by roundoff on a
    shared edge) give -1.

    Returns ``(ids, needed)``: ``needed`` is the number of slots this layer required, so
    ``needed > n_slots`` means coverage would be dropped (the caller reports it).
    """
    x0, y0, x1, y1 = (jax.lax.stop_gradient(a) for a in ends)
    edge_frag, n_frag, n_slots = layer.edge_frag, layer.n_frag, layer.n_slots
    rows, cols = layer.height * k, layer.width * k
    valid = edge_frag >= 0
    tiny = tiny_for(x0.dtype)
    lay = cross_layout(jnp, x0, y0, x1, y1, valid, rows, cols, tiny)
    ends = jnp.cumsum(lay.n_slots)
    needed = ends[-1] if ends.shape[0] else jnp.int32(0)
    s = jnp.arange(n_slots, dtype=jnp.int32)
    e = jnp.searchsorted(ends, s, side="right").astype(jnp.int32)
    in_use = e < ends.shape[0]
    e = jnp.minimum(e, max(ends.shape[0] - 1, 0))
    k = s - (ends[e] - lay.n_slots[e])
    m = lay.row_lo[e] + k
    ex0, ey0, ex1, ey1 = x0[e], y0[e], x1[e], y1[e]
    yc = m.astype(x0.dtype) + 0.5
    crosses = in_use & (jnp.minimum(ey0, ey1) <= yc) & (yc < jnp.maximum(ey0, ey1))
    dy = ey1 - ey0
    dy_safe = jnp.where(crosses, dy, 1.0)
    xc = ex0 + (yc - ey0) * (ex1 - ex0) / dy_safe
    col = jnp.clip(jnp.ceil(xc - 0.5), 0, cols).astype(jnp.int32)
    f = edge_frag[e]
    big = n_frag + 1
    # one extra +1 entry so that padding (and n_frag = 0) index something
    orient_ext = jnp.concatenate([orient, jnp.ones((1,), orient.dtype)])
    sign = jnp.where(dy > 0, 1, -1) * orient_ext[jnp.where(f >= 0, f, n_frag)]
    val = jnp.where(crosses, sign * (f + 1 + big), 0).astype(jnp.int32)
    row = jnp.where(crosses, m, rows)  # out of range: dropped
    acc = jnp.zeros((rows, cols + 1), jnp.int32).at[row, col].add(val, mode="drop")
    tot = jnp.cumsum(acc, axis=1)[:, :cols]
    v = tot - big
    ids = jnp.where((v >= 1) & (v <= n_frag), v - 1, -1).astype(jnp.int32)
    return ids, needed.astype(jnp.int32)


class Endpoints(NamedTuple):
    """Edge endpoints (x0, y0) -> (x1, y1), each (E,); padding edges read vertex 0."""

    x0: Float[Array, " E"]
    y0: Float[Array, " E"]
    x1: Float[Array, " E"]
    y1: Float[Array, " E"]

    def scaled(self, k: int) -> Endpoints:
        return Endpoints(*(a * k for a in self))


def edge_endpoints(layer: Layer, xy: Float[Array, "V 2"]) -> Endpoints:
    """Endpoints of every edge of the layer at ``xy``; padding edges read vertex 0 (unused)."""
    e = jnp.where((layer.edge_frag >= 0)[:, None], layer.edges, 0)
    p0, p1 = xy[e[:, 0]], xy[e[:, 1]]
    return Endpoints(p0[:, 0], p0[:, 1], p1[:, 0], p1[:, 1])


def checked_overflow(
    value: Array, needed: Int[Array, ""], n_slots: int, *, throw: bool, where: str, sizer: str
) -> tuple[Array, Bool[Array, ""]]:
    """``(value, overflow)`` with ``overflow = needed > n_slots``; with ``throw``, ``value``
    raises (``eqx.error_if``) where the layer overflows, naming ``where`` and the strategy
    whose ``sized`` recounts the slots (``sizer``, e.g. ``"ExactCoverage()"``)."""
    overflow = needed > n_slots
    if throw:
        value = eqx.error_if(
            value,
            overflow,
            f"{where}: the layer needs more slots than n_slots; "
            f"recompute n_slots with {sizer}.sized(layer, xy)",
        )
    return value, overflow
