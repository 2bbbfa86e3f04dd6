"""Snap-rounded booleans: every receiver's fixed grid, and R − ∪ shadows on it."""

from __future__ import annotations

import math

import numpy as np
import shapely

from .ragged import sorted_unique

GRID_BITS = 32  # grid = 2^-32 × the receiver's 2D bbox diagonal (a power of two)


_SQRT_HALF = math.sqrt(0.5)


def grid_of(bounds) -> float:
    """The snap grid of a receiver with 2D bounds (x0, y0, x1, y1): a power of two,
    2^(round(log2 d) - GRID_BITS) for the bounds' diagonal d (:func:`grids_of`)."""
    return float(grids_of(np.asarray(bounds, dtype=np.float64).reshape(1, 4))[0])


def grids_of(bounds: np.ndarray) -> np.ndarray:
    """:func:`grid_of` of each row of ``bounds`` (n, 4), all at once.

    round(log2 d) is read off d's binary exponent, not computed by a logarithm (numpy's
    vectorised log2 may round differently from its scalar one): with d = m 2^e, m in
    [0.5, 1), it is e when m > 2^-0.5, else e − 1. Where m is within 1e-12 of 2^-0.5 (a
    square's diagonal is one: its log2 rounds to exactly k + 0.5, and round() goes to even)
    it is the scalar ``round(np.log2(d))`` (elsewhere that differs from k + 0.5 by far more
    than log2's rounding, so both give the same)."""
    b = np.asarray(bounds, dtype=np.float64).reshape(-1, 4)
    d = np.hypot(b[:, 2] - b[:, 0], b[:, 3] - b[:, 1])
    m, e = np.frexp(d)
    k = e - (m < _SQRT_HALF)
    for i in np.flatnonzero(np.abs(m - _SQRT_HALF) < 1e-12).tolist():
        k[i] = round(np.log2(float(d[i])))
    return np.ldexp(1.0, k - GRID_BITS)


def on_grid(geoms, g: float):
    """Geometries with every coordinate rounded to the grid g, repaired where that pinched them.

    GEOS's snap-rounding overlay rounds its inputs to the grid anyway, but computes its noding
    from the raw coordinates first; subnormal or off-grid slivers there gave "divide by zero"
    warnings and, once, a wrong union (an edge skipping two corners). Inputs already on the grid
    keep the overlay well-formed. Rounding can pinch a sub-grid sliver into an invalid ring, so
    invalid results are repaired (``make_valid``); that only happens at sub-grid scale.
    """
    geoms = list(geoms)
    return on_grid_many(geoms, np.full(len(geoms), g))


def subtract_on_grid(R, polys, g: float):
    """R − ∪ polys on the grid g (R and polys in the receiver's frame).

    The union is computed in floating precision from on-grid inputs (3× faster than a
    snap-rounded union) and snap rounding is applied once, by the difference.
    """
    return subtract_many([R], [list(polys)], [g])[0]


def on_grid_many(geoms, gs) -> np.ndarray:
    """:func:`on_grid` of each geometry on its own grid ``gs[k]`` (one pass over all
    coordinates for all receivers)."""
    arr = np.array(geoms, dtype=object)  # a new array: set_coordinates replaces its items
    if arr.size == 0:
        return arr
    xy, owner = shapely.get_coordinates(arr, return_index=True)
    g = np.asarray(gs, dtype=np.float64)[owner][:, None]
    arr = shapely.set_coordinates(arr, np.round(xy / g) * g)
    bad = ~shapely.is_valid(arr)
    if np.any(bad):
        arr[bad] = shapely.make_valid(arr[bad])
    return arr


def subtract_many(Rs, polys: list[list], gs, *, covered_empty: bool = False) -> list:
    """:func:`subtract_on_grid` of each receiver: the rounding to the grids done once for
    all, the differences once per distinct grid (each union is its own GEOS call); each
    result is the same whatever receivers are beside it.

    ``covered_empty``: a receiver its shadows cover wholly (:func:`covered_many`) gets an
    empty polygon without the union — where the one-receiver form leaves nothing or
    slivers far thinner than :data:`~.labels.THIN` grid units, which the parts drop
    (:func:`.labels.polygon_parts`), so its parts are the same (none). Most receivers of a
    site seen from above are wholly hidden (5,630 of 6,865 with something in front at
    10,000 polygons), and the union of what hides them was most of the camera's time.
    """
    gs = np.asarray(gs, dtype=np.float64)
    n = len(Rs)
    R = on_grid_many(Rs, gs)
    counts = np.array([len(p) for p in polys], dtype=np.int64)
    S = on_grid_many([x for p in polys for x in p], np.repeat(gs, counts))
    off = np.r_[0, np.cumsum(counts)]
    out = np.empty(n, dtype=object)
    empty = counts == 0
    if np.any(empty):
        out[empty] = shapely.set_precision(R[empty], gs[empty])
    full = ~empty
    if covered_empty:
        cov = covered_many(R, S, off, gs) & full
        out[cov] = shapely.Polygon()
        full &= ~cov
    full = np.flatnonzero(full)
    U = np.empty(full.size, dtype=object)
    for q, k in enumerate(full.tolist()):
        U[q] = shapely.union_all(S[off[k] : off[k + 1]])
    for g in sorted_unique(gs[full]).tolist():
        m = gs[full] == g
        out[full[m]] = shapely.difference(R[full[m]], U[m], grid_size=g)
    return out.tolist()


COVER_MAX = 64  # covered_many tries receivers with at most this many shadows


def covered_many(R: np.ndarray, S: np.ndarray, off: np.ndarray, gs: np.ndarray) -> np.ndarray:
    """Per receiver k, whether its shadows ``S[off[k] : off[k + 1]]`` cover ``R[k]`` wholly
    (all on its grid ``gs[k]``), by differences in floating precision: R less one shadow at a time,
    the largest first, for every receiver at once, until nothing is left.

    Nothing left means no piece of R is wider than the overlay's rounding (ulps), some ten
    thousand times finer than the grid, so the snap-rounded R − ∪ shadows has no part
    either. A receiver with more than :data:`COVER_MAX` shadows, or an overlay GEOS refuses,
    counts as not covered (the caller then computes it exactly), and so does one with more
    of R left than the area of its shadows not yet subtracted (then they cannot cover it:
    this stops 3,600 of the 17,800 differences of a 10,001-polygon site's sun).

    The floating overlay can also fail silently: it returned an empty difference of a
    0.197-unit² polygon and a shadow that misses it (fuzz campaign seed 20261221, case 3180,
    ``tests/fuzz_regressions/covered-overlay-lost-a-part.json``), and the receiver lost its lit
    part. So the step that leaves nothing must be explained: the shadow must cover what was
    left (``shapely.covers``, a robust predicate), or, where rounding left an edge of the rest
    ulps outside it, the shadow grown by two grid units must (a part of R − ∪ shadows that
    thin is no part: ``labels.THIN``); where neither does, the receiver counts as not covered.
    """
    counts = np.diff(off)
    cur = R.copy()
    # each receiver's shadows, largest first (ties in their order): one sort for all
    area = shapely.area(S)
    order = np.lexsort((-area, np.repeat(np.arange(R.size), counts)))
    # the area of each receiver's shadows not yet subtracted (what is left of R must fit in
    # it), summed per receiver and then decreased step by step: no receiver's sum depends on
    # another's
    area = area[order]
    left = np.zeros(R.size)
    has = counts > 0
    left[has] = np.add.reduceat(area, off[:-1][has])
    live = (counts > 0) & (counts <= COVER_MAX)
    tried = live.copy()
    step = 0
    while True:
        rows = np.flatnonzero(live & (counts > step))
        if rows.size == 0:
            break
        # more of R left than the remaining shadows' area: it cannot be covered (an early
        # "no" only sends the receiver to the exact union, never changes a result)
        full = shapely.area(cur[rows]) > (1.0 + 1e-6) * left[rows]
        if np.any(full):
            live[rows[full]] = tried[rows[full]] = False
            rows = rows[~full]
            if rows.size == 0:
                break
        b = S[order[off[rows] + step]]
        left[rows] -= area[off[rows] + step]
        before = cur[rows]
        try:
            cur[rows] = shapely.difference(before, b)
        except shapely.errors.GEOSException:  # one bad pair: go one receiver at a time
            for k, bk in zip(rows.tolist(), b, strict=True):
                try:
                    cur[k] = shapely.difference(cur[k], bk)
                except shapely.errors.GEOSException:
                    live[k] = tried[k] = False
        gone = shapely.is_empty(cur[rows])
        if np.any(gone):  # nothing left: only if this shadow covers what was left ...
            lost = np.flatnonzero(gone)
            lost = lost[~shapely.covers(b[lost], before[lost])]
            if lost.size:  # ... to within two grid units (rounding leaves its edges ulps out)
                grown = shapely.buffer(b[lost], 2.0 * gs[rows[lost]], quad_segs=1)
                tried[rows[lost[~shapely.covers(grown, before[lost])]]] = False
        live[rows] &= ~gone
        step += 1
    return tried & shapely.is_empty(cur)
