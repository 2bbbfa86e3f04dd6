"""Broad phase: per receiver, the polygons whose bounds can put them between it and a source.

:func:`candidates` is the conservative bounding-box test. For the camera (the eye as a point
source) that test is loose: the box of a receiver and the eye covers much of a site, so every
receiver got a large share of the scene as candidates. :func:`eye_candidates` keeps, of the very
same list and in its order, only the polygons that can change the receiver's fragments (see
its docstring): the topology is the same, bit for bit, with a fraction of the work.
"""

from __future__ import annotations

import numpy as np
import shapely

from .clip import grown_boxes
from .polygon_data import PolyData, frame_of
from .ragged import ragged_index, sorted_unique
from .sources import Source


def _groups(qi: np.ndarray, ti: np.ndarray, n: int) -> list[np.ndarray]:
    order = np.argsort(qi, kind="stable")
    qi, ti = qi[order], ti[order]
    cuts = np.searchsorted(qi, np.arange(n + 1))
    return [ti[cuts[i] : cuts[i + 1]] for i in range(n)]


def _point_boxes(pd: PolyData, src: Source):
    """The point-source test's STRtree (padded x, y boxes of the polygons), the padded 3D
    boxes (lo, hi) and the per-receiver query boxes bbox(receiver ∪ source) (qlo, qhi)."""
    pad = 1e-9 * pd.diag
    lo, hi = pd.lo - pad, pd.hi + pad
    tree = shapely.STRtree(shapely.box(lo[:, 0], lo[:, 1], hi[:, 0], hi[:, 1]))
    return tree, lo, hi, np.minimum(lo, src.p), np.maximum(hi, src.p)


def _point_query(tree, lo, hi, qlo, qhi, rows: np.ndarray):
    """(qi, ti) pairs of the point-source test for the receivers ``rows`` (qi indexes rows)."""
    qi, ti = tree.query(shapely.box(qlo[rows, 0], qlo[rows, 1], qhi[rows, 0], qhi[rows, 1]))
    ok = (lo[ti, 2] <= qhi[rows[qi], 2]) & (hi[ti, 2] >= qlo[rows[qi], 2])
    return qi[ok], ti[ok]


def candidates(pd: PolyData, src: Source) -> list[np.ndarray]:
    """Per receiver, the polygons that can lie between it and the source (conservative).

    Directional: bounding boxes of the projections onto a plane perpendicular to the light
    overlap (STRtree). Point: 3D bounding boxes overlap bbox(receiver ∪ {source}) (STRtree on
    x, y, then a z test).
    """
    N = pd.n_polygons
    pad = 1e-9 * pd.diag
    if not src.point:
        e1, e2 = frame_of(src.p)
        x, y = pd.vert @ e1, pd.vert @ e2
        st = pd.poly_vstart[:-1]
        boxes = shapely.box(np.minimum.reduceat(x, st) - pad, np.minimum.reduceat(y, st) - pad,
                            np.maximum.reduceat(x, st) + pad, np.maximum.reduceat(y, st) + pad)
        qi, ti = shapely.STRtree(boxes).query(boxes)
        return _groups(qi, ti, N)
    tree, lo, hi, qlo, qhi = _point_boxes(pd, src)
    return _groups(*_point_query(tree, lo, hi, qlo, qhi, np.arange(N)), N)


def occluder_candidates(pd: PolyData, src: Source, side: np.ndarray) -> list[np.ndarray]:
    """:func:`candidates` without the polygons the source grazes (``side`` 0, see sides())."""
    return [c[side[c] != 0] for c in candidates(pd, src)]


def in_front(pd: PolyData, cands: list[np.ndarray], side: np.ndarray, tol_h: float,
             chunk: int = 1 << 20, first: int = 0) -> list[np.ndarray]:
    """Of each receiver's candidates, in their order, those that may have a vertex in front
    of it: more than ``tol_h`` over its plane on the source's side (``side``).

    The clipper ignores the others (:attr:`.project.Projection.front`: they cast nothing
    and bring no line), so dropping them here changes no output; it spares the clipper their
    projection, and the whole per-receiver pass where none is left (on a 10,000-polygon site
    under a sun, a quarter of the lit receivers). Conservative: a candidate is dropped only
    when its highest vertex is below ``tol_h`` by a margin (1e-12 × the scene diagonal) far
    above the round-off between this batched height and the clipper's own. Receivers the
    source does not light (side 0) keep their lists. ``cands[k]`` is receiver
    ``first + k``'s list (the clipper filters a block's lists at a time: each pair's test is
    its own, so any slice of receivers gives the same lists).
    """
    counts = np.array([c.size for c in cands])
    total = int(counts.sum())
    if total == 0:
        return cands
    recv = first + np.repeat(np.arange(len(cands)), counts)
    occ = np.concatenate(cands)
    keep = np.empty(total, bool)
    margin = 1e-12 * pd.diag
    for lo in range(0, total, chunk):  # bounded memory: ~5 vertices per pair
        r, o = recv[lo : lo + chunk], occ[lo : lo + chunk]
        nv = pd.poly_vstart[o + 1] - pd.poly_vstart[o]
        vidx, offs = ragged_index(pd.poly_vstart[o], nv)
        pair = np.repeat(np.arange(o.size), nv)
        nrm = pd.n[r] * side[r][:, None]
        h = np.einsum("ij,ij->i", pd.vert[vidx] - pd.c[r][pair], nrm[pair])
        keep[lo : lo + chunk] = np.maximum.reduceat(h, offs[:-1]) > tol_h - margin
    keep |= side[recv] == 0
    starts = np.concatenate([[0], np.cumsum(counts)])
    return [occ[a:b][keep[a:b]] for a, b in zip(starts[:-1], starts[1:], strict=True)]


def _image_boxes(pd: PolyData, eye: Source, zc: float):
    """Per polygon, the bounding box (x0, y0, x1, y1) in the eye's image plane (z = 1, camera
    frame) of its part at depth z ≥ zc (its vertices there and its edges' crossings of z = zc),
    and whether it has such a part. The part's central projection is inside that box."""
    f = eye.near_f
    r, up = frame_of(f)
    d = pd.vert - eye.p
    z = d @ f
    za, zb = z[pd.edge_a], z[pd.edge_b]
    cross = (za - zc) * (zb - zc) < 0
    t = (zc - za[cross]) / (zb[cross] - za[cross])
    A, B = d[pd.edge_a[cross]], d[pd.edge_b[cross]]
    pts = np.concatenate([d[z >= zc], A + t[:, None] * (B - A)])
    owner = np.concatenate([pd.vert_poly[z >= zc], pd.edge_poly[cross]])
    zz = np.concatenate([z[z >= zc], np.full(int(cross.sum()), zc)])
    xs, ys = (pts @ r) / zz, (pts @ up) / zz
    order = np.argsort(owner, kind="stable")
    owner, xs, ys = owner[order], xs[order], ys[order]
    has = np.zeros(pd.n_polygons, bool)
    box = np.zeros((pd.n_polygons, 4))
    if owner.size:
        st = np.nonzero(np.r_[True, owner[1:] != owner[:-1]])[0]
        p = owner[st]
        has[p] = True
        box[p] = np.stack([np.minimum.reduceat(xs, st), np.minimum.reduceat(ys, st),
                           np.maximum.reduceat(xs, st), np.maximum.reduceat(ys, st)], axis=1)
    return box, has, r, up


def _receiver_image_boxes(pd: PolyData, eye: Source, near: float, rows: np.ndarray, r, up):
    """Image boxes of the receivers' grown boxes (the ones the clipper's frustum and fast-path
    box use, grown a little more), padded; and which receivers have every corner at z ≥ near
    (the others keep the plain candidate list)."""
    b = shapely.bounds(np.asarray(pd.own2d, dtype=object)[rows])
    gb = grown_boxes(b, 0.1 * 1.01)
    xs, ys = gb[:, [0, 2, 2, 0]], gb[:, [1, 1, 3, 3]]
    corners = (pd.c[rows, None, :] + xs[..., None] * pd.u[rows, None, :]
               + ys[..., None] * pd.v[rows, None, :]) - eye.p  # (n, 4, 3)
    z = corners @ eye.near_f
    ok = np.all(z >= near, axis=1)
    zs = np.where(z > 0, z, 1.0)
    ix, iy = (corners @ r) / zs, (corners @ up) / zs
    box = np.stack([ix.min(1), iy.min(1), ix.max(1), iy.max(1)], axis=1)
    pad = 1e-6 * np.hypot(box[:, 2] - box[:, 0], box[:, 3] - box[:, 1])[:, None] + 1e-12
    return box + pad * np.array([-1.0, -1.0, 1.0, 1.0]), ok


MAX_PLANE_GROUPS = 64  # straddle search: normal directions searched one by one (else plain list)


def _straddle_pairs(pd: PolyData, rows: np.ndarray):
    """(receiver, polygon) pairs, receivers from ``rows``, whose polygon's vertices may lie on
    both sides of the receiver's plane (conservative), and the receivers not searched.

    Receivers are grouped by normal direction (up to sign, to ~1e-6); a group's planes are
    searched with one 1D interval index of the polygons' vertex extents along the group's
    direction, widened by the group's spread of directions over the scene's radius. Only the
    :data:`MAX_PLANE_GROUPS` largest groups are searched.
    """
    C = pd.bbox_center
    Y = pd.vert - C
    rmax = float(np.sqrt(np.max(np.einsum("ij,ij->i", Y, Y)))) + 1e-300
    n = pd.n[rows]
    big = np.argmax(np.abs(n), axis=1)
    m = n * np.where(n[np.arange(rows.size), big] < 0, -1.0, 1.0)[:, None]
    _, grp, cnt = np.unique(np.round(m * 1e6).astype(np.int64), axis=0, return_inverse=True,
                            return_counts=True)
    grp = grp.reshape(-1)
    searched = np.argsort(-cnt, kind="stable")[:MAX_PLANE_GROUPS]
    st = pd.poly_vstart[:-1]
    qs, ts = [], []
    for g in searched:
        mem = np.nonzero(grp == g)[0]
        dbar = m[mem[0]]
        eps = float(np.max(np.linalg.norm(m[mem] - dbar, axis=1)))
        slack = 4.0 * (eps + 1e-12) * rmax + 1e-9 * pd.diag
        val = Y @ dbar
        lo, hi = np.minimum.reduceat(val, st) - slack, np.maximum.reduceat(val, st) + slack
        o = np.einsum("ij,ij->i", m[mem], pd.c[rows[mem]] - C)
        tree = shapely.STRtree(shapely.box(lo, -1.0, hi, 1.0))
        qi, ti = tree.query(shapely.points(o, np.zeros_like(o)))
        qs.append(mem[qi])
        ts.append(ti)
    done = np.isin(grp, searched)
    cat = (lambda a: np.concatenate(a) if a else np.zeros(0, np.int64))
    return cat(qs), cat(ts), ~done


def _seen_by_eye(pd: PolyData, eye: Source, near: float) -> np.ndarray:
    """Per polygon, whether some vertex of its outer ring lies at depth ≥ ``near`` along the
    view direction: the clipper's own test (``pipeline._eye_depths``, ring by ring).

    The depths are made for all vertices at once; a batched product may round differently
    from a ring's own (BLAS), so the polygons whose deepest vertex is within ``1e-9 × diag``
    of ``near`` (far beyond any rounding) are decided by the ring's own product."""
    zv = np.r_[(pd.vert - eye.p) @ eye.near_f, 0.0]  # a sentinel: reduceat's last end
    start = pd.poly_vstart[:-1]
    end = start + np.array([len(r[0]) for r in pd.rings], dtype=np.int64)
    z = np.maximum.reduceat(zv, np.ravel(np.stack([start, end], axis=1)))[::2]
    for i in np.flatnonzero(np.abs(z - near) <= 1e-9 * pd.diag).tolist():
        z[i] = float(np.max((pd.rings[i][0] - eye.p) @ eye.near_f))
    return z >= near


def eye_candidates(pd: PolyData, eye: Source, near: float, side: np.ndarray) -> list[np.ndarray]:
    """:func:`occluder_candidates` for the eye, less the polygons that cannot change a
    receiver's VISIBLE fragments; the kept ones in the same order.

    For a receiver R seen by the eye (every corner of its grown box at depth ≥ ``near``) a
    candidate O is kept when (a) the image-plane box of O's part beyond half the near distance
    meets the image box of R's grown box: whatever O hides of R (fast or precise path) and a
    coplanar O overlapping R lie inside the eye's frustum through that box; or (b) O may
    straddle R's plane: the fast path adds its plane's trace to R's candidate lines even when
    its shadow misses R. Candidates neither (a) nor (b) add no polygon and no line, so the
    fragments are those of the full list. Other receivers (behind or across the near plane, or
    in planes not searched) keep the full list; receivers the eye cannot see get none.
    """
    N = pd.n_polygons
    tree, lo, hi, qlo, qhi = _point_boxes(pd, eye)
    seen = np.nonzero((side != 0) & _seen_by_eye(pd, eye, near))[0]
    obox, has, r, up = _image_boxes(pd, eye, 0.5 * near)
    rbox, ok = _receiver_image_boxes(pd, eye, near, seen, r, up)
    vis = np.nonzero(has)[0]
    oq, ot = shapely.STRtree(shapely.box(*obox[vis].T)).query(shapely.box(*rbox.T))
    sq, st, unsearched = _straddle_pairs(pd, seen)
    qi = np.concatenate([oq, sq])
    ti = np.concatenate([vis[ot], st])
    full = ~ok | unsearched
    keep = ~full[qi]
    qi, ti = seen[qi[keep]], ti[keep]
    # the plain test, exactly as candidates() computes it, and the order of its STRtree
    inside = ((lo[ti, 0] <= qhi[qi, 0]) & (hi[ti, 0] >= qlo[qi, 0])
              & (lo[ti, 1] <= qhi[qi, 1]) & (hi[ti, 1] >= qlo[qi, 1])
              & (lo[ti, 2] <= qhi[qi, 2]) & (hi[ti, 2] >= qlo[qi, 2]) & (side[ti] != 0))
    key = sorted_unique(qi[inside] * N + ti[inside])
    qi, ti = key // N, key % N
    everything = tree.query(shapely.box(*(np.r_[lo.min(0)[:2], hi.max(0)[:2]]
                                          + np.array([-1.0, -1.0, 1.0, 1.0]))))
    if everything.size != N:  # not one leaf order to follow: the plain list
        return occluder_candidates(pd, eye, side)
    rank = np.empty(N, np.int64)
    rank[everything] = np.arange(N)
    order = np.lexsort((rank[ti], qi))
    out = _groups(qi[order], ti[order], N)
    rows = seen[full]
    if rows.size:
        fq, ft = _point_query(tree, lo, hi, qlo, qhi, rows)
        for i, c in zip(rows.tolist(), _groups(fq, ft, rows.size), strict=True):
            out[i] = c[side[c] != 0]
    return out
