"""Clipping in 2D: boxes, half-planes, and an occluder clipped in its own plane (precise path).

The precise path of :mod:`.shadow_polygons` clips an occluder in its own plane by the
half-spaces "in front of the receiver", "below the source" (a slab at (1 − δ) of a point
source's height), the near plane for the eye, and the source's frustum through the receiver's
grown box, before projecting it.
"""

from __future__ import annotations

import numpy as np
import shapely

from .polygon_data import PolyData, cross
from .sources import Source


def grown_box(bounds, k: float) -> tuple[float, float, float, float]:
    """The box ``bounds`` (x0, y0, x1, y1) grown on every side by k × its diagonal."""
    x0, y0, x1, y1 = bounds
    d = k * float(np.hypot(x1 - x0, y1 - y0))
    return (x0 - d, y0 - d, x1 + d, y1 + d)


def grown_boxes(bounds: np.ndarray, k: float) -> np.ndarray:
    """:func:`grown_box` of every row of ``bounds`` (n, 4): the same elementwise arithmetic,
    so the same numbers, for all rows at once."""
    b = np.asarray(bounds, dtype=np.float64).reshape(-1, 4)
    d = k * np.hypot(b[:, 2] - b[:, 0], b[:, 3] - b[:, 1])
    return b + d[:, None] * np.array([-1.0, -1.0, 1.0, 1.0])


def _clip_ring(ring: np.ndarray, a: float, b: float, r: float) -> np.ndarray:
    """Sutherland–Hodgman: the part of a convex ring (k, 2) where a x + b y ≤ r, (m, 2)."""
    f = ring @ np.array([a, b]) - r
    out = []
    k = ring.shape[0]
    for i in range(k):
        j = (i + 1) % k
        if f[i] <= 0:
            out.append(ring[i])
        if (f[i] < 0 < f[j]) or (f[j] < 0 < f[i]):
            t = f[i] / (f[i] - f[j])
            out.append(ring[i] + t * (ring[j] - ring[i]))
    return np.asarray(out).reshape(-1, 2)


def halfplane_poly(a: float, b: float, c: float, box) -> shapely.Polygon:
    """The part of the box where a x + b y ≤ c (Sutherland–Hodgman on the rectangle)."""
    x0, y0, x1, y1 = box
    ring = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
    out = []
    for k in range(4):
        p, q = ring[k], ring[(k + 1) % 4]
        fp, fq = a * p[0] + b * p[1] - c, a * q[0] + b * q[1] - c
        if fp <= 0:
            out.append(p)
        if (fp < 0 < fq) or (fq < 0 < fp):
            t = fp / (fp - fq)
            out.append((p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])))
    if len(out) < 3:
        return shapely.Polygon()
    return shapely.Polygon(out)


def _is_convex(xy: np.ndarray) -> bool:
    d = np.roll(xy, -1, axis=0) - xy
    z = d[:, 0] * np.roll(d[:, 1], -1) - d[:, 1] * np.roll(d[:, 0], -1)
    return bool(np.all(z >= 0) or np.all(z <= 0))


def clip_own_plane(pd: PolyData, j: int, halfspaces) -> shapely.Geometry | None:
    """Polygon j ∩ {x : w·(x − p0) ≤ 0 for every (w, p0)}, in j's own 2D frame.

    The half-planes are intersected in numpy (Sutherland–Hodgman on a convex ring): GEOS's
    overlay could not decide the dimension of the needle-thin regions that a grazing source's
    frustum makes, and asserted. A convex polygon without holes is clipped the same way; only
    concave polygons and polygons with holes meet the convex region in GEOS.
    """
    u, v, c = pd.u[j], pd.v[j], pd.c[j]
    own = pd.own2d[j]
    outer = np.asarray(own.exterior.coords)[:-1]
    convex = len(own.interiors) == 0 and _is_convex(outer)
    region = outer if convex else np.asarray(
        shapely.box(*grown_box(own.bounds, 0.1)).exterior.coords)[:-1]
    for w, p0 in halfspaces:
        a, b, r = w @ u, w @ v, w @ (p0 - c)
        if a * a + b * b <= 1e-24 * (w @ w):
            if r < 0:  # the whole plane is outside
                return None
            continue
        region = _clip_ring(region, a, b, r)
        if region.shape[0] < 3:
            return None
    poly = shapely.Polygon(region)
    if not poly.is_valid or poly.area <= 0.0:
        return None  # collapsed to (nearly) nothing
    out = poly if convex else shapely.intersection(own, poly)
    return None if out.is_empty else out


def frustum(src: Source, c, u, v, box) -> list[tuple[np.ndarray, np.ndarray]]:
    """Half-spaces (w, p0), keep w·(x − p0) ≤ 0, bounding the source's rays through the box."""
    x0, y0, x1, y1 = box
    corners = [c + x * u + y * v for x, y in ((x0, y0), (x1, y0), (x1, y1), (x0, y1))]
    mid = c + 0.5 * (x0 + x1) * u + 0.5 * (y0 + y1) * v
    out = []
    for k in range(4):
        k0, k1 = corners[k], corners[(k + 1) % 4]
        if src.point:
            w, p0 = cross(k0 - src.p, k1 - src.p), src.p
        else:
            w, p0 = cross(k1 - k0, src.p), k0
        if w @ (mid - p0) > 0:
            w = -w
        out.append((w, p0))
    return out


def clip_rects(geoms: np.ndarray, boxes, starts) -> np.ndarray:
    """:func:`clip_rect` of ``geoms[starts[r] : starts[r + 1]]`` by ``boxes[r]`` for every
    box r, as a new array.

    A geometry whose bounds are strictly inside its box is kept as it is: GEOS's rectangle
    clipper returns such a one unchanged (the same coordinates in the same order), so the
    result is the same without the call; one strictly outside becomes an empty polygon
    (GEOS's result is an empty collection; either has no area). Only the others are clipped,
    in one GEOS call for all boxes (most of a site's shadows are wholly inside or outside
    their receiver's box: the ground's 9,585).
    """
    out = np.array(geoms, dtype=object)
    if out.size == 0:
        return out
    starts = np.asarray(starts, dtype=np.int64)
    box = np.repeat(np.asarray(boxes, dtype=np.float64).reshape(-1, 4), np.diff(starts), axis=0)
    b = shapely.bounds(out)  # NaN for empty geometries: neither inside nor outside
    inside = ((b[:, 0] > box[:, 0]) & (b[:, 1] > box[:, 1]) & (b[:, 2] < box[:, 2])
              & (b[:, 3] < box[:, 3]))
    outside = ((b[:, 0] > box[:, 2]) | (b[:, 2] < box[:, 0]) | (b[:, 1] > box[:, 3])
               | (b[:, 3] < box[:, 1]))
    out[outside] = shapely.Polygon()
    todo = np.flatnonzero(~inside & ~outside)
    if todo.size == 0:
        return out
    # one GEOS call for all boxes (the ufunc under shapely.clip_by_rect, which takes only
    # scalar bounds, broadcasts them): each geometry is clipped alone, so the results are
    # those of a call per box; where GEOS refuses one, a call per box with its fallback
    try:
        out[todo] = shapely.lib.clip_by_rect(out[todo], *box[todo].T)
    except (shapely.errors.GEOSException, AttributeError, TypeError):  # or no such ufunc
        owner = np.searchsorted(starts, todo, side="right") - 1
        cuts = np.flatnonzero(np.r_[True, owner[1:] != owner[:-1]])
        for q0, q1 in zip(cuts.tolist(), [*cuts[1:].tolist(), todo.size], strict=True):
            rows = todo[q0:q1]
            out[rows] = clip_rect(out[rows], tuple(box[rows[0]].tolist()))
    return out


def clip_rect(geoms: np.ndarray, box) -> np.ndarray:
    """``shapely.clip_by_rect`` of each geometry, falling back to the general overlay.

    GEOS's rectangle clipper can build a collapsed ring on input that touches the rectangle
    along a line; the general overlay does not.
    """
    try:
        return shapely.clip_by_rect(geoms, *box)
    except shapely.errors.GEOSException:
        return shapely.intersection(geoms, shapely.box(*box))
