"""Broad phase: per receiver, the polygons whose bounds can put them between it and a source."""

from __future__ import annotations

import numpy as np
import shapely

from .polygon_data import PolyData, frame_of
from .sources import Source


def _groups(qi: np.ndarray, ti: np.ndarray, n: int) -> list[np.ndarray]:
    order = np.argsort(qi, kind="stable")
    qi, ti = qi[order], ti[order]
    cuts = np.searchsorted(qi, np.arange(n + 1))
    return [ti[cuts[i] : cuts[i + 1]] for i in range(n)]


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
    lo, hi = pd.lo - pad, pd.hi + pad
    tree = shapely.STRtree(shapely.box(lo[:, 0], lo[:, 1], hi[:, 0], hi[:, 1]))
    qlo, qhi = np.minimum(lo, src.p), np.maximum(hi, src.p)
    qi, ti = tree.query(shapely.box(qlo[:, 0], qlo[:, 1], qhi[:, 0], qhi[:, 1]))
    ok = (lo[ti, 2] <= qhi[qi, 2]) & (hi[ti, 2] >= qlo[qi, 2])
    return _groups(qi[ok], ti[ok], N)


def occluder_candidates(pd: PolyData, src: Source, side: np.ndarray) -> list[np.ndarray]:
    """:func:`candidates` without the polygons the source grazes (``side`` 0, see sides())."""
    return [c[side[c] != 0] for c in candidates(pd, src)]
