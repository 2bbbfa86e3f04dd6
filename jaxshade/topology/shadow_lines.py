"""The candidate lines a shadow (or hidden region) contributes to its receiver's labels.

* the SHADOW/SIGHT planes through the source and every edge of an occluder that cast something;
* the FIXED plane of an occluder cut by the receiver's plane (its trace on the receiver);
* for the precise path, the lines where the slab below a point source or the near plane cut
  an occluder (SHADOW/SIGHT through two fixed points on the cut line, :class:`RawPlane`).
"""

from __future__ import annotations

import numpy as np

from .candidate_lines import LineSet, PolygonPlane, RawPlane, SourceEdgePlane, line_in_box, trace
from .polygon_data import PolyData, cross
from .project import Projection, ReceiverFrame
from .ragged import ragged_index
from .sources import Source


def occluder_plane_line(pd: PolyData, j: int, rf: ReceiverFrame, lines: LineSet) -> None:
    """Add the trace of occluder j's own plane on the receiver (segment: inside its box)."""
    wj = pd.n[j]
    rj = wj @ (pd.c[j] - rf.c)
    a, b, r, ok = trace(wj, rj, rf.u, rf.v)
    if ok:
        lines.add(wj, rj, [line_in_box((a, b, r), rf.box)], [PolygonPlane(j)], rf.u, rf.v)


def plane_line_points(pd: PolyData, j: int, w: np.ndarray, p0: np.ndarray, size: float):
    """Two points on the line where polygon j's plane meets the plane w·(x − p0) = 0, ``size``
    apart, or None when the planes are (nearly) parallel."""
    u, v, c = pd.u[j], pd.v[j], pd.c[j]
    a, b, r = w @ u, w @ v, w @ (p0 - c)
    nn = a * a + b * b
    if nn <= 1e-24 * (w @ w):
        return None
    base = c + (r / nn) * (a * u + b * v)
    d = cross(pd.n[j], w)
    d *= size / np.linalg.norm(d)
    return base, base + d


def cut_line(src: Source, q1, q2, rf: ReceiverFrame, lines: LineSet) -> None:
    """Add the shadow of the 3D line q1 -> q2 (a clip plane's cut of an occluder)."""
    if src.point:
        w = cross(q1 - src.p, q2 - src.p)
    else:
        w = cross(q2 - q1, src.p)
    rhs = w @ (q1 - rf.c)
    a, b, r, ok = trace(w, rhs, rf.u, rf.v)
    if ok:
        spec = RawPlane(src.kind, src.light, (0.0, 0.0, 0.0, 0.0), tuple(q1), tuple(q2))
        lines.add(w, rhs, [line_in_box((a, b, r), rf.box)], [spec], rf.u, rf.v)


def edge_shadow_lines(pd: PolyData, rf: ReceiverFrame, src: Source, pr: Projection,
                      ks: np.ndarray, exact_seg: bool, lines: LineSet) -> None:
    """Add the SHADOW/SIGHT lines of every edge of candidates ``ks`` (indices into ``pr``).

    exact_seg: the segment is the projected edge (fast path); else the line inside the
    receiver's box (precise path, where the projected rings were clipped first).
    """
    if ks.size == 0:
        return
    c, u, v = rf.c, rf.u, rf.v
    js = pr.cand[ks]
    e0 = pd.poly_estart[js]
    ne = pd.poly_estart[js + 1] - e0
    eidx, _ = ragged_index(e0, ne)
    ea, eb = pd.edge_a[eidx], pd.edge_b[eidx]
    A, B = pd.vert[ea] - c, pd.vert[eb] - c
    w = cross(A - pr.Lp, B - pr.Lp) if src.point else cross(B - A, src.p)
    rhs = np.einsum("ij,ij->i", w, A)
    specs = [SourceEdgePlane(src.kind, src.light, e) for e in eidx.tolist()]
    if exact_seg:
        shift = np.repeat(pr.offs[ks] - pd.poly_vstart[js], ne)
        seg = np.stack([pr.xy[ea + shift], pr.xy[eb + shift]], axis=1)
    else:
        seg = np.zeros((eidx.size, 2, 2))
        for m in range(eidx.size):
            a, b, r, ok = trace(w[m], rhs[m], u, v)
            if ok:
                seg[m] = line_in_box((a, b, r), rf.box)
    lines.add(w, rhs, seg, specs, u, v)
