"""Which suns share a receiver's shadow topology: the signature of its arrangement (numpy).

Under a directional light the lit region of a receiver R is R minus the union of the
shadows cast on R's plane: each caster's part in front of R (clipped to the half-space on the
sun's side, which does not depend on the sun) projected along the sun's direction. The
region's combinatorial structure -- which lines bound it, meeting in which order, so its plane
labels (:mod:`.types`) -- is a function of the *arrangement* of the segments involved: R's
ring edges (fixed) and the shadows' edges (moving with the sun). This module computes, for
many suns at once, a signature such that two suns with equal signatures have the same
labelled lit region; the clipper then needs to run for one sun of each signature only
(:mod:`jaxshade.sun._reuse`).

The *arrangement* of receiver R (seen from side ``sgn``) under a sun:

* which casters are *active*: not grazed by the sun (the clipper drops those), not a face of a
  closed solid turned toward the sun (:mod:`.solids`), their shadow meeting R's bounding box
  (grown by a margin, :func:`_grown`) -- a shadow outside it cannot touch R;
* for every ordered pair of segments (a, b) of R and the active shadows, the side of a's line
  each endpoint of b lies on (+1, -1, or 0 when the distance is at most :data:`EPS_ZERO`: the
  same points, as where two casters share an edge or a caster touches R's plane) -- the order
  type of the endpoints, which fixes which segments cross and the order in which two
  non-crossing segments cross a third; an edge two active casters share whose shadows lie on
  its two sides (a solid's seam, a window in its wall's hole) is inside their union and left
  out (:func:`_inner`);
* for every segment, the order of its proper crossings along it (two segments that cross each
  other and a third can swap there with no endpoint changing side: a triangle inverting);
* for every ring, whether its first vertex lies inside R and inside each active shadow (for
  the parts of the arrangement that touch nothing else).

Two suns with equal arrangements have the same labelled lit region. The *signature* keeps of
it what can bound the lit region (:func:`_lit_rows`): the records of events (crossings,
touching endpoints) lying more than :data:`EPS_CLEAR` inside a shadow other than those of
their own two segments, or outside R, are dropped, and so are the containments of a ring
whose first vertex lies so deep. Inside-ness is a property of the arrangement, so this is
decided on one sun of each arrangement; suns whose shadows differ only where they are
covered anyway then share a signature.

Two arrangements need no records: no active caster (:data:`WHOLE`: the lit region is R) and
an active shadow that holds R's grown box, no edge of it entering the box (:data:`DARK`: the
lit region is empty, whatever the other shadows do).

A sun is *ambiguous* for R when any of these numbers lies within :data:`EPS_CLEAR` of a
change without being a structural zero: a point between EPS_ZERO and EPS_CLEAR from a line,
two crossings that close along a segment, a first vertex that close to a shadow's edge. Such
a sun is computed by the clipper itself. Every distance is in scene units, the tolerances a
multiple of the scene diagonal; EPS_CLEAR is far above the clipper's snap grid (1e-9 of the
diagonal), so no decision the clipper makes on its grid differs between suns of one
signature.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .polygon_data import PolyData
from .ragged import ragged_index
from .solids import Solids
from .sources import GRAZING

if TYPE_CHECKING:  # annotations only: strings, never evaluated (__future__)
    from jaxtyping import Bool, Float, Int

EPS_ZERO = 1e-12  # × scene diagonal: a distance this small is a structural zero
EPS_CLEAR = 1e-7  # × scene diagonal: a distance below this (and above EPS_ZERO) is ambiguous
# signature ids of the two arrangements whose lit region needs no clipper: no active shadow
# (R lit whole), one active shadow holding R's grown box (R dark)
WHOLE, DARK = -3, -4
SUN_BLOCK = 2048  # suns per array pass (memory: ~ block × segments² × 8 bytes per array)


@dataclass(frozen=True, eq=False)
class ReceiverSide:
    """Receiver ``i`` lit from side ``sgn`` (+1: its front): what its arrangement is made of.

    Frame: origin ``c`` (R's centroid), unit normal ``n`` (R's front normal, not turned), axes
    ``u``, ``v``. ``r_xy`` (a, 2) are R's ring vertices in (u, v) about c; ``r_seg`` (ns, 2)
    index them, ring by ring, each vertex to the next. The casters (polygon indices
    ``casters``, J of them) are cut to the half-space sgn·n·(x − c) ≥ 0: their vertices
    ``c_xyz`` (M, 3), heights ``c_h`` (M,) = n·(x − c), owner slot ``c_owner`` (M,);
    segments ``c_seg`` (E, 2) into them, ``c_seg_owner`` (E,); ``c_ring_first`` the first
    vertex of every cut ring, ``c_ring_owner`` its caster slot. ``box`` is R's bounding box
    (x0, y0, x1, y1) in the frame.
    """

    i: int
    sgn: int
    c: Float[np.ndarray, "3"]
    n: Float[np.ndarray, "3"]
    u: Float[np.ndarray, "3"]
    v: Float[np.ndarray, "3"]
    r_xy: Float[np.ndarray, "a 2"]
    r_seg: Int[np.ndarray, "ns 2"]
    r_ring_first: Int[np.ndarray, " nr"]
    box: Float[np.ndarray, "4"]
    casters: Int[np.ndarray, " J"]
    caster_normals: Float[np.ndarray, "J 3"]
    # the outward normal of a caster that is a face of a solid R may leave out when the face
    # is turned toward the sun (:mod:`.solids`), zeros for the others
    caster_outward: Float[np.ndarray, "J 3"]
    c_xyz: Float[np.ndarray, "M 3"]
    c_h: Float[np.ndarray, " M"]
    c_owner: Int[np.ndarray, " M"]
    c_seg: Int[np.ndarray, "E 2"]
    c_seg_owner: Int[np.ndarray, " E"]
    c_ring_first: Int[np.ndarray, " Q"]
    c_ring_owner: Int[np.ndarray, " Q"]
    diag: float
    # per caster segment, the segment of another caster between the same two points (−1:
    # none), and +1 when the two run opposite ways, −1 the same way (:func:`_twins`)
    c_seg_twin: Int[np.ndarray, " E"]
    c_seg_twin_way: Int[np.ndarray, " E"]


def _cut_ring(ring: np.ndarray, h: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """Sutherland–Hodgman of one ring (k, 3) against h ≥ 0 (heights ``h`` of its vertices):
    the kept points and their heights, None when fewer than 3 remain. Points where an edge
    crosses h = 0 get height exactly 0 (they lie on R's plane, so no sun moves them)."""
    pts, hs = [], []
    k = ring.shape[0]
    for a in range(k):
        b = (a + 1) % k
        ha, hb = float(h[a]), float(h[b])
        if ha >= 0.0:
            pts.append(ring[a])
            hs.append(ha)
        if (ha > 0.0 > hb) or (ha < 0.0 < hb):
            # from the kept end, so that an edge two polygons share (run each way) is cut
            # at the same point, bit for bit (:func:`_twins`)
            p, q, hp, hq = (a, b, ha, hb) if ha > 0.0 else (b, a, hb, ha)
            pts.append(ring[p] + (ring[q] - ring[p]) * (hp / (hp - hq)))
            hs.append(0.0)
    if len(pts) < 3:
        return None
    return np.asarray(pts), np.asarray(hs)


def cone_candidates(pd: PolyData, d: Float[np.ndarray, "S 3"]) -> list[Int[np.ndarray, " k"]]:
    """Per receiver, the polygons that may shade it under some travel direction of ``d``:
    those whose bounding sphere meets the cylinder swept by the receiver's toward the sun,
    for a sun in the cone around the directions' mean that holds them all (conservative:
    a polygon left out casts nothing on the receiver under any of these suns)."""
    w = -d.sum(axis=0)
    w /= np.linalg.norm(w)
    theta = float(np.arccos(np.clip((-d) @ w, -1.0, 1.0)).max()) + 1e-9
    ctr = 0.5 * (pd.lo + pd.hi)
    rad = 0.5 * np.linalg.norm(pd.hi - pd.lo, axis=1) + 1e-9 * pd.diag
    out = []
    for i in range(pd.n_polygons):
        r = ctr - ctr[i]
        dist = np.linalg.norm(r, axis=1)
        reach = rad + rad[i]
        with np.errstate(invalid="ignore", divide="ignore"):
            ang = np.arccos(np.clip((r @ w) / np.where(dist > 0, dist, 1.0), -1.0, 1.0))
            slack = np.arcsin(np.clip(reach / np.where(dist > 0, dist, 1.0), 0.0, 1.0))
        near = (dist <= reach) | (ang <= theta + slack)
        near[i] = False
        out.append(np.flatnonzero(near))
    return out


def receiver_side(pd: PolyData, i: int, sgn: int, tol_h: float,
                  candidates: Int[np.ndarray, " k"] | None = None,
                  solids: Solids | None = None) -> ReceiverSide:
    """The arrangement's pieces of receiver ``i`` lit from side ``sgn``: its rings in its frame
    and every other polygon's (of ``candidates``, default all) part more than ``tol_h`` in
    front of it, cut to that side (every sun lighting that side sees the same parts: only
    their projection moves); with ``solids``, which casters are faces of a solid whose
    sun-turned faces R may leave out (:meth:`.solids.Solids.may_leave_out`)."""
    c, n, u, v = pd.c[i], pd.n[i], pd.u[i], pd.v[i]
    r_xy, r_seg, r_first = [], [], []
    base = 0
    for ring in pd.rings[i]:
        d = ring - c
        r_xy.append(np.stack([d @ u, d @ v], axis=1))
        k = ring.shape[0]
        r_seg.append(np.stack([base + np.arange(k), base + (np.arange(k) + 1) % k], axis=1))
        r_first.append(base)
        base += k
    r_xy = np.concatenate(r_xy)
    h_all = (pd.vert - c) @ n
    noise = 16.0 * np.finfo(np.float64).eps * np.linalg.norm(pd.vert - c, axis=1)
    h_all = np.where(np.abs(h_all) <= noise, 0.0, h_all)  # as the clipper's heights
    hmax = np.maximum.reduceat(sgn * h_all, pd.poly_vstart[:-1])
    casters, xyz, hh, owner, seg, seg_owner, first, first_owner = [], [], [], [], [], [], [], []
    m = 0
    front = hmax > tol_h
    if candidates is not None:
        pick = np.zeros(front.size, bool)
        pick[candidates] = True
        front &= pick
    for j in np.flatnonzero(front).tolist():
        if j == i:
            continue
        slot, got, pos = len(casters), False, pd.poly_vstart[j]
        for ring in pd.rings[j]:
            k = ring.shape[0]
            cut = _cut_ring(ring, sgn * h_all[pos : pos + k])
            pos += k
            if cut is None:
                continue
            p, hs = cut
            q = p.shape[0]
            xyz.append(p)
            hh.append(sgn * hs)
            owner.append(np.full(q, slot))
            seg.append(np.stack([m + np.arange(q), m + (np.arange(q) + 1) % q], axis=1))
            seg_owner.append(np.full(q, slot))
            first.append(m)
            first_owner.append(slot)
            m += q
            got = True
        if got:
            casters.append(j)
    cat = (lambda a, shape: np.concatenate(a) if a else np.zeros(shape))  # noqa: E731
    ints = (lambda a, shape: cat(a, shape).astype(np.int64))  # noqa: E731
    cs = np.asarray(casters, dtype=np.int64)
    c_xyz, c_seg, c_seg_owner = cat(xyz, (0, 3)), ints(seg, (0, 2)), ints(seg_owner, (0,))
    twin, way = _twins(c_xyz, c_seg, c_seg_owner, float(pd.diag))
    outward = np.zeros((cs.size, 3))
    if solids is not None and cs.size:
        ok = np.isin(solids.solid[cs], solids.may_leave_out(pd, i, sgn))
        outward[ok] = solids.outward[cs[ok]]
    return ReceiverSide(
        i=i, sgn=sgn, c=c, n=n, u=u, v=v, r_xy=r_xy, r_seg=np.concatenate(r_seg),
        r_ring_first=np.asarray(r_first, dtype=np.int64),
        box=np.array([r_xy[:, 0].min(), r_xy[:, 1].min(), r_xy[:, 0].max(), r_xy[:, 1].max()]),
        casters=cs, caster_normals=pd.n[cs] if cs.size else np.zeros((0, 3)),
        caster_outward=outward,
        c_xyz=c_xyz, c_h=cat(hh, (0,)), c_owner=ints(owner, (0,)),
        c_seg=c_seg, c_seg_owner=c_seg_owner,
        c_ring_first=np.asarray(first, dtype=np.int64),
        c_ring_owner=np.asarray(first_owner, dtype=np.int64), diag=float(pd.diag),
        c_seg_twin=twin, c_seg_twin_way=way,
    )


def _twins(xyz: np.ndarray, seg: np.ndarray, owner: np.ndarray, diag: float
           ) -> tuple[np.ndarray, np.ndarray]:
    """Per segment, the one segment of another caster with the same two end points (on a grid
    of :data:`EPS_ZERO` × ``diag``), −1 where there is none or more than one; and +1 where
    the twins run opposite ways. Two casters sharing an edge (a solid's faces, a window and
    its wall's hole) cast shadows that share its image; when they lie on its two sides, it
    is inside their union and no boundary of the lit region (:func:`_signature_rows`)."""
    E = seg.shape[0]
    twin = np.full(E, -1, np.int64)
    way = np.zeros(E, np.int64)
    if E == 0:
        return twin, way
    q = np.round(xyz / (EPS_ZERO * diag)).astype(np.int64)
    pts = [q[k].tobytes() for k in range(q.shape[0])]
    uses: dict[tuple[bytes, bytes], list[int]] = {}
    for e in range(E):
        a, b = pts[int(seg[e, 0])], pts[int(seg[e, 1])]
        uses.setdefault((a, b) if a < b else (b, a), []).append(e)
    for es in uses.values():
        if len(es) != 2 or owner[es[0]] == owner[es[1]]:
            continue
        e, f = es
        twin[e], twin[f] = f, e
        same = pts[int(seg[e, 0])] == pts[int(seg[f, 0])]
        way[e] = way[f] = -1 if same else 1
    return twin, way


def shadow_points(rs: ReceiverSide, d: Float[np.ndarray, "S 3"]) -> Float[np.ndarray, "S M 2"]:
    """The casters' cut vertices projected along each travel direction ``d`` onto R's plane,
    in R's frame: x − d (n·(x − c)) / (n·d)."""
    nd = d @ rs.n
    t = rs.c_h[None, :] / nd[:, None]
    rel = rs.c_xyz - rs.c
    xs = (rel @ rs.u)[None, :] - (d @ rs.u)[:, None] * t
    ys = (rel @ rs.v)[None, :] - (d @ rs.v)[:, None] * t
    return np.stack([xs, ys], axis=2)


def active_casters(rs: ReceiverSide, d: Float[np.ndarray, "S 3"],
                   xy: Float[np.ndarray, "S M 2"]) -> Bool[np.ndarray, "S J"]:
    """Per sun and caster: not grazed by the sun (:func:`.sources.sides`), not a face of a
    solid turned toward the sun that R may leave out (:mod:`.solids`: the solid's other faces
    cast its whole shadow), and its shadow meets R's grown box (:func:`_grown`,
    :func:`_meets_box`)."""
    return _plain(rs, d, xy)[0]


def _near_casters(rs: ReceiverSide, d: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """:func:`active_casters` but for the last test: the shadow's bounding box meeting R's
    grown box instead of the shadow itself (S, J)."""
    J = rs.casters.size
    if J == 0:
        return np.zeros((d.shape[0], 0), bool)
    grazed = np.abs(d @ rs.caster_normals.T) <= GRAZING
    grazed |= (d @ rs.caster_outward.T) < -GRAZING  # a solid's face turned toward the sun
    starts = np.flatnonzero(np.r_[True, rs.c_owner[1:] != rs.c_owner[:-1]])
    x0, y0, x1, y1 = _grown(rs.box, rs.diag)
    lo = np.minimum.reduceat(xy, starts, axis=1)
    hi = np.maximum.reduceat(xy, starts, axis=1)
    meet = ((lo[..., 0] <= x1) & (hi[..., 0] >= x0) & (lo[..., 1] <= y1) & (hi[..., 1] >= y0))
    return meet & ~grazed


def _meets_box(rs: ReceiverSide, xy: np.ndarray, clipped) -> tuple[np.ndarray, np.ndarray]:
    """Per sun and caster (S, J): its shadow meets R's grown box -- an edge of it has a part
    in the box (``clipped``: :func:`_clip_casters`), or it holds R's first vertex (then it
    holds the whole box: no edge enters); and whether it *holds* the box so. A shadow whose
    bounding box meets R's but which passes by (beside a corner, over a hole) leaves R's
    arrangement as it is without it, so it is not part of the signature."""
    S, J = xy.shape[0], rs.casters.size
    edge_in = np.zeros((S, J), bool)
    np.logical_or.at(edge_in, (slice(None), rs.c_seg_owner), clipped[2])
    if J == 0:
        return edge_in, edge_in
    A, B = xy[:, rs.c_seg[:, 0]], xy[:, rs.c_seg[:, 1]]
    par, _ = _in_regions(A, B, rs.c_seg_owner, J, np.arange(S),
                         np.broadcast_to(rs.r_xy[0], (S, 2)), 0.0)
    holds = (par == 1) & ~edge_in
    return edge_in | holds, holds


def _clip_to_box(A: np.ndarray, B: np.ndarray, box) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Liang–Barsky: segments A → B (S, m, 2) cut to ``box`` (x0, y0, x1, y1); the cut
    endpoints and whether anything is left (S, m). What lies outside the box cannot touch
    R (inside it); cutting keeps crossings out there from changing the signature."""
    dv = B - A
    t0 = np.zeros(A.shape[:2])
    t1 = np.ones(A.shape[:2])
    keep = np.ones(A.shape[:2], bool)
    for ax, lo, hi in ((0, box[0], box[2]), (1, box[1], box[3])):
        p, dd = A[..., ax], dv[..., ax]
        flat = dd == 0.0
        keep &= ~(flat & ((p < lo) | (p > hi)))
        with np.errstate(divide="ignore", invalid="ignore"):
            ta, tb = (lo - p) / dd, (hi - p) / dd
        t0 = np.where(flat, t0, np.maximum(t0, np.minimum(ta, tb)))
        t1 = np.where(flat, t1, np.minimum(t1, np.maximum(ta, tb)))
    keep &= t0 < t1
    lo_b, hi_b = np.array(box[:2]), np.array(box[2:])
    A2 = np.clip(A + t0[..., None] * dv, lo_b, hi_b)
    B2 = np.clip(A + t1[..., None] * dv, lo_b, hi_b)
    # an endpoint inside the box stays itself, bit for bit (shared ring vertices stay shared)
    A2 = np.where((t0 == 0.0)[..., None], A, A2)
    B2 = np.where((t1 == 1.0)[..., None], B, B2)
    return A2, B2, keep


def _pairs(A: np.ndarray, B: np.ndarray, keep: np.ndarray, z: float, clear: float,
           group: np.ndarray):
    """How the segments A → B (S, m, 2) present (``keep`` (S, m)) meet, pair by pair.

    Only pairs of different ``group`` (m,) whose bounding boxes come within ``clear`` are
    looked at: the others are apart, or fixed (R's edges and the box's never move; the edges of
    one projected ring keep their relations, an affine image's), so equal for every sun. A pair
    *meets* when it crosses properly or touches (an endpoint of one within ``z`` of the other:
    shared vertices, T-junctions, collinear overlaps). Returns, per sun, the meeting pairs'
    records (sun, a, b, touching, and for a touching pair the sides (+1, −1, 0 within ``z``) of
    each segment's endpoints from the other's line), the events along each segment (sun,
    segment, other, kind: 0 crossing, 1 the other's start, 2 its end on it), their ranks along
    the segment (ties within ``z`` share one), and per sun whether anything is ambiguous: an
    endpoint between ``z`` and ``clear`` from a segment, or two events along a segment that
    close but not tied. The sides of a far point from a line change nothing and are not
    recorded.
    """
    S, m = keep.shape
    lo, hi = np.minimum(A, B) - clear, np.maximum(A, B) + clear
    ia, ib = np.triu_indices(m, 1)
    differ = group[ia] != group[ib]
    ia, ib = ia[differ], ib[differ]
    ov = (keep[:, ia] & keep[:, ib]
          & (lo[:, ia, 0] <= hi[:, ib, 0]) & (lo[:, ib, 0] <= hi[:, ia, 0])
          & (lo[:, ia, 1] <= hi[:, ib, 1]) & (lo[:, ib, 1] <= hi[:, ia, 1]))
    sn, pk = np.nonzero(ov)
    a, b = ia[pk], ib[pk]
    Aa, Ab = A[sn, a], A[sn, b]
    da, db = B[sn, a] - Aa, B[sn, b] - Ab
    la, lb = np.hypot(da[:, 0], da[:, 1]), np.hypot(db[:, 0], db[:, 1])

    def rel(Q, P0, d, ln):  # signed distance from the line, along it, to the segment
        rx, ry = Q[:, 0] - P0[:, 0], Q[:, 1] - P0[:, 1]
        inv = 1.0 / np.where(ln > 0, ln, 1.0)
        side = (d[:, 0] * ry - d[:, 1] * rx) * inv
        along = (d[:, 0] * rx + d[:, 1] * ry) * inv
        beyond = np.maximum(np.maximum(-along, along - ln), 0.0)
        return side, along, np.hypot(side, beyond)

    Ba, Bb = Aa + da, Ab + db
    sb0, tb0, gb0 = rel(Ab, Aa, da, la)  # b's ends from a
    sb1, tb1, gb1 = rel(Bb, Aa, da, la)
    sa0, ta0, ga0 = rel(Aa, Ab, db, lb)  # a's ends from b
    sa1, ta1, ga1 = rel(Ba, Ab, db, lb)
    g = np.stack([gb0, gb1, ga0, ga1])
    bad = ((g > z) & (g <= clear)).any(axis=0)
    on = g <= z
    touch = on.any(axis=0)
    q = np.stack([_sign(x, z) for x in (sb0, sb1, sa0, sa1)])
    proper = ~touch & (q[0] * q[1] < 0) & (q[2] * q[3] < 0)
    meet = touch | proper
    amb = np.bincount(sn[bad], minlength=S) > 0
    # the pairs' records: touching pairs with their four sides, crossings without
    pairs = np.stack([sn, a, b, touch.astype(np.int64), *q], axis=1)[meet]
    # events along a and along b
    den = da[:, 0] * db[:, 1] - da[:, 1] * db[:, 0]
    rx, ry = Ab[:, 0] - Aa[:, 0], Ab[:, 1] - Aa[:, 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        ta = (rx * db[:, 1] - ry * db[:, 0]) / den * la  # crossing, distance along a
        tb = (rx * da[:, 1] - ry * da[:, 0]) / den * lb  # ... along b
    with np.errstate(invalid="ignore"):
        x = Aa + da * (ta / np.where(la > 0, la, 1.0))[:, None]  # the crossing point
    ev, where = [], []
    for seg, oth, kind, val, sel, pt in ((a, b, 0, ta, proper, x), (b, a, 0, tb, proper, x),
                                         (a, b, 1, tb0, on[0], Ab), (a, b, 2, tb1, on[1], Bb),
                                         (b, a, 1, ta0, on[2], Aa), (b, a, 2, ta1, on[3], Ba)):
        ev.append(np.stack([sn[sel], seg[sel], oth[sel], np.full(int(sel.sum()), kind)],
                           axis=1))
        ev.append(val[sel])
        where.append(pt[sel])
    events = np.concatenate(ev[0::2])
    vals = np.concatenate(ev[1::2])
    return pairs, events, vals, np.concatenate(where), amb


def _event_ranks(events: np.ndarray, vals: np.ndarray, z: float, clear: float, S: int):
    """Rank of each event along its segment (events (k, 4): sun, segment, other, kind;
    ``vals`` the distances along it), ties within ``z`` sharing one; and the suns with two
    events of one segment between ``z`` and ``clear`` apart."""
    if events.shape[0] == 0:
        return np.zeros(0, np.int64), np.zeros(S, bool)
    order = np.lexsort((vals, events[:, 1], events[:, 0]))
    sv, se = vals[order], events[order]
    same = (se[1:, 0] == se[:-1, 0]) & (se[1:, 1] == se[:-1, 1])
    gap = sv[1:] - sv[:-1]
    bad = same & (gap > z) & (gap <= clear)
    amb = np.bincount(se[1:, 0][bad], minlength=S) > 0
    new_group = np.r_[True, ~same]
    step = np.r_[0, (same & (gap > z)).astype(np.int64)]
    c = np.cumsum(step)
    start = np.maximum.accumulate(np.where(new_group, np.arange(c.size), 0))
    rank_sorted = c - c[start]
    rank = np.empty_like(rank_sorted)
    rank[order] = rank_sorted
    return rank, amb


def _sign(x: np.ndarray, z: float) -> np.ndarray:
    return np.where(np.abs(x) <= z, 0, np.sign(x)).astype(np.int8)


def _in_regions(A: np.ndarray, B: np.ndarray, seg_owner: np.ndarray, n_regions: int,
                sun: np.ndarray, pts: np.ndarray, grow: float
                ) -> tuple[np.ndarray, np.ndarray]:
    """Points ``pts`` (K, 2), each at sun ``sun`` (K,), against the regions bounded by the
    segments A → B (S, m, 2) of owner ``seg_owner`` (m,, nondecreasing: each segment's
    region, as 0: R, 1 + slot: an active shadow): the even-odd parity (K, G) and the
    distance to each region's boundary (K, G), ``inf`` for a point farther than ``grow``
    from the region's bounding box (only the (point, region) pairs in the box are tested,
    all in one pass)."""
    K = pts.shape[0]
    par = np.zeros((K, n_regions), np.int8)
    dist = np.full((K, n_regions), np.inf)
    if K == 0:
        return par, dist
    cnt = np.bincount(seg_owner, minlength=n_regions)
    first = np.r_[0, np.cumsum(cnt)[:-1]]
    has = np.flatnonzero(cnt)
    lo = np.minimum.reduceat(np.minimum(A, B), first[has], axis=1) - grow  # (S, G', 2)
    hi = np.maximum.reduceat(np.maximum(A, B), first[has], axis=1) + grow
    inb = np.all((pts[:, None, :] >= lo[sun]) & (pts[:, None, :] <= hi[sun]), axis=2)
    kq, gq = np.nonzero(inb)  # (point, region) pairs to test
    if kq.size == 0:
        return par, dist
    g = has[gq]
    sidx, offs = ragged_index(first[g], cnt[g])  # every segment of each pair's region
    kp = np.repeat(kq, cnt[g])
    s_ = sun[kp]
    ax, ay = A[s_, sidx, 0], A[s_, sidx, 1]
    bx, by = B[s_, sidx, 0], B[s_, sidx, 1]
    px, py = pts[kp, 0], pts[kp, 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        xi = ax + (py - ay) * (bx - ax) / (by - ay)
    cross = (((ay > py) != (by > py)) & (px < xi)).astype(np.int64)
    ex, ey = bx - ax, by - ay
    L2 = ex * ex + ey * ey
    t = np.clip(((px - ax) * ex + (py - ay) * ey) / np.where(L2 > 0, L2, 1.0), 0.0, 1.0)
    dd = np.hypot(ax + t * ex - px, ay + t * ey - py)
    par[kq, g] = np.add.reduceat(cross, offs[:-1]) % 2
    dist[kq, g] = np.minimum.reduceat(dd, offs[:-1])
    return par, dist


def _deep(par: np.ndarray, dist: np.ndarray, mine: np.ndarray, clear: float) -> np.ndarray:
    """Per point (K,): it lies more than ``clear`` inside a shadow (a region ≥ 1) or outside R
    (region 0), among the regions not ``mine`` (K, G) -- where no lit region's boundary can
    be (the shadows are closed, R's outside is not lit)."""
    far = dist > clear
    inside = (par == 1) & far
    inside[:, 0] = (par[:, 0] == 0) & far[:, 0]  # for R: outside it
    return (inside & ~mine).any(axis=1)


def _containment(P, seg, seg_owner, firsts, first_owner, n_regions, z, clear):
    """Per sun, ring (its first vertex) and region (0: R, 1 + slot: an active shadow):
    1 inside (even-odd), 0 outside, 2 on the region's boundary (within ``z``: the ring
    touches the region, which the orientations describe); per sun and ring, whether the vertex
    lies deep in a shadow or outside R (:func:`_deep`: then a ring that meets nothing lies
    there whole and bounds no lit region, and the events of one that meets something tell
    where it comes out); and per sun and ring whether the vertex lies between ``z`` and
    ``clear`` from the boundary of a region of another owner."""
    S, Q = P.shape[0], firsts.size
    A, B = P[:, seg[:, 0]], P[:, seg[:, 1]]  # (S, m, 2)
    sun = np.repeat(np.arange(S), Q)
    par, dist = _in_regions(A, B, seg_owner, n_regions, sun, P[:, firsts].reshape(-1, 2),
                            2.0 * clear)
    own = np.tile(first_owner, S)[:, None] == np.arange(n_regions)[None, :]
    close = (dist > z) & (dist <= clear) & ~own
    code = np.where(own, 0, np.where(dist <= z, 2, par)).astype(np.int8)
    deep = _deep(par, dist, own, clear)
    return code.reshape(S, Q, n_regions), deep.reshape(S, Q), close.any(axis=1).reshape(S, Q)


def signatures(rs: ReceiverSide, d: Float[np.ndarray, "S 3"]
               ) -> tuple[Int[np.ndarray, " S"], Bool[np.ndarray, " S"]]:
    """Group ids of the suns ``d`` (S, 3) (travel directions, all lighting ``rs``'s side):
    equal ids for equal arrangement signatures, and the ambiguous suns (their id is −1).
    Ids are local to this call (0 ... groups − 1), but for :data:`WHOLE` (no active
    shadow: the lit region is R) and :data:`DARK` (an active shadow holds R's grown box:
    the lit region is empty)."""
    S = d.shape[0]
    ids = np.full(S, -1, np.int64)
    amb = np.zeros(S, bool)
    if S == 0:
        return ids, amb
    z, clear = EPS_ZERO * rs.diag, EPS_CLEAR * rs.diag
    keys: dict[bytes, int] = {}
    for lo in range(0, S, SUN_BLOCK):
        dd = d[lo : lo + SUN_BLOCK]
        xy = shadow_points(rs, dd)
        act, clipped, plain = _plain(rs, dd, xy)
        ids[lo : lo + dd.shape[0]] = plain
        packed = np.packbits(act, axis=1)
        masks, inv = np.unique(packed, axis=0, return_inverse=True)
        inv = np.where(plain < -1, -1, inv.ravel())
        for g in range(masks.shape[0]):
            rows = np.flatnonzero(inv == g)
            if rows.size == 0:
                continue
            mask = act[rows[0]]
            rows_sig, rows_amb = _signature_rows(rs, xy[rows], dd[rows], mask, z, clear,
                                                 tuple(c[rows] for c in clipped))
            head = b"m" + masks[g].tobytes() + b"|"
            for r, row, a in zip(rows.tolist(), rows_sig, rows_amb.tolist(), strict=True):
                if a:
                    amb[lo + r] = True
                    continue
                key = head + row
                ids[lo + r] = keys.setdefault(key, len(keys))
    return ids, amb


def _plain(rs: ReceiverSide, d: np.ndarray, xy: np.ndarray):
    """The active casters (S, J) of suns ``d`` with shadow points ``xy`` (S, M, 2), their
    segments cut to R's grown box (:func:`_clip_casters`), and per sun :data:`WHOLE` (no
    active caster), :data:`DARK` (an active shadow holds the grown box whole, no edge of it
    entering: R is dark whatever the other shadows do) or −1 (neither: the lit region needs
    the arrangement)."""
    near = _near_casters(rs, d, xy)
    clipped = _clip_casters(rs, xy, near.any(axis=0))
    meets, holds = _meets_box(rs, xy, clipped)
    act = near & meets
    plain = np.where((act & holds).any(axis=1), DARK, np.where(act.any(axis=1), -1, WHOLE))
    return act, clipped, plain


def plain_suns(rs: ReceiverSide, d: Float[np.ndarray, "S 3"]) -> Int[np.ndarray, " S"]:
    """Per sun of ``d`` (S, 3): :data:`WHOLE`, :data:`DARK` or −1, as :func:`signatures`
    finds them, without the signatures -- for a receiver whose arrangement would cost more
    than the clipper (memory: a block of suns × the casters' segments × 6 arrays of
    doubles, blocks of ~2²⁰ values)."""
    S = d.shape[0]
    out = np.full(S, -1, np.int64)
    step = max(1, min(SUN_BLOCK, (1 << 20) // max(rs.c_seg.shape[0], 1)))
    for lo in range(0, S, step):
        dd = d[lo : lo + step]
        out[lo : lo + dd.shape[0]] = _plain(rs, dd, shadow_points(rs, dd))[2]
    return out


def _clip_casters(rs: ReceiverSide, xy: np.ndarray, near: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`_clip_to_box` of the casters' segments (S, E) projected at ``xy`` (S, M, 2) to
    R's grown box: computed for the casters ``near`` (J,) (:func:`_near_casters` under some
    sun), nothing left of the others'."""
    E = rs.c_seg.shape[0]
    S = xy.shape[0]
    A = np.zeros((S, E, 2))
    B = np.zeros((S, E, 2))
    keep = np.zeros((S, E), bool)
    if E == 0:
        return A, B, keep
    cols = np.flatnonzero(near[rs.c_seg_owner])
    if cols.size:
        A[:, cols], B[:, cols], keep[:, cols] = _clip_to_box(
            xy[:, rs.c_seg[cols, 0]], xy[:, rs.c_seg[cols, 1]], _grown(rs.box, rs.diag))
    return A, B, keep


def _signature_rows(rs: ReceiverSide, xy: np.ndarray, d: np.ndarray, mask: np.ndarray,
                    z: float, clear: float, clipped) -> tuple[list[bytes], np.ndarray]:
    """The signature bytes and ambiguity of suns (directions ``d``) whose active casters are
    ``mask``; ``clipped``: :func:`_clip_to_box` of their casters' segments."""
    S = xy.shape[0]
    slots = np.flatnonzero(mask)
    na = rs.r_xy.shape[0]
    vid = np.flatnonzero(np.isin(rs.c_owner, slots))
    remap = np.full(rs.c_owner.size, -1, np.int64)
    remap[vid] = na + np.arange(vid.size)
    P = np.concatenate([np.broadcast_to(rs.r_xy, (S,) + rs.r_xy.shape), xy[:, vid]], axis=1)
    keep_s = np.isin(rs.c_seg_owner, slots)
    slot_region = np.full(max(rs.casters.size, 1), -1, np.int64)
    slot_region[slots] = 1 + np.arange(slots.size)
    cseg = remap[rs.c_seg[keep_s]]
    seg = np.concatenate([rs.r_seg, cseg])
    seg_owner = np.concatenate([np.zeros(rs.r_seg.shape[0], np.int64),
                                slot_region[rs.c_seg_owner[keep_s]]])
    keep_f = np.isin(rs.c_ring_owner, slots)
    firsts = np.concatenate([rs.r_ring_first, remap[rs.c_ring_first[keep_f]]])
    f_owner = np.concatenate([np.zeros(rs.r_ring_first.size, np.int64),
                              slot_region[rs.c_ring_owner[keep_f]]])
    # the arrangement inside R's box grown by a margin: R's edges, the box's, the shadows'
    # edges cut to it
    box = _grown(rs.box, rs.diag)
    corners = np.array([[box[0], box[1]], [box[2], box[1]], [box[2], box[3]], [box[0], box[3]]])
    bA = np.broadcast_to(corners, (S, 4, 2))
    bB = np.broadcast_to(np.roll(corners, -1, axis=0), (S, 4, 2))
    cA, cB, ckeep = (c[:, keep_s] for c in clipped)  # the same points as P[:, cseg]
    facing = (d @ rs.caster_normals[slots].T) > 0
    ckeep &= ~_inner(rs, keep_s, slots, slot_region, facing)
    rA, rB = P[:, rs.r_seg[:, 0]], P[:, rs.r_seg[:, 1]]
    A = np.concatenate([rA, bA, cA], axis=1)
    B = np.concatenate([rB, bB, cB], axis=1)
    keep = np.concatenate([np.ones((S, rs.r_seg.shape[0] + 4), bool), ckeep], axis=1)
    ring = np.searchsorted(rs.c_ring_first, rs.c_seg[keep_s, 0], side="right")
    group = np.concatenate([np.zeros(rs.r_seg.shape[0] + 4, np.int64), ring])
    G = 1 + slots.size
    pairs, events, vals, where, amb = _pairs(A, B, keep, z, clear, group)
    rank, amb2 = _event_ranks(events, vals, z, clear, S)
    code, deep_first, close = _containment(P, seg, seg_owner, firsts, f_owner, G, z, clear)
    amb3 = (close & ~deep_first).any(axis=1)
    # which side of each active caster the sun is on (``facing``): its shadow is its mirror
    # image when that changes (its rings run the other way round), which no pair record
    # above tells
    full = _rows(S, np.ascontiguousarray(np.concatenate(
        [np.packbits(ckeep, axis=1), np.packbits(facing, axis=1), code.reshape(S, -1)],
        axis=1)), pairs, np.concatenate([events, rank[:, None]], axis=1))
    # suns of one arrangement (equal ``full``) have one lit region; the signature keeps only
    # what bounds it, read off one sun of each arrangement (:func:`_lit_rows`)
    ok = np.flatnonzero(~(amb | amb2 | amb3))
    first: dict[bytes, int] = {}
    for q in ok.tolist():
        first.setdefault(full[q], q)
    reps = np.asarray(sorted(first.values()), dtype=np.int64)
    lit = _lit_rows(reps, P, seg, seg_owner, G, pairs, events, vals, where, code, deep_first,
                    facing, rs, keep_s, slot_region, A.shape[1], z, clear)
    lit_of = dict(zip(reps.tolist(), lit, strict=True))
    out = [b""] * S
    for q in ok.tolist():
        out[q] = lit_of[first[full[q]]]
    return out, amb | amb2 | amb3


def _lit_rows(reps: np.ndarray, P: np.ndarray, seg: np.ndarray, seg_owner: np.ndarray, G: int,
              pairs: np.ndarray, events: np.ndarray, vals: np.ndarray, where: np.ndarray,
              code: np.ndarray, deep_first: np.ndarray, facing: np.ndarray, rs: ReceiverSide,
              keep_s: np.ndarray, slot_region: np.ndarray, m: int, z: float, clear: float
              ) -> list[bytes]:
    """The signature bytes of suns ``reps``: their arrangement's records less those of events
    deep in a shadow (other than those of the event's two segments) or outside R
    (:func:`_deep`), which are on no lit region's boundary, the events' ranks counted among
    those kept; the containment codes of ring vertices that lie deep so (3). So shadows that
    cross inside one another, or outside R, do not split the signature. Whether a point lies
    inside a region is a property of the arrangement, so one sun of it decides for all."""
    R = reps.size
    if R == 0:  # every sun ambiguous
        return []
    at = np.full(P.shape[0], -1, np.int64)
    at[reps] = np.arange(R)
    sel = at[events[:, 0]] >= 0
    ev, ev_vals, ev_where = events[sel], vals[sel], where[sel]
    par, dist = _in_regions(P[:, seg[:, 0]], P[:, seg[:, 1]], seg_owner, G, ev[:, 0],
                            ev_where, 2.0 * clear)
    seg_region = np.concatenate([np.zeros(rs.r_seg.shape[0], np.int64), np.full(4, -1),
                                 slot_region[rs.c_seg_owner[keep_s]]])
    regions = np.arange(G)[None, :]
    mine = ((seg_region[ev[:, 1]][:, None] == regions)
            | (seg_region[ev[:, 2]][:, None] == regions))
    kept = ~_deep(par, dist, mine, clear)
    ev, ev_vals = ev[kept], ev_vals[kept]
    ev[:, 0] = at[ev[:, 0]]
    rank, _ = _event_ranks(ev, ev_vals, z, clear, R)
    pr = pairs[at[pairs[:, 0]] >= 0].copy()
    pr[:, 0] = at[pr[:, 0]]
    lo, hi = np.minimum(ev[:, 1], ev[:, 2]), np.maximum(ev[:, 1], ev[:, 2])
    pr = pr[np.isin((pr[:, 0] * m + pr[:, 1]) * m + pr[:, 2], (ev[:, 0] * m + lo) * m + hi)]
    cont = np.where(deep_first[reps][:, :, None], 3, code[reps]).astype(np.int8)
    dense = np.ascontiguousarray(np.concatenate([np.packbits(facing[reps], axis=1),
                                                 cont.reshape(R, -1)], axis=1))
    return _rows(R, dense, pr, np.concatenate([ev, rank[:, None]], axis=1))


def _inner(rs: ReceiverSide, keep_s: np.ndarray, slots: np.ndarray, slot_region: np.ndarray,
           facing: np.ndarray) -> np.ndarray:
    """Per sun, the kept caster segments (S, E') inside the union of the active shadows: an
    edge two active casters share whose shadows lie on its two sides there -- run opposite
    ways by casters facing the sun alike, or the same way by casters facing it unalike.
    Leaving them out of the pair records leaves the union, so the lit region, as it is; it
    keeps a solid's inner seams, sweeping over the receiver, from changing the signature."""
    tw = rs.c_seg_twin[keep_s]
    S = facing.shape[0]
    sel = np.flatnonzero(tw >= 0)
    out = np.zeros((S, tw.size), bool)
    if sel.size == 0:
        return out
    own = slot_region[rs.c_seg_owner[keep_s][sel]] - 1
    oth = slot_region[rs.c_seg_owner[tw[sel]]] - 1
    ok = oth >= 0  # the twin's caster active too
    sel, own, oth = sel[ok], own[ok], oth[ok]
    alike = facing[:, own] == facing[:, oth]
    out[:, sel] = np.where(rs.c_seg_twin_way[keep_s][sel][None, :] > 0, alike, ~alike)
    return out


def _rows(S: int, dense: np.ndarray, pairs: np.ndarray, events: np.ndarray) -> list[bytes]:
    """Each sun's signature bytes: its dense part, then its pair and event records. Both
    record lists are made sun by sun in a fixed order (the pairs in index order; the events
    by kind, then pair), so a stable sort by sun leaves each sun's records canonical."""
    def split(rec):
        if rec.shape[0] == 0:
            return rec[:, 1:].astype(np.int16), np.zeros(S + 1, np.int64)
        rec = rec[np.argsort(rec[:, 0], kind="stable")]
        return rec[:, 1:].astype(np.int16), np.searchsorted(rec[:, 0], np.arange(S + 1))

    pb, pc = split(pairs)
    eb, ec = split(events)
    return [dense[s].tobytes() + b"|" + pb[pc[s]:pc[s + 1]].tobytes() + b"|"
            + eb[ec[s]:ec[s + 1]].tobytes() for s in range(S)]


def _grown(box: np.ndarray, diag: float) -> np.ndarray:
    """R's box grown on every side by a margin well above EPS_CLEAR (so that nothing on R's
    boundary lies on the box's)."""
    g = max(1e-3 * float(max(box[2] - box[0], box[3] - box[1])), 100.0 * EPS_CLEAR * diag)
    return np.array([box[0] - g, box[1] - g, box[2] + g, box[3] + g])
