"""Snap-rounded booleans: every receiver's fixed grid, and R − ∪ shadows on it."""

from __future__ import annotations

import numpy as np
import shapely

GRID_BITS = 32  # grid = 2^-32 × the receiver's 2D bbox diagonal (a power of two)


def grid_of(bounds) -> float:
    """The snap grid of a receiver with 2D bounds (x0, y0, x1, y1): a power of two."""
    d = float(np.hypot(bounds[2] - bounds[0], bounds[3] - bounds[1]))
    return float(2.0 ** (round(np.log2(d)) - GRID_BITS))


def on_grid(geoms, g: float):
    """Geometries with every coordinate rounded to the grid g, repaired where that pinched them.

    GEOS's snap-rounding overlay rounds its inputs to the grid anyway, but computes its noding
    from the raw coordinates first; subnormal or off-grid slivers there gave "divide by zero"
    warnings and, once, a wrong union (an edge skipping two corners). Inputs already on the grid
    keep the overlay well-formed. Rounding can pinch a sub-grid sliver into an invalid ring, so
    invalid results are repaired (``make_valid``); that only happens at sub-grid scale.
    """
    arr = shapely.transform(np.asarray(geoms, dtype=object), lambda xy: np.round(xy / g) * g)
    bad = ~shapely.is_valid(arr)
    if np.any(bad):
        arr[bad] = shapely.make_valid(arr[bad])
    return arr


def subtract_on_grid(R, polys, g: float):
    """R − ∪ polys on the grid g (R and polys in the receiver's frame).

    The union is computed in floating precision from on-grid inputs (3× faster than a
    snap-rounded union) and snap rounding is applied once, by the difference.
    """
    R = on_grid([R], g)[0]
    if not polys:
        return shapely.set_precision(R, g)
    return shapely.difference(R, shapely.union_all(on_grid(polys, g)), grid_size=g)
