"""Slot layout shared by the exact and the supersampled rasterizers, and the numpy-side helpers.

A *slot* is one unit of static-shape work: one (edge, cell) pair for the exact mode, one (edge,
sample row) pair for the crossing (winding) pass. Every edge gets a number of slots that grows
with its length in cells inside the image; the total is bucketed to a static ``n_slots`` so that
``jax.jit`` compiles once per bucket.

The per-edge counts are written once, generically over ``xp`` (``numpy`` or ``jax.numpy``), so
that :func:`count_slots` (numpy, float64, before tracing) and the traced code agree; the numpy
side uses a larger roundoff margin ``eps`` so that its count is an upper bound of the traced one.

Coordinates are image coordinates in pixels (``docs/conventions.md``): pixel (i, j), column i and
row j, covers [i, i+1] x [j, j+1]; y grows downward.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .layer import Layer


def roundoff_eps(dtype, height: int, width: int, coord_scale: float | None = None):
    """Margin (pixels) by which slot enumeration dilates each edge, to absorb roundoff.

    It only makes the enumerated cell set a safe superset of the cells an edge touches (extra
    cells cost a slot and get an exact, possibly zero, entry); it never changes a coverage value.
    """
    scale = float(max(height, width, 1)) if coord_scale is None else coord_scale
    return 64.0 * float(np.finfo(dtype).eps) * scale


def tiny_for(dtype) -> float:
    """Below this |dx| (|dy|) an edge is treated as exactly vertical (horizontal).

    ``tiny**-2`` stays far from overflow, so gradients of ``(c - x0) / dx`` remain finite.
    """
    return float(np.finfo(dtype).tiny) ** 0.25


def strip(xp, p0, d, lo, hi, tiny):
    """Parameter interval [t_lo, t_hi] where ``lo <= p0 + t d <= hi`` (closed).

    For |d| <= tiny (an axis-parallel edge) the answer is all or nothing, decided half-open
    (``lo <= p0 < hi``) so that adjacent strips partition such an edge instead of sharing it.
    Empty intervals come back with t_lo > t_hi. Division is guarded (double-where) so neither
    values nor gradients see inf/NaN.
    """
    flat = xp.abs(d) <= tiny
    ds = xp.where(flat, 1.0, d)
    ta = (lo - p0) / ds
    tb = (hi - p0) / ds
    inside = (p0 >= lo) & (p0 < hi)
    t_lo = xp.where(flat, xp.where(inside, 0.0, 2.0), xp.minimum(ta, tb))
    t_hi = xp.where(flat, xp.where(inside, 1.0, -1.0), xp.maximum(ta, tb))
    return t_lo, t_hi


def _ifloor(xp, v, lo, hi):
    """floor(v) clipped to [lo, hi] *before* the integer cast (v may be huge or inf)."""
    return xp.clip(xp.floor(v), lo, hi).astype(np.int32)


class ExactLayout(NamedTuple):
    """Per-edge enumeration for the exact mode (arrays of shape (E,))."""

    n_slots: object  # 3 * n_major + n_left
    n_major: object  # cells along the major axis of the visible middle part
    major_lo: object  # first major-axis cell (column if shallow, row if steep)
    shallow: object  # |dx| >= |dy|: step by columns
    t_lo: object  # parameter range of the visible middle part (dilated by eps)
    t_hi: object
    left_row_lo: object  # first row of the part left of the image (x < 0)


def exact_layout(xp, x0, y0, x1, y1, valid, height, width, eps, tiny) -> ExactLayout:
    """How many slots each edge needs in the exact mode, and where they start.

    The *middle* part of an edge is its part inside the image window [0, W] x [0, H] (dilated by
    eps). It is enumerated along its major axis: a shallow edge (|dx| >= |dy|) spans at most
    1 + 2 eps rows within one column strip, so 3 rows from floor(y_lo - eps) cover it; steep
    edges symmetrically. The *left* part (x < 0, rows inside the image) only adds its dy to
    column 0 onward; it gets one slot per row. Parts right of the image or outside the rows
    contribute nothing visible and get no slots.
    """
    dx = x1 - x0
    dy = y1 - y0
    tyl, tyh = strip(xp, y0, dy, -eps, height + eps, tiny)
    txl, txh = strip(xp, x0, dx, -eps, width + eps, tiny)
    lo = xp.maximum(xp.maximum(tyl, txl), 0.0)
    hi = xp.minimum(xp.minimum(tyh, txh), 1.0)
    mid_ok = valid & (hi >= lo)
    xa, xb = x0 + lo * dx, x0 + hi * dx
    ya, yb = y0 + lo * dy, y0 + hi * dy
    shallow = xp.abs(dx) >= xp.abs(dy)
    m_lo = xp.where(shallow, xp.minimum(xa, xb), xp.minimum(ya, yb)) - eps
    m_hi = xp.where(shallow, xp.maximum(xa, xb), xp.maximum(ya, yb)) + eps
    n_major_cells = xp.where(shallow, width, height)
    major_lo = _ifloor(xp, m_lo, 0, n_major_cells - 1)
    major_hi = _ifloor(xp, m_hi, -1, n_major_cells - 1)
    n_major = xp.where(mid_ok, xp.maximum(major_hi - major_lo + 1, 0), 0)

    # left part: x < 0 (dilated to x <= eps); lower bound below the whole edge, never binding
    left_lo = xp.minimum(x0, x1) - 1.0
    tll, tlh = strip(xp, x0, dx, left_lo, eps, tiny)
    l_lo = xp.maximum(xp.maximum(tyl, tll), 0.0)
    l_hi = xp.minimum(xp.minimum(tyh, tlh), 1.0)
    left_ok = valid & (l_hi >= l_lo)
    yla, ylb = y0 + l_lo * dy, y0 + l_hi * dy
    r_lo = _ifloor(xp, xp.minimum(yla, ylb) - eps, 0, height - 1)
    r_hi = _ifloor(xp, xp.maximum(yla, ylb) + eps, -1, height - 1)
    n_left = xp.where(left_ok, xp.maximum(r_hi - r_lo + 1, 0), 0)
    n = (3 * n_major + n_left).astype(np.int32)
    return ExactLayout(n, n_major, major_lo, shallow, lo, hi, r_lo)


class CrossLayout(NamedTuple):
    n_slots: object  # candidate sample rows of each edge
    row_lo: object  # first candidate sample row


def cross_layout(xp, x0, y0, x1, y1, valid, rows, cols, tiny) -> CrossLayout:
    """Candidate sample rows m (centre line y = m + 0.5) that each edge may cross.

    Only the part of the edge with x <= cols + 1 and y in [-1, rows + 1] matters (crossings
    right of the grid land in the dropped column ``cols``). One slot of margin at each end makes
    the candidate set a safe superset; each slot re-tests the exact half-open rule.
    """
    dx = x1 - x0
    dy = y1 - y0
    tyl, tyh = strip(xp, y0, dy, -1.0, rows + 1.0, tiny)
    txl, txh = strip(xp, x0, dx, xp.minimum(x0, x1) - 1.0, cols + 1.0, tiny)
    lo = xp.maximum(xp.maximum(tyl, txl), 0.0)
    hi = xp.minimum(xp.minimum(tyh, txh), 1.0)
    ok = valid & (hi >= lo) & (dy != 0)
    ya, yb = y0 + lo * dy, y0 + hi * dy
    m_lo = _ifloor(xp, xp.minimum(ya, yb) - 0.5, 0, rows - 1)
    m_hi = _ifloor(xp, xp.maximum(ya, yb) - 0.5 + 1.0, -1, rows - 1)
    n = xp.where(ok, xp.maximum(m_hi - m_lo + 1, 0), 0).astype(np.int32)
    return CrossLayout(n, m_lo)


# ----------------------------------------------------------------------------------------------
# numpy side: static sizes for the renderer


def _edge_endpoints_np(layer: Layer, xy):
    xy = np.asarray(xy, dtype=np.float64)
    edges = np.asarray(layer.edges)
    valid = np.asarray(layer.edge_frag) >= 0
    e = np.where(valid[:, None], edges, 0)
    p0, p1 = xy[e[:, 0]], xy[e[:, 1]]
    return p0[:, 0], p0[:, 1], p1[:, 0], p1[:, 1], valid


def _count_margin_eps(xy, height, width):
    # An upper bound of the traced eps for float32 and float64 alike (see roundoff_eps).
    scale = max(height, width, 1) + (float(np.max(np.abs(xy))) if np.size(xy) else 0.0)
    return 4.0 * roundoff_eps(np.float32, height, width, scale)


def count_slots(layer: Layer, xy) -> int:
    """Slots the exact mode needs for this layer at ``xy`` (numpy, before tracing), unbucketed.

    It is the larger of the cell-slot count and the crossing-slot count (the exact mode uses
    ``n_slots`` for both passes); an upper bound of the traced count (``LayerCoverage.needed``).
    """
    h, w = layer.height, layer.width
    xy = np.asarray(xy, dtype=np.float64)
    x0, y0, x1, y1, valid = _edge_endpoints_np(layer, xy)
    eps = _count_margin_eps(xy, h, w)
    tiny = tiny_for(np.float64)
    with np.errstate(all="ignore"):
        lay = exact_layout(np, x0, y0, x1, y1, valid, h, w, eps, tiny)
        cr = cross_layout(np, x0, y0, x1, y1, valid, h, w, tiny)
    return int(max(int(np.sum(lay.n_slots)), int(np.sum(cr.n_slots))))


def count_supersample_slots(layer: Layer, xy, k: int) -> int:
    """Crossing slots the ``ssK`` mode needs at ``xy`` (numpy, before tracing), unbucketed."""
    k = check_k(k, "count_supersample_slots")
    xy = np.asarray(xy, dtype=np.float64) * k
    x0, y0, x1, y1, valid = _edge_endpoints_np(layer, xy)
    h, w = layer.height * k, layer.width * k
    with np.errstate(all="ignore"):
        cr = cross_layout(np, x0, y0, x1, y1, valid, h, w, tiny_for(np.float64))
    return int(np.sum(cr.n_slots))


def check_k(k, where: str) -> int:
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 1:
        raise ValueError(f"{where}: supersampling factor k must be an integer >= 1, got {k!r}")
    return int(k)
