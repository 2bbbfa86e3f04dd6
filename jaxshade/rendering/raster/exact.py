"""Exact box-filtered coverage of one layer, sparse over boundary cells, differentiable in xy.

``c_fp = area(fragment f ∩ pixel square p)`` (``docs/image-model.md``), computed from
Green's theorem: the area of f in cell (i, j) is

    orient_f * Σ_{edges e of f} ∫_{y in [j, j+1]} clamp(i + 1 - x_e(y), 0, 1) dy.

Each edge is cut into *pieces*, one per cell (column c, row r) it crosses; a piece with signed
y-extent dy and mean x̄ adds dy * (c + 1 - x̄) to its own cell and dy to every cell right of it
in the row. Pieces left of the image (x < 0) only add their dy, from column 0 on; pieces right of
it or outside the rows add nothing visible. Sorting the pieces by (fragment, row, column) and
running segmented scans gives, at the last piece of each (fragment, cell) group,

    c = Σ_{pieces in the row with column <= c} dy  -  Σ_{pieces in cell c} dy * (x̄ - c),

the exact coverage; the scans restart at every (fragment, row), so float32 roundoff stays local.
Pixels where no piece of their covering fragment lies are whole: they come from the integer
winding at pixel centres (``_winding.centre_ids``).

Work is O(n_slots log n_slots + H W), with n_slots ~ 3 x (edge lengths in cells) + rows of
the parts left of the image: never edges x pixels. Conventions: ``docs/conventions.md``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import jax
import jax.numpy as jnp

from ._layout import exact_layout, roundoff_eps, strip, tiny_for
from ._winding import Endpoints, centre_ids, checked_overflow, edge_endpoints, fragment_orientation
from .layer import AbstractLayerCoverage, CellValuesAt, Layer, ValuesAt, check_layer_and_xy

if TYPE_CHECKING:  # annotations only: strings, never evaluated (__future__)
    from jaxtyping import Array, Bool, Float, Int


class LayerCoverage(AbstractLayerCoverage):
    """Sparse exact coverage of one layer of disjoint fragments.

    Boundary entries (length S = n_slots): ``cell_frag`` (-1 unused), ``cell_row``,
    ``cell_col``, ``cell_cov`` = area of fragment ∩ pixel square (pixels², in [0, 1]). Every
    (fragment, pixel) pair touched by the fragment's boundary has exactly one entry; unused
    entries have frag -1, row = col = 0, cov = 0. An entry may also exist (with its exact, possibly
    0 or 1, area) for a cell the boundary only passes near.

    ``interior[row, col]``: the fragment covering the pixel entirely where that fragment has no
    entry there, else -1. Then for any per-(fragment, pixel) value S,

        Σ_f c_fp S_f(p) = Σ_entries cov * S(frag, row, col) + [interior >= 0] S(interior, p).

    ``needed``: slots the layer required; ``overflow = needed > S`` means coverage was dropped
    (raised as an error when the call had ``throw=True``).
    """

    cell_frag: Int[Array, " S"]
    cell_row: Int[Array, " S"]
    cell_col: Int[Array, " S"]
    cell_cov: Float[Array, " S"]
    interior: Int[Array, "H W"]
    needed: Int[Array, ""]
    overflow: Bool[Array, ""]

    @property
    def shape(self) -> tuple[int, int]:
        return self.interior.shape

    def weighted(self, s_at: CellValuesAt) -> Float[Array, "H W"]:
        """Σ_f c_fp S_f(p) for S given as a vectorised function ``s_at(frag, row, col)``.

        ``s_at`` receives integer arrays of equal shape (always valid fragment indices; masked
        entries are passed fragment 0 and their result discarded) and returns S there.
        """
        h, w = self.shape
        ok = self.cell_frag >= 0
        f = jnp.where(ok, self.cell_frag, 0)
        s_cells = jnp.where(ok, s_at(f, self.cell_row, self.cell_col), 0)
        img = jnp.zeros((h, w), self.cell_cov.dtype)
        img = img.at[self.cell_row, self.cell_col].add(self.cell_cov * s_cells)
        rows, cols = jnp.meshgrid(jnp.arange(h), jnp.arange(w), indexing="ij")
        inside = self.interior >= 0
        s_int = s_at(jnp.where(inside, self.interior, 0), rows, cols)
        return img + jnp.where(inside, s_int, 0)

    def image(self) -> Float[Array, "H W"]:
        """Σ_f c_fp: the layer's total coverage per pixel (1 minus the background weight)."""
        h, w = self.shape
        img = jnp.zeros((h, w), self.cell_cov.dtype)
        img = img.at[self.cell_row, self.cell_col].add(self.cell_cov)
        return img + (self.interior >= 0).astype(img.dtype)

    def shade(self, values: ValuesAt, dtype) -> tuple[Float[Array, "H W 3"], Float[Array, "H W"]]:
        """Interior pixels: one fragment covers the pixel, shaded at its centre; boundary
        entries: the exact partial coverage of one fragment in one pixel times its value."""
        h, w = self.shape
        cols_c, rows_c = self.centres(dtype)
        inside = self.interior >= 0
        vals = values(jnp.maximum(self.interior, 0), cols_c, rows_c)
        img = jnp.where(inside[..., None], vals, 0.0)
        cov = inside.astype(dtype)
        used = self.cell_frag >= 0
        r = jnp.clip(self.cell_row, 0, h - 1)
        c = jnp.clip(self.cell_col, 0, w - 1)
        bval = values(jnp.maximum(self.cell_frag, 0), c.astype(dtype) + 0.5, r.astype(dtype) + 0.5)
        wgt = jnp.where(used, self.cell_cov, 0.0)
        img = img.at[r, c].add(wgt[:, None] * bval)
        cov = cov.at[r, c].add(wgt)
        return img, cov


# where-based max / min / clip: at a tie the gradient goes wholly to one branch (jnp.maximum
# would split it 0.5 / 0.5, which at a vertex on a grid line is no one-sided derivative at all).
def _max(a, b):
    return jnp.where(a >= b, a, b)


def _min(a, b):
    return jnp.where(a <= b, a, b)


def _clip01(v):
    return jnp.where(v < 0.0, 0.0, jnp.where(v > 1.0, 1.0, v))


def _segmented_cumsum(v: Float[Array, " S"], start: Bool[Array, " S"]) -> Float[Array, " S"]:
    """Inclusive prefix sums of ``v`` restarting at every ``start``, with local roundoff.

    A plain global cumsum would carry the running total of all earlier segments (error growing
    with the slot count in float32). Instead each segment's first value is reduced by the
    previous segment's own total (a per-segment sum, local), so the global running sum restarts
    from ~0 at every segment start and stays as small as one segment's partial sums; the
    roundoff it drifts by is measured at each segment start and removed. Same locality as a
    segmented ``lax.associative_scan``, at a fraction of its compile time.
    """
    n = v.shape[0]
    seg = jnp.cumsum(start) - 1
    total = jax.ops.segment_sum(v, seg, num_segments=n)
    prev_total = jnp.where(start & (seg > 0), total[jnp.maximum(seg - 1, 0)], 0.0)
    run = jnp.cumsum(v - prev_total)
    # just before segment k the running sum is total_{k-1} up to roundoff: remove the drift
    before = jnp.concatenate([jnp.zeros((1,), v.dtype), run[:-1]])
    drift = (
        jnp.zeros((n,), v.dtype).at[jnp.where(start, seg, n)].set(before - prev_total, mode="drop")
    )
    return run - drift[seg]


def exact_coverage(layer: Layer, xy: Float[Array, "V 2"], *, throw: bool = True) -> LayerCoverage:
    """Exact sparse coverage of a layer (see :class:`LayerCoverage`); differentiable in ``xy``.

    Args:
        layer: the layer's edges and static sizes; ``layer.n_slots`` from
            :meth:`~jaxshade.rendering.raster.ExactCoverage.sized` (or
            ``bucket_size(count_slots(...))``).
        xy: vertex positions in image coordinates (pixels, y down); carries the gradients.
        throw: raise (``eqx.error_if``) when the layer needs more than ``n_slots`` slots;
            with ``throw=False`` the result's ``overflow`` flag says so instead.
    """
    check_layer_and_xy(layer, xy, "exact_coverage")
    ends = edge_endpoints(layer, xy)
    orient = fragment_orientation(layer, xy)
    slots = _slot_cells(layer, ends)
    pdy, pq = _pieces(layer, ends, slots)
    cell_frag, cell_row, cell_col, cov = _cell_sums(layer, slots, pdy, pq, orient)
    ids, needed_c = centre_ids(layer, ends, orient)
    # interior: winding at pixel centres, unless that fragment has an entry there
    h, w = layer.height, layer.width
    live = cell_frag >= 0
    hit = live & (ids[cell_row, cell_col] == cell_frag)
    has = jnp.zeros((h, w), bool).at[jnp.where(live, cell_row, h), cell_col].max(hit, mode="drop")
    interior = jnp.where(has, -1, ids)
    needed = jnp.maximum(slots.needed, needed_c)
    cov, overflow = checked_overflow(cov, needed, layer.n_slots, throw=throw,
                                     where="exact_coverage", sizer="ExactCoverage()")
    return LayerCoverage(cell_frag=cell_frag, cell_row=cell_row, cell_col=cell_col,
                         cell_cov=cov, interior=interior, needed=needed, overflow=overflow)


def exact_needed(layer: Layer, xy: Float[Array, "V 2"]) -> Int[Array, ""]:
    """The slots :func:`exact_coverage` needs for ``layer`` at ``xy`` (its ``needed``), without
    tracing the coverage itself: the slot layout and the centre-winding pass only (what the
    fits' compiled steps test at every trial point)."""
    check_layer_and_xy(layer, xy, "exact_needed")
    ends = edge_endpoints(layer, xy)
    _, needed_c = centre_ids(layer, ends, fragment_orientation(layer, xy))
    return jnp.maximum(_slot_cells(layer, ends).needed, needed_c)


class _Slots(NamedTuple):
    """Slot s -> (edge e, cell (col, row)); ``ok``: the slot holds a visible cell."""

    e: Int[Array, " S"]
    col: Int[Array, " S"]
    row: Int[Array, " S"]
    ok: Bool[Array, " S"]
    is_left: Bool[Array, " S"]
    needed: Int[Array, ""]


def _slot_cells(layer: Layer, ends: Endpoints) -> _Slots:
    """Enumerate the (edge, cell) slots: each edge's middle cells, then its left-part rows."""
    height, width, n_slots = layer.height, layer.width, layer.n_slots
    valid = layer.edge_frag >= 0
    sx0, sy0, sx1, sy1 = (jax.lax.stop_gradient(a) for a in ends)
    dtype = sx0.dtype
    tiny = tiny_for(dtype)
    extent = jnp.maximum(jnp.maximum(jnp.abs(sx0), jnp.abs(sy0)),
                         jnp.maximum(jnp.abs(sx1), jnp.abs(sy1)))  # fmt: skip
    scale = max(height, width) + jnp.max(jnp.where(valid, extent, 0.0), initial=0.0)
    eps = roundoff_eps(dtype, height, width, 1.0) * scale
    lay = exact_layout(jnp, sx0, sy0, sx1, sy1, valid, height, width, eps, tiny)
    ends_c = jnp.cumsum(lay.n_slots)
    n_edges = layer.edges.shape[0]
    needed = (ends_c[-1] if ends_c.shape[0] else jnp.int32(0)).astype(jnp.int32)
    s = jnp.arange(n_slots, dtype=jnp.int32)
    e = jnp.searchsorted(ends_c, s, side="right").astype(jnp.int32)
    in_use = e < n_edges
    e = jnp.minimum(e, max(n_edges - 1, 0))
    k = s - (ends_c[e] - lay.n_slots[e])
    n_mid = 3 * lay.n_major[e]
    is_left = k >= n_mid
    major = lay.major_lo[e] + k // 3
    shallow = lay.shallow[e]
    # the minor-axis range of the middle part within the major cell, dilated by eps
    p0 = jnp.where(shallow, sx0[e], sy0[e])
    dp = jnp.where(shallow, sx1[e] - sx0[e], sy1[e] - sy0[e])
    q0 = jnp.where(shallow, sy0[e], sx0[e])
    dq = jnp.where(shallow, sy1[e] - sy0[e], sx1[e] - sx0[e])
    mj = major.astype(dtype)
    tl, th = strip(jnp, p0, dp, mj - eps, mj + 1.0 + eps, tiny)
    tl = jnp.maximum(tl, lay.t_lo[e])
    th = jnp.minimum(th, lay.t_hi[e])
    q_lo = jnp.minimum(q0 + tl * dq, q0 + th * dq)
    minor = jnp.clip(jnp.floor(q_lo - eps), -2, max(height, width) + 2).astype(jnp.int32)
    minor = minor + k % 3
    col = jnp.where(is_left, -1, jnp.where(shallow, major, minor))
    row = jnp.where(is_left, lay.left_row_lo[e] + (k - n_mid), jnp.where(shallow, minor, major))
    ok = in_use & (row >= 0) & (row < height) & (col >= -1) & (col < width)
    ok = ok & jnp.where(is_left, True, col >= 0)
    return _Slots(e, col, row, ok, is_left, needed)


def _pieces(layer: Layer, ends: Endpoints, sl: _Slots):
    """(dy, dy · mean local x) of the piece of each slot's edge in its cell (traced in ``xy``).

    The parameter t of each strip boundary is computed in global coordinates, by the same
    expression in both cells that share the boundary, so the pieces partition the edge
    exactly (no gap, no overlap, even for nearly axis-parallel edges). The endpoints are then
    evaluated in cell-local coordinates and clipped to the cell, which keeps roundoff small.
    """
    e, is_left = sl.e, sl.is_left
    dtype = ends.x0.dtype
    tiny = tiny_for(dtype)
    ex0, ey0, ex1, ey1 = ends.x0[e], ends.y0[e], ends.x1[e], ends.y1[e]
    dx, dy = ex1 - ex0, ey1 - ey0
    cx = jnp.maximum(sl.col, 0).astype(dtype)
    ry = sl.row.astype(dtype)
    # left slots: the strip x in [below the whole edge, 0); middle slots: [c, c + 1]
    below = jax.lax.stop_gradient(jnp.minimum(ex0, ex1)) - 1.0
    x_lo = jnp.where(is_left, below, cx)
    x_hi = jnp.where(is_left, 0.0, cx + 1.0)
    txl, txh = strip(jnp, ex0, dx, x_lo, x_hi, tiny)
    tyl, tyh = strip(jnp, ey0, dy, ry, ry + 1.0, tiny)
    t0 = _max(_max(txl, tyl), 0.0)
    t1 = _min(_min(txh, tyh), 1.0)
    nonempty = sl.ok & (t1 > t0)
    t0 = jnp.where(nonempty, t0, 0.0)
    t1 = jnp.where(nonempty, t1, 0.0)
    lx0, ly0 = ex0 - cx, ey0 - ry
    ya = _clip01(ly0 + t0 * dy)
    yb = _clip01(ly0 + t1 * dy)
    xa = _clip01(lx0 + t0 * dx)
    xb = _clip01(lx0 + t1 * dx)
    piece_dy = jnp.where(nonempty, yb - ya, 0.0)
    piece_q = jnp.where(nonempty & ~is_left, piece_dy * 0.5 * (xa + xb), 0.0)
    return piece_dy, piece_q


def _cell_sums(layer: Layer, sl: _Slots, piece_dy, piece_q, orient):
    """Sort the pieces by (fragment, row, column); segmented sums give each cell's coverage."""
    n_frag, n_slots = layer.n_frag, layer.n_slots
    dtype = piece_dy.dtype
    frag = jnp.where(sl.ok, layer.edge_frag[sl.e], n_frag)
    row_k = jnp.where(sl.ok, sl.row, 0)
    col_k = jnp.where(sl.ok, sl.col, 0)
    s = jnp.arange(n_slots, dtype=jnp.int32)
    sf, sr, sc, perm = jax.lax.sort((frag, row_k, col_k, s), num_keys=3)
    pdy, pq = piece_dy[perm], piece_q[perm]
    first = s == 0
    row_start = first | (sf != jnp.roll(sf, 1)) | (sr != jnp.roll(sr, 1))
    grp_start = row_start | (sc != jnp.roll(sc, 1))
    grp_last = jnp.roll(grp_start, -1) | (s == n_slots - 1)
    srow = _segmented_cumsum(pdy, row_start)
    sgrp = jax.ops.segment_sum(pq, jnp.cumsum(grp_start) - 1, num_segments=n_slots)
    sgrp = sgrp[jnp.cumsum(grp_start) - 1]  # group total, read at the group's last slot
    live = grp_last & (sf < n_frag) & (sc >= 0)
    orient_ext = jnp.concatenate([orient, jnp.ones((1,), orient.dtype)])  # index n_frag: pad
    sign = orient_ext[jnp.minimum(sf, n_frag)].astype(dtype)
    cov = jnp.where(live, sign * (srow - sgrp), 0.0)
    cell_frag = jnp.where(live, sf, -1).astype(jnp.int32)
    cell_row = jnp.where(live, sr, 0).astype(jnp.int32)
    cell_col = jnp.where(live, sc, 0).astype(jnp.int32)
    return cell_frag, cell_row, cell_col, cov


def coverage_image(layer: Layer, xy: Float[Array, "V 2"], *, throw: bool = True):
    """Σ_f c_fp per pixel (H, W): the exact total coverage of the layer (differentiable)."""
    return exact_coverage(layer, xy, throw=throw).image()


def _clamp_antiderivative(u):
    """G with G' = clamp(u, 0, 1), G(0) = 0."""
    return jnp.where(u <= 0, 0.0, jnp.where(u >= 1, u - 0.5, 0.5 * u * u))


def dense_coverage_debug(layer: Layer, xy: Float[Array, "V 2"]) -> Float[Array, "F H W"]:
    """Dense c_fp for every fragment and pixel, O(E H W): a debugging and testing aid only.

    Independent of the sparse path: each edge is clipped to each row strip in closed form and
    ∫ clamp(i + 1 - x, 0, 1) dy is taken with the antiderivative of the clamp, per column.
    """
    height, width, n_frag, edge_frag = layer.height, layer.width, layer.n_frag, layer.edge_frag
    x0, y0, x1, y1 = edge_endpoints(layer, xy)
    orient = fragment_orientation(layer, xy).astype(xy.dtype)
    j = jnp.arange(height, dtype=xy.dtype)[None, :]  # (1, H)
    ylo, yhi = jnp.minimum(y0, y1)[:, None], jnp.maximum(y0, y1)[:, None]
    a = jnp.clip(j, ylo, yhi)
    b = jnp.clip(j + 1.0, ylo, yhi)  # y-extent [a, b] of the edge in row j, as (E, H)
    dyt = (y1 - y0)[:, None]
    flat = dyt == 0
    dyt_s = jnp.where(flat, 1.0, dyt)
    xa = x0[:, None] + (a - y0[:, None]) / dyt_s * (x1 - x0)[:, None]
    xb = x0[:, None] + (b - y0[:, None]) / dyt_s * (x1 - x0)[:, None]
    sgn = jnp.where(dyt > 0, 1.0, -1.0)
    length = jnp.where(flat, 0.0, (b - a) * sgn)  # signed dy of the piece
    i = jnp.arange(width, dtype=xy.dtype)[None, None, :]
    ua = (i + 1.0) - xa[..., None]
    ub = (i + 1.0) - xb[..., None]
    du = ub - ua
    small = jnp.abs(du) < 1e-9
    du_s = jnp.where(small, 1.0, du)
    mean = jnp.where(
        small,
        jnp.clip(0.5 * (ua + ub), 0.0, 1.0),
        (_clamp_antiderivative(ub) - _clamp_antiderivative(ua)) / du_s,
    )
    contrib = length[..., None] * mean  # (E, H, W)
    seg = jnp.where(edge_frag >= 0, edge_frag, n_frag)
    per = jax.ops.segment_sum(contrib, seg, num_segments=n_frag + 1)[:n_frag]
    return per * orient[:, None, None]
