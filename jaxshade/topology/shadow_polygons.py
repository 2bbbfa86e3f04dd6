"""Shadow polygons cast on one receiver by one source (a light or the eye), in its frame.

The same step is the camera's hidden-surface removal: with the eye as the source (SIGHT planes
and a near plane, :func:`.sources.eye_source`) the "shadows" are the regions hidden from it.

For receiver R (unit normal n turned toward the source, origin c = R's centroid) and an
occluder O, only the part of O strictly on the source's side of R's plane can block, and for a
point source only the part nearer R's plane than the source. That part is projected onto R's
plane from the source (:mod:`.project`: centrally from a point, in parallel along a direction).
Two paths:

* fast (almost always): the projection of O's whole plane is a projective (or affine) map that is
  regular below the source, so O's projected rings form a valid polygon; the half-space
  "in front of R" becomes the half-plane bounded by the trace of O's plane on R. Used when every
  projected vertex lies in a moderate box around R, so coordinates and lines stay well-conditioned.
* precise: O is first clipped in its own plane (:mod:`.clip`, exact convex clip) by the
  half-spaces "in front of R", "below the source" (slab at (1 − δ) of the source's height), the
  near plane for the eye, and the source's frustum through R's expanded bounding box, then
  projected. Used for grazing lights, sources very close to an occluder and sources inside the
  environment.

Each shadow brings its candidate lines (:mod:`.shadow_lines`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely

from ..scene.model import row_dots, row_norms
from .candidate_lines import EdgeSpecs, LineSet, PolygonPlane, line_in_box, trace
from .clip import clip_own_plane, clip_rects, frustum, halfplane_poly
from .polygon_data import PolyData, cross
from .project import (
    SLAB_DELTA,
    Projection,
    ReceiverFrame,
    central_projection,
    dots_with,
    project_candidates,
    project_geometry,
    receiver_frame,
    receiver_frames,
)
from .ragged import ragged_index
from .shadow_lines import cut_line, edge_shadow_lines, occluder_plane_line, plane_line_points
from .sources import Source


def shadows_on(pd: PolyData, i: int, sgn: int, src: Source, cand: np.ndarray, tol_h: float):
    """Shadow polygons on receiver i from the candidate occluders, and their candidate lines.

    sgn: the side of i's plane the source is on (±1). Returns (list of shapely polygons in i's
    local frame, LineSet).
    """
    lines = LineSet()
    cand = cand[cand != i]
    if cand.size == 0:
        return [], lines
    rf = receiver_frame(pd, i, sgn)
    pr = project_candidates(pd, rf, src, cand, tol_h)
    polys, used = _fast_shadows(pd, rf, pr, np.nonzero(pr.keep & ~pr.precise)[0], lines)
    boxed = []  # candidates whose shadow lines get box-clipped segments (precise path)
    ks = np.nonzero(pr.keep & pr.precise)[0]
    hs_frustum = frustum(src, rf.c, rf.u, rf.v, rf.box) if ks.size else []
    for k in ks:
        geom = _precise_shadow(pd, rf, src, pr, int(k), hs_frustum, lines)
        if geom is not None:
            polys.append(geom)
            boxed.append(k)
    # shadow lines of every edge of every occluder that cast something
    edge_shadow_lines(pd, rf, src, pr, used, True, lines)
    edge_shadow_lines(pd, rf, src, pr, np.asarray(boxed, dtype=np.int64), False, lines)
    return polys, lines


def shadows_on_many(pd: PolyData, rows: list[int], sgns: list[int], src: Source | list[Source],
                    cands: list[np.ndarray], tol_h: float) -> list[tuple[list, LineSet]]:
    """:func:`shadows_on` of receivers ``rows`` (sides ``sgns``, candidates ``cands``), the
    same result for each, bit for bit: the per-vertex and per-pair array work is done once
    for all of them (elementwise, the frames' dot products included), the edge lines' one
    receiver at a time, as :func:`shadows_on` makes them. A receiver with a candidate on the
    precise path goes through :func:`shadows_on`.

    ``src`` is one source for all rows, or one per row: then all directional lights (a row
    may repeat a receiver under another light; each row's numbers are its light's alone).
    """
    srcs = src if isinstance(src, list) else None
    if srcs is not None and any(x.point or x.near_f is not None for x in srcs):
        raise ValueError("shadows_on_many: one source per row works for directional lights")
    out: list[tuple[list, LineSet] | None] = [None] * len(rows)
    # each receiver's candidates less itself, in their order: one mask for all receivers
    size = np.array([len(c) for c in cands], dtype=np.int64)
    occ = (np.concatenate([np.asarray(c, dtype=np.int64) for c in cands]) if size.sum()
           else np.zeros(0, dtype=np.int64))  # fmt: skip
    mine = occ != np.repeat(np.asarray(rows, dtype=np.int64), size)
    occ = occ[mine]
    left = np.bincount(np.repeat(np.arange(len(rows)), size)[mine], minlength=len(rows))
    todo = np.flatnonzero(left).tolist()
    for q in np.flatnonzero(left == 0).tolist():
        out[q] = ([], LineSet())
    if not todo:
        return out
    rfs = receiver_frames(pd, [rows[q] for q in todo], [sgns[q] for q in todo])
    n_pair = left[todo]
    # each frame's source: the one source, or the row's (its direction, per frame)
    fsrc = [src] * len(todo) if srcs is None else [srcs[q] for q in todo]
    dirs = None if srcs is None else np.array([x.p for x in fsrc])
    bp = _block_projection(pd, rfs, occ, n_pair, fsrc[0], tol_h, dirs)
    counts, offs, h, xy = bp.counts, bp.offs, bp.h, bp.xy
    keep, precise, straddle = bp.keep, bp.precise, bp.straddle
    pair_recv = np.repeat(np.arange(len(rfs)), n_pair)
    exact = np.bincount(pair_recv[keep & precise], minlength=len(rfs)) > 0
    fast = np.flatnonzero(keep & ~precise & ~exact[pair_recv])
    geoms = _polygons_of(pd, occ[fast], xy, offs[fast], counts[fast])
    lines = [LineSet() for _ in rfs]
    # straddlers (rare): the half-plane in front of R and the occluder plane's trace, per
    # receiver exactly as _fast_shadows does
    srow = np.flatnonzero(straddle[fast])
    if srow.size:
        halves = _straddle_many(pd, rfs, pair_recv[fast[srow]], occ[fast[srow]], h, xy,
                                offs, fast[srow], lines)
        geoms[srow] = shapely.intersection(geoms[srow], halves)
    # keep the union local: nothing outside the grown box can reach the receiver
    geoms = clip_rects(geoms, [rf.box for rf in rfs],
                       np.searchsorted(pair_recv[fast], np.arange(len(rfs) + 1)))
    alive = ~shapely.is_empty(geoms) & (shapely.area(geoms) > 0)
    used = fast[alive]
    _edge_lines_many(pd, fsrc, rfs, occ, used, pair_recv[used], xy, offs, lines, dirs)
    kept = geoms[alive]
    k_off = np.searchsorted(pair_recv[used], np.arange(len(rfs) + 1))
    for r, q in enumerate(todo):
        if exact[r]:
            out[q] = shadows_on(pd, rows[q], sgns[q], fsrc[r], cands[q], tol_h)
        else:
            out[q] = (kept[k_off[r] : k_off[r + 1]].tolist(), lines[r])
    return out


@dataclass(frozen=True, eq=False)
class _BlockProjection:
    """:class:`.project.Projection` of every (receiver, candidate) pair of a block: pair k
    owns vertices ``offs[k] : offs[k + 1]`` of ``h`` and ``xy``."""

    counts: np.ndarray
    offs: np.ndarray
    h: np.ndarray
    xy: np.ndarray
    keep: np.ndarray  # can cast something on its receiver
    precise: np.ndarray  # the fast path does not apply
    straddle: np.ndarray


def _block_projection(pd: PolyData, rfs: list[ReceiverFrame], occ: np.ndarray,
                      n_pair: np.ndarray, src: Source, tol_h: float,
                      dirs: np.ndarray | None = None) -> _BlockProjection:
    """project_candidates for the pairs of a block (receiver r's candidates are the next
    ``n_pair[r]`` of ``occ``), the same numbers: elementwise arithmetic for all pairs, the
    dot products with each receiver's frame included (:func:`.project.dots_with`). ``dirs``
    (one per frame): directional lights' travel directions, for frames of several lights
    (``src`` then stands for their kind)."""
    pair_off = np.r_[0, np.cumsum(n_pair)]
    counts = pd.poly_vstart[occ + 1] - pd.poly_vstart[occ]
    vidx, offs = ragged_index(pd.poly_vstart[occ], counts)
    st = offs[:-1]
    v_off = offs[pair_off]  # receiver r's vertices: v_off[r] : v_off[r + 1]
    nv = np.diff(v_off)
    c, n = np.array([rf.c for rf in rfs]), np.array([rf.n for rf in rfs])
    P = pd.vert[vidx] - np.repeat(c, nv, axis=0)
    h = row_dots(P, np.repeat(n, nv, axis=0))
    noise = 16.0 * np.finfo(np.float64).eps * np.sqrt(np.einsum("ij,ij->i", P, P))
    h = np.where(np.abs(h) <= noise, 0.0, h)  # as project.height
    if src.point:
        Lp = src.p - c
        hL = row_dots(Lp, n)  # each dot3(Lp, n)
        X, bad = central_projection(P, h, np.repeat(Lp, nv, axis=0), np.repeat(hL, nv))
    elif dirs is None:
        nd_v = np.repeat(row_dots(n, np.broadcast_to(src.p, n.shape)), nv)
        X = P - (h / nd_v)[:, None] * src.p
    else:  # the same products, each frame's direction its own
        nd_v = np.repeat(row_dots(n, dirs), nv)
        X = P - (h / nd_v)[:, None] * np.repeat(dirs, nv, axis=0)
    if not src.point:
        bad = np.zeros(h.shape, bool)
    xs = row_dots(X, np.repeat(np.array([rf.u for rf in rfs]), nv, axis=0))
    ys = row_dots(X, np.repeat(np.array([rf.v for rf in rfs]), nv, axis=0))
    if src.near_f is not None:
        bad |= dots_with(pd.vert[vidx] - src.near_p0, src.near_f) < 0
    big = np.repeat(np.array([rf.big for rf in rfs]), nv, axis=0)
    bad |= (xs < big[:, 0]) | (xs > big[:, 2]) | (ys < big[:, 1]) | (ys > big[:, 3])
    box = np.repeat(np.array([rf.box for rf in rfs]), n_pair, axis=0)
    reach = (
        (np.minimum.reduceat(xs, st) <= box[:, 2]) & (np.maximum.reduceat(xs, st) >= box[:, 0])
        & (np.minimum.reduceat(ys, st) <= box[:, 3]) & (np.maximum.reduceat(ys, st) >= box[:, 1])
    )
    precise = np.maximum.reduceat(bad.astype(np.int8), st) > 0
    return _BlockProjection(
        counts=counts, offs=offs, h=h, xy=np.stack([xs, ys], axis=1),
        keep=(np.maximum.reduceat(h, st) > tol_h) & (precise | reach), precise=precise,
        straddle=np.minimum.reduceat(h, st) < -tol_h,
    )


def _polygons_of(pd: PolyData, js: np.ndarray, xy: np.ndarray, offs: np.ndarray,
                 counts: np.ndarray) -> np.ndarray:
    """Polygons js's projected rings (points ``xy[offs[k] : offs[k] + counts[k]]``) as
    shapely polygons (object array), as _fast_polygons makes them."""
    geoms = np.empty(js.size, dtype=object)
    simple = pd.poly_nrings[js] == 1
    if np.any(simple):
        sel, _ = ragged_index(offs[simple], counts[simple])
        rings = shapely.linearrings(xy[sel], indices=np.repeat(np.arange(int(simple.sum())),
                                                               counts[simple]))
        geoms[simple] = shapely.polygons(rings)
    for m in np.flatnonzero(~simple).tolist():
        rr, pos = [], offs[m]
        for ring in pd.rings[int(js[m])]:
            rr.append(xy[pos : pos + ring.shape[0]])
            pos += ring.shape[0]
        geoms[m] = shapely.Polygon(rr[0], rr[1:])
    return geoms


def _straddle_many(pd: PolyData, rfs: list[ReceiverFrame], recv: np.ndarray, js: np.ndarray,
                   h: np.ndarray, xy: np.ndarray, offs: np.ndarray, ks: np.ndarray,
                   lines: list[LineSet]) -> np.ndarray:
    """The fast path's straddlers (polygons js cutting the planes of receivers ``recv``,
    pairs ks): the half-planes in front of R (object array of polygons), and their plane
    traces added to each receiver's lines — as :func:`_fast_shadows` makes them, bit for
    bit: :func:`.candidate_lines.trace` (``dot3``, ``norm3``), :func:`.clip.halfplane_poly`
    and :func:`.candidate_lines.line_in_box` in elementwise arithmetic, in the same order."""
    c = np.array([rf.c for rf in rfs])[recv]
    u, v = np.array([rf.u for rf in rfs])[recv], np.array([rf.v for rf in rfs])[recv]
    w = pd.n[js]
    rhs = np.einsum("ij,ij->i", w, pd.c[js] - c)
    a0, b0 = row_dots(w, u), row_dots(w, v)  # each row's dot3, as trace makes them
    nrm = np.hypot(a0, b0)
    okc = ~(nrm <= 1e-12 * row_norms(w))
    nrm = np.where(okc, nrm, 1.0)
    a, b, r = a0 / nrm, b0 / nrm, rhs / nrm
    # the highest vertex (first of the maxima, as argmax) of each straddler says which side
    # is in front
    top = _first_max(h, offs[ks], offs[ks + 1] - offs[ks])
    sg = np.where(a * xy[top, 0] + b * xy[top, 1] - r > 0, 1.0, -1.0)
    big = np.array([rf.big for rf in rfs])[recv]
    halves = _halfplanes_in_boxes(-sg * a, -sg * b, -sg * r, big)
    halves[~okc] = shapely.Polygon()
    box = np.array([rf.box for rf in rfs])[recv]
    segs = _lines_in_boxes(a, b, r, box)
    # each receiver's traces, its pairs in order, receivers in increasing order: gathered
    # once, then a slice per receiver (w a fresh array, as a gather gives it: BLAS reads it)
    ok = np.flatnonzero(okc)
    if ok.size == 0:
        return halves
    ok = ok[np.argsort(recv[ok], kind="stable")]
    rk, W, RHS, SEG = recv[ok], w[ok], rhs[ok], segs[ok]
    specs = [PolygonPlane(j) for j in js[ok].tolist()]
    ends = np.flatnonzero(np.r_[True, rk[1:] != rk[:-1], True]).tolist()
    for s0, s1, q in zip(ends[:-1], ends[1:], rk[ends[:-1]].tolist(), strict=True):
        lines[q].add(W[s0:s1].copy(), RHS[s0:s1], SEG[s0:s1], specs[s0:s1], rfs[q].u,
                     rfs[q].v)
    return halves


def _first_max(h: np.ndarray, starts: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """Per range ``starts[k] : starts[k] + counts[k]`` (none empty) of ``h``, the index of
    its first maximum (``starts[k] + np.argmax(...)``; h has no NaN)."""
    idx, offs = ragged_index(starts, counts)
    hv = h[idx]
    top = np.repeat(np.maximum.reduceat(hv, offs[:-1]), counts)
    hit = np.flatnonzero(hv == top)
    rng = np.repeat(np.arange(counts.size), counts)[hit]
    return idx[hit[np.r_[True, rng[1:] != rng[:-1]]]]


def _halfplanes_in_boxes(a, b, c, box) -> np.ndarray:
    """:func:`.clip.halfplane_poly` of each row: the part of box k where
    a x + b y <= c (Sutherland–Hodgman on the rectangle), as an object array of polygons."""
    x0, y0, x1, y1 = box.T
    px = np.stack([x0, x1, x1, x0], axis=1)  # corners, counter-clockwise from (x0, y0)
    py = np.stack([y0, y0, y1, y1], axis=1)
    f = a[:, None] * px + b[:, None] * py - c[:, None]
    qx, qy, fq = np.roll(px, -1, axis=1), np.roll(py, -1, axis=1), np.roll(f, -1, axis=1)
    inside = f <= 0
    cut = ((f < 0) & (0 < fq)) | ((fq < 0) & (0 < f))
    t = f / np.where(cut, f - fq, 1.0)
    ix, iy = px + t * (qx - px), py + t * (qy - py)
    # candidates in order: corner k, then the crossing of edge k -> k + 1
    cx = np.stack([px, ix], axis=2).reshape(-1, 8)
    cy = np.stack([py, iy], axis=2).reshape(-1, 8)
    keep = np.stack([inside, cut], axis=2).reshape(-1, 8)
    n = keep.sum(axis=1)
    out = np.empty(a.size, dtype=object)
    good = n >= 3
    out[~good] = shapely.Polygon()
    if np.any(good):
        sel = keep & good[:, None]
        rings = shapely.linearrings(cx[sel], cy[sel],
                                    indices=np.repeat(np.arange(int(good.sum())), n[good]))
        out[good] = shapely.polygons(rings)
    return out


def _lines_in_boxes(a, b, c, box) -> np.ndarray:
    """:func:`.candidate_lines.line_in_box` of each row: the segment (k, 2, 2) of line
    a s + b t = c inside box k, degenerate at the foot of the origin where it misses."""
    px, py = a * c, b * c
    dx, dy = -b, a
    t0 = np.full(a.shape, -np.inf)
    t1 = np.full(a.shape, np.inf)
    miss = np.zeros(a.shape, bool)
    for pk, dk, lo, hi in ((px, dx, box[:, 0], box[:, 2]), (py, dy, box[:, 1], box[:, 3])):
        flat = np.abs(dk) < 1e-300
        miss |= flat & ((pk < lo) | (pk > hi))
        dd = np.where(flat, 1.0, dk)
        ta, tb = (lo - pk) / dd, (hi - pk) / dd
        t0 = np.where(flat, t0, np.maximum(t0, np.minimum(ta, tb)))
        t1 = np.where(flat, t1, np.minimum(t1, np.maximum(ta, tb)))
    miss |= t0 > t1
    t0, t1 = np.where(miss, 0.0, t0), np.where(miss, 0.0, t1)
    p = np.stack([px, py], axis=1)
    d = np.stack([dx, dy], axis=1)
    return np.stack([p + t0[:, None] * d, p + t1[:, None] * d], axis=1)


def _edge_lines_many(pd: PolyData, srcs: list[Source], rfs: list[ReceiverFrame],
                     occ: np.ndarray, used: np.ndarray, recv: np.ndarray, xy: np.ndarray,
                     offs: np.ndarray, lines: list[LineSet],
                     dirs: np.ndarray | None = None) -> None:
    """edge_shadow_lines (fast path: the projected edges as segments) of the pairs ``used``
    (receivers ``recv``), added to each receiver's lines; ``srcs`` per frame, ``dirs`` as
    :func:`_block_projection` takes them."""
    src = srcs[0]
    if used.size == 0:
        return
    js = occ[used]
    e0 = pd.poly_estart[js]
    ne = pd.poly_estart[js + 1] - e0
    eidx, _ = ragged_index(e0, ne)
    ea, eb = pd.edge_a[eidx], pd.edge_b[eidx]
    c_e = np.repeat(np.array([rf.c for rf in rfs])[recv], ne, axis=0)
    A, B = pd.vert[ea] - c_e, pd.vert[eb] - c_e
    if src.point:
        Lp = np.repeat(src.p - np.array([rf.c for rf in rfs])[recv], ne, axis=0)
        w = cross(A - Lp, B - Lp)
    elif dirs is None:
        w = cross(B - A, src.p)
    else:
        w = cross(B - A, np.repeat(dirs[recv], ne, axis=0))
    rhs = np.einsum("ij,ij->i", w, A)
    shift = np.repeat(offs[used] - pd.poly_vstart[js], ne)
    seg = np.stack([xy[ea + shift], xy[eb + shift]], axis=1)
    e_off = np.r_[0, np.cumsum(np.bincount(recv, weights=ne, minlength=len(rfs)))].astype(int)
    for r in np.flatnonzero(np.diff(e_off)).tolist():
        a, b = e_off[r], e_off[r + 1]
        # fresh arrays, as edge_shadow_lines gives them (BLAS rounding may see the layout);
        # each spec made only if its line is read (EdgeSpecs)
        lines[r].add(w[a:b].copy(), rhs[a:b].copy(), seg[a:b],
                     EdgeSpecs(srcs[r].kind, srcs[r].light, eidx[a:b]), rfs[r].u, rfs[r].v)


def _fast_polygons(pd: PolyData, pr: Projection, fast: np.ndarray) -> np.ndarray:
    """The projected rings of candidates ``fast`` as shapely polygons (object array)."""
    geoms = np.empty(fast.size, dtype=object)
    simple = pd.poly_nrings[pr.cand][fast] == 1
    if np.any(simple):
        ks = fast[simple]
        cnt = pr.counts[ks]
        sel, _ = ragged_index(pr.offs[ks], cnt)
        rings = shapely.linearrings(pr.xy[sel], indices=np.repeat(np.arange(ks.size), cnt))
        geoms[simple] = shapely.polygons(rings)
    for m in np.nonzero(~simple)[0]:
        k = fast[m]
        rr, pos = [], pr.offs[k]
        for ring in pd.rings[int(pr.cand[k])]:
            rr.append(pr.xy[pos : pos + ring.shape[0]])
            pos += ring.shape[0]
        geoms[m] = shapely.Polygon(rr[0], rr[1:])
    return geoms


def _fast_shadows(pd: PolyData, rf: ReceiverFrame, pr: Projection, fast: np.ndarray,
                  lines: LineSet) -> tuple[list, np.ndarray]:
    """Fast path: the projected polygons, cut by the half-plane in front of R where they
    straddle R's plane, kept to R's grown box. Returns (polygons, the candidates that cast
    something); adds the straddlers' plane traces to ``lines``."""
    geoms = _fast_polygons(pd, pr, fast)
    srow = np.nonzero(pr.straddle[fast])[0]
    if srow.size:
        js = pr.cand[fast[srow]]
        w = pd.n[js]
        rhs = np.einsum("ij,ij->i", w, pd.c[js] - rf.c)
        halves = np.empty(srow.size, dtype=object)
        segs = np.zeros((srow.size, 2, 2))
        okc = np.ones(srow.size, bool)
        for q, k in enumerate(fast[srow]):
            a, b, r, ok = trace(w[q], rhs[q], rf.u, rf.v)
            if not ok:
                okc[q] = False
                halves[q] = shapely.Polygon()
                continue
            top = pr.offs[k] + int(np.argmax(pr.h[pr.offs[k] : pr.offs[k + 1]]))
            sg = 1.0 if a * pr.xy[top, 0] + b * pr.xy[top, 1] - r > 0 else -1.0
            halves[q] = halfplane_poly(-sg * a, -sg * b, -sg * r, rf.big)
            segs[q] = line_in_box((a, b, r), rf.box)
        geoms[srow] = shapely.intersection(geoms[srow], halves)
        lines.add(w[okc], rhs[okc], segs[okc], [PolygonPlane(int(j)) for j in js[okc]],
                  rf.u, rf.v)
    # keep the union local: nothing outside the grown box can reach the receiver
    geoms = clip_rects(geoms, [rf.box], [0, geoms.size])
    alive = ~shapely.is_empty(geoms) & (shapely.area(geoms) > 0)
    return geoms[alive].tolist(), fast[alive]


def _precise_shadow(pd: PolyData, rf: ReceiverFrame, src: Source, pr: Projection, k: int,
                    hs_frustum: list, lines: LineSet):
    """Precise path for candidate k: clip in its own plane, project; None when nothing is
    left. Adds its plane trace (when it straddles R's plane) and its clip cuts to ``lines``."""
    j = int(pr.cand[k])
    c, n = rf.c, rf.n
    hs = [(-n, c)]
    if src.point:
        hs.append((n, c + (1.0 - SLAB_DELTA) * pr.hL * n))
    if src.near_f is not None:
        hs.append((-src.near_f, src.near_p0))
    hs.extend(hs_frustum)
    got = clip_own_plane(pd, j, hs)
    if got is None:
        return None
    geom = project_geometry(pd, j, got, src, rf)
    if geom.is_empty or geom.area <= 0.0:
        return None
    if pr.straddle[k]:
        occluder_plane_line(pd, j, rf, lines)
    cuts = []
    if src.point and pr.hmax[k] >= (1.0 - SLAB_DELTA) * pr.hL:
        cuts.append((n, c + (1.0 - SLAB_DELTA) * pr.hL * n))
    if src.near_f is not None:
        cuts.append((src.near_f, src.near_p0))
    for w, p0 in cuts:
        q = plane_line_points(pd, j, w, p0, rf.size)
        if q is not None:
            cut_line(src, q[0], q[1], rf, lines)
    return geom
