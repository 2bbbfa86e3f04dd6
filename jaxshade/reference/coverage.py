"""Exact box-filtered pixel coverage of a projected polygon, with shapely (reference path).

``c_p = area(P ∩ S_p)`` where P is the fragment's image (a polygon with holes, in image
coordinates) and S_p = [i, i+1] x [j, j+1] is pixel (i, j)'s square; see
``docs/image-model.md``. Float64 throughout; GEOS computes each overlay in double
precision, so a coverage is exact to ~1e-15 per pixel.

Only the pixels of the polygon's bounding box are considered. Among them, squares that the
polygon contains get coverage 1 without an overlay, squares that it does not touch get 0, and
only the squares that its boundary crosses go through ``shapely.intersection``.

shapely's vectorised calls release the GIL while GEOS works, so a large image's tests run in
threads (:data:`THREAD_MIN_SQUARES`), each on whole polygons: no GEOS geometry, prepared or
not, is ever used by two threads at once, and every value is the one a single thread makes.
"""

from __future__ import annotations

from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import shapely

from ..topology.workers import usable_cores

if TYPE_CHECKING:  # annotations only: strings, never evaluated (__future__)
    from jaxtyping import Float, Int

# pixel squares (all polygons together) from which the GEOS tests run in threads; below it a
# thread pool costs more than it saves
THREAD_MIN_SQUARES = 20_000
MAX_THREADS = 4
SPANS_PER_THREAD = 8


@dataclass(frozen=True, eq=False)
class CoverageBlock:
    """Coverage of one polygon over the pixels it touches.

    ``rows[k]``, ``cols[k]`` is a pixel with non-zero coverage ``values[k]`` (in pixel areas,
    in (0, 1]); pixels not listed have coverage 0.
    """

    rows: Int[np.ndarray, " k"]
    cols: Int[np.ndarray, " k"]
    values: Float[np.ndarray, " k"]


def image_polygon(rings: Sequence[Float[np.ndarray, "n 2"]]) -> shapely.Polygon:
    """A shapely polygon from image-space rings (outer ring first, then holes).

    Orientation does not matter (area is unsigned here). Raises ``ValueError`` if the rings do not
    form a valid polygon: a projected fragment is a projective image of a valid planar polygon,
    so an invalid one means a broken fragment, which must not be silently repaired.
    """
    if len(rings) == 0:
        raise ValueError("image_polygon: a fragment needs at least its outer ring, got no rings")
    for k, ring in enumerate(rings):
        ring = np.asarray(ring)
        if ring.ndim != 2 or ring.shape[1] != 2 or ring.shape[0] < 3:
            raise ValueError(
                f"image_polygon: ring {k} must have shape (n >= 3, 2), got {ring.shape}"
            )
    poly = shapely.Polygon(rings[0], holes=list(rings[1:]))
    if not poly.is_valid:
        raise ValueError(
            f"image_polygon: the projected fragment is not a valid polygon "
            f"({shapely.is_valid_reason(poly)})"
        )
    return poly


def pixel_coverage(poly: shapely.Polygon, width: int, height: int) -> CoverageBlock:
    """Exact coverage of every pixel of a ``width`` x ``height`` image by ``poly``.

    ``poly`` is in image coordinates (pixel units, y down). Pixels outside the image are not
    reported (what falls outside the picture is simply not seen). Only the pixels of its
    bounding box are considered: squares it contains get 1, squares its boundary crosses
    their overlay's area (:func:`pixel_coverage_many`, here for one polygon).
    """
    return pixel_coverage_many([poly], width, height)[0]


def pixel_coverage_many(polys: Sequence[shapely.Polygon], width: int,
                        height: int) -> list[CoverageBlock]:
    """:func:`pixel_coverage` of every polygon: the squares of every polygon's pixels and
    their GEOS tests (contained, crossed by the boundary, disjoint) made in one call each for
    all polygons (one polygon's coverage is a few small GEOS calls, whose cost is their
    overhead); each polygon's block is the same whatever polygons are beside it."""
    polys = np.asarray(list(polys), dtype=object).reshape(-1)
    out = [_empty() for _ in range(polys.size)]
    if polys.size == 0:
        return out
    b = shapely.bounds(polys)
    live = ~shapely.is_empty(polys) & (shapely.area(polys) != 0.0)
    with np.errstate(invalid="ignore"):  # empty polygons: nan bounds, not live
        i0 = np.where(live, np.maximum(0, np.floor(b[:, 0])), 0).astype(np.int64)
        i1 = np.where(live, np.minimum(width, np.ceil(b[:, 2])), 0).astype(np.int64)
        j0 = np.where(live, np.maximum(0, np.floor(b[:, 1])), 0).astype(np.int64)
        j1 = np.where(live, np.minimum(height, np.ceil(b[:, 3])), 0).astype(np.int64)
    ni, nj = np.maximum(i1 - i0, 0), np.maximum(j1 - j0, 0)
    n = ni * nj
    if n.sum() == 0:
        return out
    owner = np.repeat(np.arange(polys.size), n)
    k = np.arange(int(n.sum())) - np.repeat(np.r_[0, np.cumsum(n)][:-1], n)
    # each block's pixels in row-major order: rows j slowest, then columns i
    jj = j0[owner] + k // ni[owner]
    ii = i0[owner] + k % ni[owner]
    cuts = np.r_[0, np.cumsum(n)]
    values = np.zeros(owner.size)
    used = np.flatnonzero(n > 0)
    # one object twice (a caller's list may repeat one) must not be prepared in two threads
    alone = len({id(x) for x in polys[used]}) == used.size
    threads = _threads(owner.size) if alone else 1
    # a polygon's cost is its boundary's squares, not all of them: many runs, taken by
    # whichever thread is free, balance what equal runs would not
    spans = _spans(cuts, used, threads * SPANS_PER_THREAD if threads > 1 else 1)
    if len(spans) == 1:
        values[:] = _square_values(polys, owner, ii, jj, used)
    else:  # each run its own polygons (their squares are contiguous)
        with ThreadPoolExecutor(threads) as ex:
            got = ex.map(lambda s: _square_values(polys, owner[s[0]:s[1]], ii[s[0]:s[1]],
                                                  jj[s[0]:s[1]], used[s[2]:s[3]]), spans)
            for (a, e, _, _), v in zip(spans, got, strict=True):
                values[a:e] = v
    for q in used.tolist():
        a, e = cuts[q], cuts[q + 1]
        keep = values[a:e] > 0.0
        out[q] = CoverageBlock(jj[a:e][keep], ii[a:e][keep], values[a:e][keep])
    return out


def _square_values(polys: np.ndarray, owner: np.ndarray, ii: np.ndarray, jj: np.ndarray,
                   used: np.ndarray) -> np.ndarray:
    """Coverage of each pixel square (ii, jj) by its polygon ``polys[owner]``; ``used`` are
    the polygons concerned (prepared for the tests, then released)."""
    squares = shapely.box(ii, jj, ii + 1.0, jj + 1.0)
    rep = polys[owner]
    shapely.prepare(polys[used])
    inside = shapely.contains_properly(rep, squares)
    touching = shapely.intersects(rep, squares) & ~inside
    values = np.zeros(owner.size)
    values[inside] = 1.0
    values[touching] = shapely.area(shapely.intersection(squares[touching], rep[touching]))
    shapely.destroy_prepared(polys[used])
    return values


def _threads(n_squares: int) -> int:
    """Threads for ``n_squares`` GEOS tests: 1 below :data:`THREAD_MIN_SQUARES`, else the
    cores this process may use, at most :data:`MAX_THREADS`."""
    if n_squares < THREAD_MIN_SQUARES:
        return 1
    return max(1, min(usable_cores(), MAX_THREADS))


def _spans(cuts: np.ndarray, used: np.ndarray, k: int) -> list[tuple[int, int, int, int]]:
    """``k`` (or fewer) runs of whole polygons with about equal squares: (first square, end
    square, first of ``used``, end of ``used``) each; ``cuts`` are the polygons' square
    offsets (polygon q's squares are cuts[q]:cuts[q+1]), ``used`` the polygons with any."""
    total = int(cuts[-1])
    if k <= 1 or used.size < 2:
        return [(0, total, 0, used.size)]
    starts = cuts[used]  # ascending: the first square of each used polygon
    at = np.unique(np.searchsorted(starts, np.linspace(0, total, k + 1)[1:-1]))
    at = at[(at > 0) & (at < used.size)]
    u = np.r_[0, at, used.size]
    return [(int(starts[a]), int(cuts[used[b - 1] + 1]), int(a), int(b))
            for a, b in zip(u[:-1], u[1:], strict=True)]


def _empty() -> CoverageBlock:
    z = np.zeros(0, dtype=np.int64)
    return CoverageBlock(z, z.copy(), np.zeros(0))
