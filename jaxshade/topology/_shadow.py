"""Shadow polygons cast on one receiver by one source (a light or the eye), in its frame.

For receiver R (unit normal n_eff turned toward the source, origin c = R's centroid) and an
occluder O, only the part of O strictly on the source's side of R's plane can block, and for a
point source only the part nearer R's plane than the source. That part is projected onto R's
plane from the source (centrally from a point, in parallel along a direction). Two paths:

* fast (almost always): the projection of O's whole plane is a projective (or affine) map that is
  regular below the source, so O's projected rings form a valid polygon; the half-space
  "in front of R" becomes the half-plane bounded by the trace of O's plane on R. Used when every
  projected vertex lies in a moderate box around R, so coordinates and lines stay well-conditioned.
* precise: O is first clipped in its own plane (shapely, exact convex clip) by the half-spaces
  "in front of R", "below the source" (slab at (1 − δ) of the source's height), the near plane
  for the eye, and the source's frustum through R's expanded bounding box, then projected. Used
  for grazing lights, sources very close to an occluder and sources inside the environment.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely

from ._lines import LineSet, line_in_box
from ._polys import PolyData, cross

# a source whose rays meet a receiver's plane at |cos| <= GRAZING everywhere lights nothing
GRAZING = 1e-7
SLAB_DELTA = 1e-9  # keep occluder parts below (1 - δ) of a point source's height over R
# fast path: projected vertices within R's bbox grown by BIG × its diagonal. Float error of a
# projected line there is ~ eps × BIG × size, far below the grid (2^-32 × size).
BIG = 1000.0


@dataclass(frozen=True, eq=False)
class Source:
    """A light or the eye, seen as a source of rays.

    point: a point source at ``p``; otherwise ``p`` is the unit travel direction.
    kind: the plane kind of its edges' planes (SHADOW for lights, SIGHT for the eye).
    near_f, near_p0: for the eye, the near plane f·(x − p0) = 0 (keep f·(x − p0) ≥ 0).
    """

    point: bool
    p: np.ndarray
    kind: int
    light: int
    near_f: np.ndarray | None = None
    near_p0: np.ndarray | None = None


def sides(pd: PolyData, src: Source) -> np.ndarray:
    """Per polygon, +1 / −1: the side of its plane the source is on; 0 when it grazes the plane.

    Grazing means that the source's rays meet the plane at |cos| ≤ :data:`GRAZING` at every point
    of the polygon: for a point source, its height over the plane is at most GRAZING × its
    distance to the polygon's farthest vertex. A grazed polygon is, for that source, neither lit
    (seen) nor an occluder: its Lambert factor (its projected area) is below GRAZING anyway, while
    every shadow vertex on it, or cast by it, would be ill-conditioned by ~1/cos (float64 could
    not place it on the snap grid). Returns an int array of shape (N,).
    """
    if src.point:
        h = np.einsum("ij,ij->i", pd.n, src.p - pd.c)
        d2 = np.sum((pd.vert - src.p) ** 2, axis=1)
        lim = GRAZING * np.sqrt(np.maximum.reduceat(d2, pd.poly_vstart[:-1]))
    else:
        h = -(pd.n @ src.p)  # src.p is the unit travel direction
        lim = GRAZING
    return np.where(np.abs(h) <= lim, 0, np.where(h > 0, 1, -1))


def grown_box(bounds, k: float) -> tuple[float, float, float, float]:
    x0, y0, x1, y1 = bounds
    d = k * float(np.hypot(x1 - x0, y1 - y0))
    return (x0 - d, y0 - d, x1 + d, y1 + d)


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


def _plane_line_points(pd: PolyData, j: int, w: np.ndarray, p0: np.ndarray, size: float):
    """Two points on the line where polygon j's plane meets the plane w·(x − p0) = 0."""
    u, v, c = pd.u[j], pd.v[j], pd.c[j]
    a, b, r = w @ u, w @ v, w @ (p0 - c)
    nn = a * a + b * b
    if nn <= 1e-24 * (w @ w):
        return None
    base = c + (r / nn) * (a * u + b * v)
    d = cross(pd.n[j], w)
    d *= size / np.linalg.norm(d)
    return base, base + d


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


def _is_convex(xy: np.ndarray) -> bool:
    d = np.roll(xy, -1, axis=0) - xy
    z = d[:, 0] * np.roll(d[:, 1], -1) - d[:, 1] * np.roll(d[:, 0], -1)
    return bool(np.all(z >= 0) or np.all(z <= 0))


def _clip_own_plane(pd: PolyData, j: int, halfspaces) -> shapely.Geometry | None:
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


def _frustum(src: Source, c, u, v, box):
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


def shadows_on(pd: PolyData, i: int, sgn: int, src: Source, cand: np.ndarray, tol_h: float):
    """Shadow polygons on receiver i from the candidate occluders, and their candidate lines.

    sgn: the side of i's plane the source is on (±1). Returns (list of shapely polygons in i's
    local frame, LineSet).
    """
    c, u, v = pd.c[i], pd.u[i], pd.v[i]
    n = sgn * pd.n[i]
    lines = LineSet()
    polys: list = []
    cand = cand[cand != i]
    if cand.size == 0:
        return polys, lines
    rbounds = pd.own2d[i].bounds
    box = grown_box(rbounds, 0.1)
    big = grown_box(rbounds, BIG)
    starts = pd.poly_vstart[cand]
    counts = pd.poly_vstart[cand + 1] - starts
    offs = np.concatenate([[0], np.cumsum(counts)])
    vidx = np.repeat(starts - offs[:-1], counts) + np.arange(offs[-1])
    P = pd.vert[vidx] - c
    h = _height(P, n)
    hmax = np.maximum.reduceat(h, offs[:-1])
    hmin = np.minimum.reduceat(h, offs[:-1])
    front = hmax > tol_h
    if src.point:
        Lp = src.p - c
        hL = float(Lp @ n)
        den = hL - h
        safe = den > SLAB_DELTA * hL
        t = np.where(safe, hL / np.where(safe, den, 1.0), 0.0)
        X = Lp + t[:, None] * (P - Lp)
        bad = ~safe
    else:
        d = src.p
        nd = float(n @ d)
        X = P - (h / nd)[:, None] * d
        bad = np.zeros(h.shape, bool)
        Lp = None
    xs, ys = X @ u, X @ v
    bad |= (xs < big[0]) | (xs > big[2]) | (ys < big[1]) | (ys > big[3])
    if src.near_f is not None:
        bad |= (pd.vert[vidx] - src.near_p0) @ src.near_f < 0
    precise = np.maximum.reduceat(bad.astype(np.int8), offs[:-1]) > 0
    frustum = None
    xy = np.stack([xs, ys], axis=1)
    size = float(np.hypot(rbounds[2] - rbounds[0], rbounds[3] - rbounds[1]))
    st = offs[:-1]
    # exact-ish prefilter: the projected bounding box must reach the receiver's grown box
    reach = (
        (np.minimum.reduceat(xs, st) <= box[2]) & (np.maximum.reduceat(xs, st) >= box[0])
        & (np.minimum.reduceat(ys, st) <= box[3]) & (np.maximum.reduceat(ys, st) >= box[1])
    )
    keep = front & (precise | reach)
    straddle = hmin < -tol_h
    nrings = pd.poly_nrings[cand]
    fast = np.nonzero(keep & ~precise)[0]
    geoms = np.empty(fast.size, dtype=object)
    simple = nrings[fast] == 1
    if np.any(simple):
        ks = fast[simple]
        cnt = counts[ks]
        sel = np.repeat(offs[ks] - np.concatenate([[0], np.cumsum(cnt)[:-1]]), cnt) + np.arange(
            cnt.sum())
        rings = shapely.linearrings(xy[sel], indices=np.repeat(np.arange(ks.size), cnt))
        geoms[simple] = shapely.polygons(rings)
    for m in np.nonzero(~simple)[0]:
        k = fast[m]
        rr, pos = [], offs[k]
        for ring in pd.rings[int(cand[k])]:
            rr.append(xy[pos : pos + ring.shape[0]])
            pos += ring.shape[0]
        geoms[m] = shapely.Polygon(rr[0], rr[1:])
    srow = np.nonzero(straddle[fast])[0]
    if srow.size:
        js = cand[fast[srow]]
        w = pd.n[js]
        rhs = np.einsum("ij,ij->i", w, pd.c[js] - c)
        halves = np.empty(srow.size, dtype=object)
        segs = np.zeros((srow.size, 2, 2))
        okc = np.ones(srow.size, bool)
        for q, k in enumerate(fast[srow]):
            a, b, r, ok = _trace(w[q], rhs[q], u, v)
            if not ok:
                okc[q] = False
                halves[q] = shapely.Polygon()
                continue
            top = offs[k] + int(np.argmax(h[offs[k] : offs[k + 1]]))
            sg = 1.0 if a * xs[top] + b * ys[top] - r > 0 else -1.0
            halves[q] = halfplane_poly(-sg * a, -sg * b, -sg * r, big)
            segs[q] = line_in_box((a, b, r), box)
        geoms[srow] = shapely.intersection(geoms[srow], halves)
        lines.add(w[okc], rhs[okc], segs[okc], [("plane", int(j)) for j in js[okc]], u, v)
    # keep the union local: nothing outside the grown box can reach the receiver
    try:
        geoms = shapely.clip_by_rect(geoms, *box)
    except shapely.errors.GEOSException:
        # GEOS's rectangle clipper can build a collapsed ring on input that touches the
        # rectangle along a line; the general overlay does not
        geoms = shapely.intersection(geoms, shapely.box(*box))
    alive = ~shapely.is_empty(geoms) & (shapely.area(geoms) > 0)
    polys.extend(geoms[alive].tolist())
    used = fast[alive]

    boxed = []  # candidates whose shadow lines get box-clipped segments (precise path)
    for k in np.nonzero(keep & precise)[0]:
        j = int(cand[k])
        hs = [(-n, c)]
        if src.point:
            hs.append((n, c + (1.0 - SLAB_DELTA) * hL * n))
        if src.near_f is not None:
            hs.append((-src.near_f, src.near_p0))
        if frustum is None:
            frustum = _frustum(src, c, u, v, box)
        hs.extend(frustum)
        got = _clip_own_plane(pd, j, hs)
        if got is None:
            continue
        geom = _project_geom(pd, j, got, src, c, u, v, n)
        if geom.is_empty or geom.area <= 0.0:
            continue
        polys.append(geom)
        boxed.append(k)
        if straddle[k]:
            wj = pd.n[j]
            rj = wj @ (pd.c[j] - c)
            a, b, r, ok = _trace(wj, rj, u, v)
            if ok:
                lines.add(wj, rj, [line_in_box((a, b, r), box)], [("plane", j)], u, v)
        cuts = []
        if src.point and hmax[k] >= (1.0 - SLAB_DELTA) * hL:
            cuts.append((n, c + (1.0 - SLAB_DELTA) * hL * n))
        if src.near_f is not None:
            cuts.append((src.near_f, src.near_p0))
        for w, p0 in cuts:
            q = _plane_line_points(pd, j, w, p0, size)
            if q is not None:
                _add_shadow_line(lines, src, q[0], q[1], c, u, v, box)

    # shadow lines of every edge of every occluder that cast something
    for ks, exact_seg in ((used, True), (np.asarray(boxed, dtype=np.int64), False)):
        if ks.size == 0:
            continue
        js = cand[ks]
        e0, ne = pd.poly_estart[js], pd.poly_estart[js + 1] - pd.poly_estart[js]
        eidx = np.repeat(e0 - np.concatenate([[0], np.cumsum(ne)[:-1]]), ne) + np.arange(
            ne.sum())
        ea, eb = pd.edge_a[eidx], pd.edge_b[eidx]
        A, B = pd.vert[ea] - c, pd.vert[eb] - c
        w = cross(A - Lp, B - Lp) if src.point else cross(B - A, src.p)
        rhs = np.einsum("ij,ij->i", w, A)
        specs = [("shadow", src.kind, src.light, e) for e in eidx.tolist()]
        if exact_seg:
            shift = np.repeat(offs[ks] - pd.poly_vstart[js], ne)
            seg = np.stack([xy[ea + shift], xy[eb + shift]], axis=1)
        else:
            seg = np.zeros((eidx.size, 2, 2))
            for m in range(eidx.size):
                a, b, r, ok = _trace(w[m], rhs[m], u, v)
                if ok:
                    seg[m] = line_in_box((a, b, r), box)
        lines.add(w, rhs, seg, specs, u, v)
    return polys, lines


def _trace(w, rhs, u, v):
    a, b = float(w @ u), float(w @ v)
    nrm = np.hypot(a, b)
    if nrm <= 1e-12 * np.linalg.norm(w):
        return 0.0, 0.0, 0.0, False
    return a / nrm, b / nrm, float(rhs) / nrm, True


def _add_shadow_line(lines: LineSet, src: Source, q1, q2, c, u, v, box) -> None:
    if src.point:
        w = cross(q1 - src.p, q2 - src.p)
    else:
        w = cross(q2 - q1, src.p)
    rhs = w @ (q1 - c)
    a, b, r, ok = _trace(w, rhs, u, v)
    if ok:
        spec = ("raw", src.kind, src.light, (0.0, 0.0, 0.0, 0.0), tuple(q1), tuple(q2))
        lines.add(w, rhs, [line_in_box((a, b, r), box)], [spec], u, v)


def _height(X: np.ndarray, n: np.ndarray) -> np.ndarray:
    """Heights X·n over the receiver's plane, with round-off-level ones set to exactly 0.

    A point where an occluder crosses the receiver's plane (a cut vertex) must project onto
    itself; its computed height is round-off, which a grazing source (projection amplified by
    ~1/cos) would turn into a visible offset from the exact trace line.
    """
    h = X @ n
    noise = 16.0 * np.finfo(np.float64).eps * np.sqrt(np.einsum("ij,ij->i", X, X))
    return np.where(np.abs(h) <= noise, 0.0, h)


def _project_geom(pd: PolyData, j: int, geom, src: Source, c, u, v, n):
    """Map a geometry in j's own frame to 3D, project it from the source onto i's frame."""
    cj, uj, vj = pd.c[j], pd.u[j], pd.v[j]

    def proj(xy2):
        X = cj - c + xy2[:, :1] * uj + xy2[:, 1:2] * vj
        h = _height(X, n)
        if src.point:
            Lp = src.p - c
            hL = Lp @ n
            Y = Lp + (hL / (hL - h))[:, None] * (X - Lp)
        else:
            Y = X - (h / (n @ src.p))[:, None] * src.p
        return np.stack([Y @ u, Y @ v], axis=1)

    return shapely.transform(geom, proj)
