"""Broad phase: per receiver, the polygons whose bounds can put them between it and a source.

:func:`candidates` is the conservative bounding-box test. For the camera (the eye as a point
source) that test is loose: the box of a receiver and the eye covers much of a site, so every
receiver got a large share of the scene as candidates. :func:`eye_candidates` keeps, of the very
same list and in its order, only the polygons that can change the receiver's fragments (see
its docstring): the topology is the same, bit for bit, with a fraction of the work.
"""

from __future__ import annotations

from dataclasses import dataclass, field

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
    return _groups(*_candidate_pairs(pd, src), pd.n_polygons)


def _candidate_pairs(pd: PolyData, src: Source) -> tuple[np.ndarray, np.ndarray]:
    """(receiver, candidate) pairs of :func:`candidates`, in the trees' query order."""
    N = pd.n_polygons
    pad = 1e-9 * pd.diag
    if not src.point:
        e1, e2 = frame_of(src.p)
        x, y = pd.vert @ e1, pd.vert @ e2
        st = pd.poly_vstart[:-1]
        boxes = shapely.box(np.minimum.reduceat(x, st) - pad, np.minimum.reduceat(y, st) - pad,
                            np.maximum.reduceat(x, st) + pad, np.maximum.reduceat(y, st) + pad)
        return shapely.STRtree(boxes).query(boxes)
    tree, lo, hi, qlo, qhi = _point_boxes(pd, src)
    return _point_query(tree, lo, hi, qlo, qhi, np.arange(N))


def occluder_candidates(pd: PolyData, src: Source, side: np.ndarray) -> list[np.ndarray]:
    """:func:`candidates` without the polygons the source grazes (``side`` 0, see sides()):
    the pairs dropped before they are grouped (the same lists, in the same order)."""
    qi, ti = _candidate_pairs(pd, src)
    keep = side[ti] != 0
    return _groups(qi[keep], ti[keep], pd.n_polygons)


def in_front(pd: PolyData, cands: list[np.ndarray], side: np.ndarray, tol_h: float,
             chunk: int = 1 << 20, first: int = 0,
             receivers: np.ndarray | None = None,
             list_sides: np.ndarray | None = None) -> list[np.ndarray]:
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
    its own, so any slice of receivers gives the same lists). ``receivers`` (``len(cands)``
    ints), when given, names each list's receiver instead (the clipper passes only the
    receivers a light lights: the others' lists are never read). ``list_sides``
    (``len(cands)`` signs), when given, is each list's side instead of ``side[receiver]``
    (lists of several sources at once).
    """
    counts = np.array([c.size for c in cands], dtype=np.int64)
    total = int(counts.sum())
    if total == 0:
        return cands
    owner = (first + np.arange(len(cands)) if receivers is None
             else np.asarray(receivers, dtype=np.int64))  # fmt: skip
    recv = np.repeat(owner, counts)
    sgn = side[recv] if list_sides is None else np.repeat(np.asarray(list_sides), counts)
    occ = np.concatenate(cands)
    keep = np.empty(total, bool)
    margin = 1e-12 * pd.diag
    for lo in range(0, total, chunk):  # bounded memory: ~5 vertices per pair
        r, o, sg = recv[lo : lo + chunk], occ[lo : lo + chunk], sgn[lo : lo + chunk]
        nv = pd.poly_vstart[o + 1] - pd.poly_vstart[o]
        vidx, offs = ragged_index(pd.poly_vstart[o], nv)
        pair = np.repeat(np.arange(o.size), nv)
        nrm = pd.n[r] * sg[:, None]
        h = np.einsum("ij,ij->i", pd.vert[vidx] - pd.c[r][pair], nrm[pair])
        keep[lo : lo + chunk] = np.maximum.reduceat(h, offs[:-1]) > tol_h - margin
    keep |= sgn == 0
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
    b = pd.own_box[rows]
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


@dataclass(eq=False)
class _StraddleIndex:
    """The search for (receiver, polygon) pairs, receivers from ``rows``, whose polygon's
    vertices may lie on both sides of the receiver's plane (conservative), made once
    (:func:`_straddle_index`): per receiver (position in ``rows``) its group and its plane's
    offset along the group's direction; per searched group, the polygons' widened extents
    along it (one 1D interval tree, made on first query and rebuilt after pickling)."""

    grp: np.ndarray  # (R,) group of each receiver
    searched: np.ndarray  # (R,) whether its group is searched
    offset: np.ndarray  # (R,) its plane's offset along its group's direction (searched only)
    extents: dict[int, tuple[np.ndarray, np.ndarray]]  # group -> (lo, hi) per polygon
    _trees: dict = field(default_factory=dict, repr=False)

    def query(self, pos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(receiver position, polygon) pairs of the receivers at positions ``pos`` (each
        receiver's pairs are its own, whatever receivers are asked with it)."""
        qs, ts = [], []
        for g, (lo, hi) in self.extents.items():
            sub = pos[self.grp[pos] == g]
            if not sub.size:
                continue
            tree = self._trees.get(g)
            if tree is None:
                tree = self._trees[g] = shapely.STRtree(shapely.box(lo, -1.0, hi, 1.0))
            o = self.offset[sub]
            qi, ti = tree.query(shapely.points(o, np.zeros_like(o)))
            qs.append(sub[qi])
            ts.append(ti)
        cat = (lambda a: np.concatenate(a) if a else np.zeros(0, np.int64))
        return cat(qs), cat(ts)

    def __getstate__(self):
        return {**self.__dict__, "_trees": {}}


def _straddle_index(pd: PolyData, rows: np.ndarray) -> _StraddleIndex:
    """Receivers are grouped by normal direction (up to sign, to ~1e-6); a group's planes are
    searched with one 1D interval index of the polygons' vertex extents along the group's
    direction, widened by the group's spread of directions over the scene's radius. Only the
    :data:`MAX_PLANE_GROUPS` largest groups are searched."""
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
    offset = np.zeros(rows.size)
    extents = {}
    for g in searched.tolist():
        mem = np.nonzero(grp == g)[0]
        dbar = m[mem[0]]
        eps = float(np.max(np.linalg.norm(m[mem] - dbar, axis=1)))
        slack = 4.0 * (eps + 1e-12) * rmax + 1e-9 * pd.diag
        val = Y @ dbar
        extents[g] = (np.minimum.reduceat(val, st) - slack, np.maximum.reduceat(val, st) + slack)
        offset[mem] = np.einsum("ij,ij->i", m[mem], pd.c[rows[mem]] - C)
    return _StraddleIndex(grp, np.isin(grp, searched), offset, extents)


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


class EyeCandidates:
    """:func:`eye_candidates`' lists, receiver by receiver (``cands[i]``), made for a block of
    receivers at a time (:meth:`prefetch`): what is common to all receivers (the trees, the
    image boxes, the straddle index) is made here once, and each receiver's list from them
    alone, so a block's lists are those of the whole at once, bit for bit — and the
    clipper's workers make the lists of their own receivers (0.8 s of a 10,001-polygon
    camera set-up, most of it the pairs).

    For a receiver R seen by the eye (every corner of its grown box at depth ≥ ``near``) a
    candidate O is kept when (a) the image-plane box of O's part beyond half the near distance
    meets the image box of R's grown box: whatever O hides of R (fast or precise path) and a
    coplanar O overlapping R lie inside the eye's frustum through that box; or (b) O may
    straddle R's plane: the fast path adds its plane's trace to R's candidate lines even when
    its shadow misses R. Candidates neither (a) nor (b) add no polygon and no line, so the
    fragments are those of the full list. Other receivers (behind or across the near plane, or
    in planes not searched) keep the full list; receivers the eye cannot see get none.
    """

    def __init__(self, pd: PolyData, eye: Source, near: float, side: np.ndarray) -> None:
        N = pd.n_polygons
        self.pd, self.eye, self.side = pd, eye, side
        self.lists: dict[int, np.ndarray] = {}
        _, lo, hi, qlo, qhi = _point_boxes(pd, eye)
        self._boxes = (lo, hi, qlo, qhi)
        self.seen = np.nonzero((side != 0) & _seen_by_eye(pd, eye, near))[0]
        self._pos = np.full(N, -1, np.int64)  # receiver -> its position in seen
        self._pos[self.seen] = np.arange(self.seen.size)
        obox, has, r, up = _image_boxes(pd, eye, 0.5 * near)
        self._rbox, ok = _receiver_image_boxes(pd, eye, near, self.seen, r, up)
        self._vis = np.nonzero(has)[0]
        self._obox = obox[self._vis]
        self._straddle = _straddle_index(pd, self.seen)
        self._full = ~ok | ~self._straddle.searched
        self._trees: dict = {}
        everything = self._tree("point").query(shapely.box(*(
            np.r_[lo.min(0)[:2], hi.max(0)[:2]] + np.array([-1.0, -1.0, 1.0, 1.0]))))
        self._plain = everything.size != N  # not one leaf order to follow: the plain lists
        if self._plain:
            self.lists = dict(enumerate(occluder_candidates(pd, eye, side)))
        else:
            self._rank = np.empty(N, np.int64)
            self._rank[everything] = np.arange(N)

    def _tree(self, which: str):
        """The point-source test's STRtree or the image boxes' (made on first use: a worker
        that unpickles this makes its own)."""
        tree = self._trees.get(which)
        if tree is None:
            if which == "point":
                lo, hi = self._boxes[0], self._boxes[1]
                tree = shapely.STRtree(shapely.box(lo[:, 0], lo[:, 1], hi[:, 0], hi[:, 1]))
            else:
                tree = shapely.STRtree(shapely.box(*self._obox.T))
            self._trees[which] = tree
        return tree

    def __getstate__(self):
        return {**self.__dict__, "_trees": {}}

    def __getitem__(self, i: int) -> np.ndarray:
        got = self.lists.get(i)
        if got is None:
            self.prefetch([i])
            got = self.lists[i]
        return got

    def prefetch(self, receivers) -> None:
        """Make the lists of ``receivers`` not made yet, all at once."""
        todo = np.array([i for i in receivers if i not in self.lists], dtype=np.int64)
        if not todo.size:
            return
        N = self.pd.n_polygons
        lo, hi, qlo, qhi = self._boxes
        side = self.side
        pos = self._pos[todo]
        pos = pos[pos >= 0]  # the receivers the eye may see; the others get none
        for i in todo.tolist():
            self.lists[i] = np.zeros(0, np.int64)
        if not pos.size:
            return
        oq, ot = self._tree("image").query(shapely.box(*self._rbox[pos].T))
        sq, st = self._straddle.query(pos)
        qi = np.concatenate([pos[oq], sq])
        ti = np.concatenate([self._vis[ot], st])
        keep = ~self._full[qi]
        qi, ti = self.seen[qi[keep]], ti[keep]
        # the plain test, exactly as candidates() computes it, and the order of its STRtree
        inside = ((lo[ti, 0] <= qhi[qi, 0]) & (hi[ti, 0] >= qlo[qi, 0])
                  & (lo[ti, 1] <= qhi[qi, 1]) & (hi[ti, 1] >= qlo[qi, 1])
                  & (lo[ti, 2] <= qhi[qi, 2]) & (hi[ti, 2] >= qlo[qi, 2]) & (side[ti] != 0))
        key = sorted_unique(qi[inside] * N + ti[inside])
        qi, ti = key // N, key % N
        order = np.lexsort((self._rank[ti], qi))
        qi, ti = qi[order], ti[order]
        rows = self.seen[pos]
        cuts = np.searchsorted(qi, rows, side="left"), np.searchsorted(qi, rows, side="right")
        for i, a, b in zip(rows.tolist(), cuts[0].tolist(), cuts[1].tolist(), strict=True):
            self.lists[i] = ti[a:b]
        full = rows[self._full[pos]]
        if full.size:
            fq, ft = _point_query(self._tree("point"), lo, hi, qlo, qhi, full)
            for i, c in zip(full.tolist(), _groups(fq, ft, full.size), strict=True):
                self.lists[i] = c[side[c] != 0]


def eye_candidates(pd: PolyData, eye: Source, near: float, side: np.ndarray) -> list[np.ndarray]:
    """:func:`occluder_candidates` for the eye, less the polygons that cannot change a
    receiver's VISIBLE fragments; the kept ones in the same order (:class:`EyeCandidates`,
    every receiver's list at once)."""
    cands = EyeCandidates(pd, eye, near, side)
    cands.prefetch(range(pd.n_polygons))
    return [cands[i] for i in range(pd.n_polygons)]
