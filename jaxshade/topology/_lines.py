"""Candidate lines in a receiver's plane, each with the 3D plane that cuts the receiver along it.

A line is ``A s + B t = C`` in the receiver's local (u, v) frame with (A, B) unit, plus a 2D
segment (the part of the line where an output edge can legitimately lie) and a *spec* saying how
to build its plane for the planes table (see :mod:`jaxshade.topology.types`):

* ``("edge", r, e)``: FIXED edge plane of receiver r through its ring edge e;
* ``("shadow", kind, light, e)``: SHADOW/SIGHT plane through the source and scene edge e;
* ``("plane", p)``: FIXED, polygon p's own plane (an occluder cut by the receiver's plane);
* ``("raw", kind, light, fixed4, a, b)``: explicit data (clip-plane cuts, the near plane).
"""

from __future__ import annotations

import numpy as np


class LineSet:
    """Append-only columns of candidate lines for one receiver."""

    def __init__(self) -> None:
        self.abc: list[np.ndarray] = []
        self.seg: list[np.ndarray] = []
        self.spec: list[tuple] = []

    def add(self, w: np.ndarray, rhs: np.ndarray, seg: np.ndarray, specs: list[tuple],
            u: np.ndarray, v: np.ndarray) -> None:
        """Add the traces of planes w·x = rhs (x relative to the receiver's origin).

        w: (k, 3) plane normals, rhs: (k,), seg: (k, 2, 2) 2D segments. Planes (nearly)
        parallel to the receiver (no trace) are skipped.
        """
        w = np.atleast_2d(w)
        a = w @ u
        b = w @ v
        nrm = np.hypot(a, b)
        ok = nrm > 1e-12 * np.linalg.norm(w, axis=1)
        if not np.any(ok):
            return
        nrm = np.where(ok, nrm, 1.0)
        abc = np.stack([a / nrm, b / nrm, np.asarray(rhs) / nrm], axis=1)
        self.abc.append(abc[ok])
        self.seg.append(np.asarray(seg)[ok])
        self.spec.extend(s for s, k in zip(specs, ok, strict=True) if k)

    def extend(self, other: LineSet) -> None:
        self.abc.extend(other.abc)
        self.seg.extend(other.seg)
        self.spec.extend(other.spec)

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        if not self.abc:
            return np.zeros((0, 3)), np.zeros((0, 2, 2))
        return np.concatenate(self.abc), np.concatenate(self.seg)


def line_in_box(abc: np.ndarray, box: tuple[float, float, float, float]) -> np.ndarray:
    """The segment of line A s + B t = C inside the box (x0, y0, x1, y1); (2, 2).

    Falls back to a degenerate segment at the foot of the origin when the line misses the box
    (such a line can match no output edge anyway).
    """
    a, b, c = abc
    x0, y0, x1, y1 = box
    p = np.array([a * c, b * c])  # foot of the perpendicular from the origin
    d = np.array([-b, a])
    # parametric clip of p + t d against the box (Liang-Barsky)
    t0, t1 = -np.inf, np.inf
    for pk, dk, lo, hi in ((p[0], d[0], x0, x1), (p[1], d[1], y0, y1)):
        if abs(dk) < 1e-300:
            if pk < lo or pk > hi:
                return np.array([p, p])
            continue
        ta, tb = (lo - pk) / dk, (hi - pk) / dk
        t0, t1 = max(t0, min(ta, tb)), min(t1, max(ta, tb))
    if t0 > t1:
        return np.array([p, p])
    return np.array([p + t0 * d, p + t1 * d])
