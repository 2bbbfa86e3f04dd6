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

import numpy as np
import shapely

from .candidate_lines import LineSet, PolygonPlane, line_in_box, trace
from .clip import clip_own_plane, clip_rect, frustum, halfplane_poly
from .polygon_data import PolyData
from .project import (
    SLAB_DELTA,
    Projection,
    ReceiverFrame,
    project_candidates,
    project_geometry,
    receiver_frame,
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
    geoms = clip_rect(geoms, rf.box)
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
