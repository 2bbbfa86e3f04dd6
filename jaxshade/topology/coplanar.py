"""Coincident polygons for the camera: the lower global index is the visible one."""

from __future__ import annotations

import numpy as np
import shapely

from ..scene.model import row_dots
from .candidate_lines import LineSet, edge_plane_lines
from .polygon_data import PolyData
from .ragged import ragged_index


def coplanar_below(pd: PolyData, i: int, cand: np.ndarray, tol_h: float):
    """Footprints on receiver i (its frame) of the lower-index polygons in i's plane, and the
    lines of their edges (FIXED edge planes).

    Coincident polygons would both be VISIBLE over their overlap; the renderer assumes VISIBLE
    fragments never overlap, so the lower global index wins there (a deterministic tie-break).
    Coplanar: every vertex within ``tol_h`` of i's plane (either orientation), the same rule
    by which coplanar polygons cast no shadow on each other.
    """
    return coplanar_below_many(pd, [i], [cand], tol_h)[0]


def coplanar_candidates(pd: PolyData, rows: list[int], cands: list[np.ndarray],
                        tol_h: float) -> list[np.ndarray]:
    """Per receiver of ``rows``, the candidates that :func:`coplanar_below` may keep, in
    their order: lower index, (nearly) parallel, every vertex within ``tol_h`` of its plane.

    Conservative, so ``coplanar_below(pd, i, kept, tol_h)`` is ``coplanar_below(pd, i,
    cand, tol_h)``: the batched normal, height and bounding-box tests here round
    differently from coplanar_below's own, so a candidate is dropped only when it fails
    them by a margin far above that rounding (1e-12 in the cosine, 1e-12 × the scene
    diagonal in length); the others are decided there. On a site, most of a receiver's
    parallel candidates are other buildings' walls, metres off its plane, or quads of its
    own subdivided face that do not touch it.
    """
    cl = [np.asarray(c)[np.asarray(c) < i] for c, i in zip(cands, rows, strict=True)]
    n_pair = np.array([c.size for c in cl], dtype=np.int64)
    if n_pair.sum() == 0:
        return cl
    recv = np.repeat(np.asarray(rows, dtype=np.int64), n_pair)
    occ = np.concatenate(cl)
    cos = np.abs(np.einsum("ij,ij->i", pd.n[occ], pd.n[recv]))
    near = cos > 1.0 - 1e-9 - 1e-12
    nv = pd.poly_vstart[occ + 1] - pd.poly_vstart[occ]
    sel = np.flatnonzero(near)
    if sel.size:
        vidx, offs = ragged_index(pd.poly_vstart[occ[sel]], nv[sel])
        owner = np.repeat(recv[sel], nv[sel])
        h = np.abs(np.einsum("ij,ij->i", pd.vert[vidx] - pd.c[owner], pd.n[owner]))
        near[sel] = np.maximum.reduceat(h, offs[:-1]) <= tol_h + 1e-12 * pd.diag
    sel = np.flatnonzero(near)
    if sel.size:
        # and the outer ring's box meets the receiver's (not apart by the margin): the
        # receiver's coplanar neighbours on a subdivided face are mostly not adjacent
        no = np.array([pd.rings[j][0].shape[0] for j in occ[sel].tolist()], dtype=np.int64)
        vidx, offs = ragged_index(pd.poly_vstart[occ[sel]], no)
        owner = np.repeat(recv[sel], no)
        d = pd.vert[vidx] - pd.c[owner]
        xs = np.einsum("ij,ij->i", d, pd.u[owner])
        ys = np.einsum("ij,ij->i", d, pd.v[owner])
        st = offs[:-1]
        b = pd.own_box[recv[sel]]
        m = 1e-12 * pd.diag
        apart = ((np.minimum.reduceat(xs, st) >= b[:, 2] + m)
                 | (np.maximum.reduceat(xs, st) <= b[:, 0] - m)
                 | (np.minimum.reduceat(ys, st) >= b[:, 3] + m)
                 | (np.maximum.reduceat(ys, st) <= b[:, 1] - m))
        near[sel] = ~apart
    off = np.r_[0, np.cumsum(n_pair)]
    return [occ[a:b][near[a:b]] for a, b in zip(off[:-1], off[1:], strict=True)]


def coplanar_below_many(pd: PolyData, rows: list[int], cands: list[np.ndarray],
                        tol_h: float) -> list[tuple[list, LineSet]]:
    """:func:`coplanar_below` of each receiver of ``rows`` with its candidates, every
    (receiver, candidate) pair's tests made at once: the dot products with the receiver's
    frame are elementwise (``row_dots``: a pair's numbers do not depend on the pairs beside
    it), the footprints' GEOS tests (validity, overlap of positive area) one call for all."""
    out: list[tuple[list, LineSet]] = [([], LineSet()) for _ in rows]
    cl = [np.asarray(c)[np.asarray(c) < i] for c, i in zip(cands, rows, strict=True)]
    n_pair = np.array([c.size for c in cl], dtype=np.int64)
    if n_pair.sum() == 0:
        return out
    q_of = np.repeat(np.arange(len(rows)), n_pair)
    recv = np.asarray(rows, dtype=np.int64)[q_of]
    occ = np.concatenate(cl)
    sel = np.flatnonzero(np.abs(row_dots(pd.n[occ], pd.n[recv])) > 1.0 - 1e-9)  # parallel
    if sel.size == 0:
        return out
    js, rs = occ[sel], recv[sel]
    nv = pd.poly_vstart[js + 1] - pd.poly_vstart[js]
    vidx, offs = ragged_index(pd.poly_vstart[js], nv)
    owner = np.repeat(rs, nv)
    P = pd.vert[vidx] - pd.c[owner]
    st = offs[:-1]
    # every vertex within tol_h of the receiver's plane ...
    flat = np.maximum.reduceat(np.abs(row_dots(P, pd.n[owner])), st) <= tol_h
    # ... and the outer ring's box meets the receiver's (touching is not meeting)
    xs, ys = row_dots(P, pd.u[owner]), row_dots(P, pd.v[owner])
    n_out = np.array([pd.rings[j][0].shape[0] for j in js.tolist()], dtype=np.int64)
    outer = np.arange(vidx.size) - np.repeat(st, nv) < np.repeat(n_out, nv)
    b = pd.own_box[rs]
    apart = ((np.minimum.reduceat(np.where(outer, xs, np.inf), st) >= b[:, 2])
             | (np.maximum.reduceat(np.where(outer, xs, -np.inf), st) <= b[:, 0])
             | (np.minimum.reduceat(np.where(outer, ys, np.inf), st) >= b[:, 3])
             | (np.maximum.reduceat(np.where(outer, ys, -np.inf), st) <= b[:, 1]))
    pairs, fps = [], []  # (row, candidate) whose footprint is left to GEOS
    xy = np.stack([xs, ys], axis=1)
    for k in np.flatnonzero(flat & ~apart).tolist():
        j, pos = int(js[k]), int(st[k])
        rings = []
        for r in pd.rings[j]:
            rings.append(xy[pos : pos + r.shape[0]])
            pos += r.shape[0]
        pairs.append((int(q_of[sel[k]]), j))
        fps.append(shapely.Polygon(rings[0], rings[1:]))
    if not pairs:
        return out
    fp = np.array(fps, dtype=object)
    bad = ~shapely.is_valid(fp)
    if np.any(bad):
        fp[bad] = shapely.make_valid(fp[bad])
    R = np.array([pd.own2d[rows[q]] for q, _ in pairs], dtype=object)
    hit = shapely.intersects(fp, R)
    keep = np.zeros(len(pairs), bool)
    keep[hit] = shapely.area(shapely.intersection(fp[hit], R[hit])) > 0.0
    for k in np.flatnonzero(keep).tolist():
        q, j = pairs[k]
        out[q][0].append(fp[k])
        edge_plane_lines(pd, j, rows[q], out[q][1])
    return out
