"""Coincident polygons for the camera: the lower global index is the visible one."""

from __future__ import annotations

import numpy as np
import shapely

from .candidate_lines import LineSet, edge_plane_lines
from .polygon_data import PolyData


def coplanar_below(pd: PolyData, i: int, cand: np.ndarray, tol_h: float):
    """Footprints on receiver i (its frame) of the lower-index polygons in i's plane, and the
    lines of their edges (FIXED edge planes).

    Coincident polygons would both be VISIBLE over their overlap; the renderer assumes VISIBLE
    fragments never overlap, so the lower global index wins there (a deterministic tie-break).
    Coplanar: every vertex within ``tol_h`` of i's plane (either orientation), the same rule
    by which coplanar polygons cast no shadow on each other.
    """
    lines = LineSet()
    cand = cand[cand < i]
    cand = cand[np.abs(pd.n[cand] @ pd.n[i]) > 1.0 - 1e-9]
    if cand.size == 0:
        return [], lines
    c, u, v, n = pd.c[i], pd.u[i], pd.v[i], pd.n[i]
    R = pd.own2d[i]
    x0, y0, x1, y1 = R.bounds
    polys = []
    for j in cand.tolist():
        P = pd.vert[pd.poly_vstart[j] : pd.poly_vstart[j + 1]] - c
        if np.max(np.abs(P @ n)) > tol_h:
            continue
        outer = P[: pd.rings[j][0].shape[0]]  # the outer ring's vertices come first
        xs, ys = outer @ u, outer @ v
        if xs.min() >= x1 or xs.max() <= x0 or ys.min() >= y1 or ys.max() <= y0:
            continue  # bounding boxes meet in a line at most: no overlap of positive area
        rings = [np.stack([(r - c) @ u, (r - c) @ v], axis=1) for r in pd.rings[j]]
        fp = shapely.Polygon(rings[0], rings[1:])
        if not fp.is_valid:
            fp = shapely.make_valid(fp)
        if not fp.intersects(R) or shapely.intersection(fp, R).area <= 0.0:
            continue
        polys.append(fp)
        edge_plane_lines(pd, j, i, lines)
    return polys, lines
