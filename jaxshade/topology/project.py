"""Occluders projected from a source onto a receiver's plane, in the receiver's frame.

For receiver R (unit normal n turned toward the source, origin c = R's centroid) a point X is
projected centrally from a point source L (onto R's plane, along L − X) or in parallel along a
directional light's travel direction. :func:`project_candidates` projects every vertex of every
candidate occluder at once (the fast path's inputs, and the tests that send an occluder down
the precise path); :func:`project_geometry` projects a geometry clipped in the occluder's own
plane (the precise path).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import shapely

from ..scene.model import dot3, row_dots
from .clip import grown_box, grown_boxes
from .polygon_data import PolyData
from .ragged import ragged_index
from .sources import Source

if TYPE_CHECKING:  # annotations only: strings, never evaluated (__future__)
    from jaxtyping import Bool, Float, Int

SLAB_DELTA = 1e-9  # keep occluder parts below (1 - δ) of a point source's height over R
# fast path: projected vertices within R's bbox grown by BIG × its diagonal. Float error of a
# projected line there is ~ eps × BIG × size, far below the grid (2^-32 × size).
BIG = 1000.0


@dataclass(frozen=True, eq=False)
class ReceiverFrame:
    """Receiver ``i`` seen from one source: origin c, frame (u, v), normal n toward the
    source, its 2D bounds grown by 0.1 (``box``) and by :data:`BIG` (``big``) diagonals."""

    i: int
    c: Float[np.ndarray, "3"]
    u: Float[np.ndarray, "3"]
    v: Float[np.ndarray, "3"]
    n: Float[np.ndarray, "3"]
    box: tuple[float, float, float, float]
    big: tuple[float, float, float, float]
    size: float  # the diagonal of the receiver's 2D bounds


def receiver_frame(pd: PolyData, i: int, sgn: int) -> ReceiverFrame:
    """Receiver i's frame for a source on side ``sgn`` (±1) of its plane."""
    rb = pd.own_bounds[i]
    return ReceiverFrame(i, pd.c[i], pd.u[i], pd.v[i], sgn * pd.n[i], grown_box(rb, 0.1),
                         grown_box(rb, BIG), float(np.hypot(rb[2] - rb[0], rb[3] - rb[1])))


def receiver_frames(pd: PolyData, rows: list[int], sgns: list[int]) -> list[ReceiverFrame]:
    """``[receiver_frame(pd, i, s) for i, s in zip(rows, sgns)]``, the same numbers (the
    boxes by :func:`.clip.grown_boxes`: the same elementwise arithmetic), made together."""
    if not len(rows):
        return []
    r = np.asarray(rows, dtype=np.int64)
    rb = pd.own_box[r]
    box, big = grown_boxes(rb, 0.1).tolist(), grown_boxes(rb, BIG).tolist()
    size = np.hypot(rb[:, 2] - rb[:, 0], rb[:, 3] - rb[:, 1]).tolist()
    c, u, v = pd.c[r], pd.u[r], pd.v[r]
    n = np.asarray(sgns, dtype=np.float64)[:, None] * pd.n[r]
    return [ReceiverFrame(i, c[k], u[k], v[k], n[k], tuple(box[k]), tuple(big[k]), size[k])
            for k, i in enumerate(r.tolist())]


@dataclass(frozen=True, eq=False)
class Projection:
    """Every vertex of the candidate occluders ``cand`` projected onto the receiver.

    Candidate k owns vertices ``offs[k] : offs[k + 1]`` of ``h`` (heights over R's plane) and
    ``xy`` (projected 2D points). ``Lp`` and ``hL`` are a point source relative to c and its
    height (None for a directional light).
    """

    cand: Int[np.ndarray, " K"]
    counts: Int[np.ndarray, " K"]
    offs: Int[np.ndarray, " K+1"]
    h: Float[np.ndarray, " M"]
    xy: Float[np.ndarray, "M 2"]
    hmax: Float[np.ndarray, " K"]
    front: Bool[np.ndarray, " K"]  # some vertex strictly on the source's side of R
    straddle: Bool[np.ndarray, " K"]  # ... and some strictly behind R's plane
    precise: Bool[np.ndarray, " K"]  # the fast path does not apply (see shadow_polygons)
    reach: Bool[np.ndarray, " K"]  # the projected bbox reaches R's grown box
    Lp: np.ndarray | None
    hL: float | None

    @property
    def keep(self) -> Bool[np.ndarray, " K"]:
        """Candidates that can cast something on R."""
        return self.front & (self.precise | self.reach)


def height(X: np.ndarray, n: np.ndarray) -> np.ndarray:
    """Heights X·n over the receiver's plane, with round-off-level ones set to exactly 0.

    A point where an occluder crosses the receiver's plane (a cut vertex) must project onto
    itself; its computed height is round-off, which a grazing source (projection amplified by
    ~1/cos) would turn into a visible offset from the exact trace line.
    """
    h = dots_with(X, n)
    noise = 16.0 * np.finfo(np.float64).eps * np.sqrt(np.einsum("ij,ij->i", X, X))
    return np.where(np.abs(h) <= noise, 0.0, h)


def dots_with(X: np.ndarray, w: np.ndarray) -> np.ndarray:
    """X_i · w for every row of X (m, 3) and one 3-vector w: elementwise arithmetic
    (:func:`~jaxshade.scene.row_dots`), so that projecting one receiver's points and a whole
    block's (each row with its receiver's frame) give the same numbers (a BLAS product's
    rounding depends on the kernel and on the array's length)."""
    return row_dots(X, np.broadcast_to(w, np.shape(X)))


def project_candidates(pd: PolyData, rf: ReceiverFrame, src: Source, cand: np.ndarray,
                       tol_h: float) -> Projection:
    """Project every vertex of the candidates from the source, and classify the candidates.

    A candidate takes the precise path when a vertex is not safely below a point source (the
    projective map is singular there), projects outside R's BIG box, or (eye) lies behind the
    near plane.
    """
    c, n = rf.c, rf.n
    starts = pd.poly_vstart[cand]
    counts = pd.poly_vstart[cand + 1] - starts
    vidx, offs = ragged_index(starts, counts)
    P = pd.vert[vidx] - c
    h = height(P, n)
    st = offs[:-1]
    hmax = np.maximum.reduceat(h, st)
    hmin = np.minimum.reduceat(h, st)
    Lp = hL = None
    if src.point:
        Lp = src.p - c
        hL = dot3(Lp, n)
        X, bad = central_projection(P, h, Lp, hL)
    else:
        d = src.p
        nd = dot3(n, d)
        X = P - (h / nd)[:, None] * d
        bad = np.zeros(h.shape, bool)
    xs, ys = dots_with(X, rf.u), dots_with(X, rf.v)
    big, box = rf.big, rf.box
    bad |= (xs < big[0]) | (xs > big[2]) | (ys < big[1]) | (ys > big[3])
    if src.near_f is not None:
        bad |= dots_with(pd.vert[vidx] - src.near_p0, src.near_f) < 0
    # exact-ish prefilter: the projected bounding box must reach the receiver's grown box
    reach = (
        (np.minimum.reduceat(xs, st) <= box[2]) & (np.maximum.reduceat(xs, st) >= box[0])
        & (np.minimum.reduceat(ys, st) <= box[3]) & (np.maximum.reduceat(ys, st) >= box[1])
    )
    return Projection(
        cand=cand, counts=counts, offs=offs, h=h, xy=np.stack([xs, ys], axis=1), hmax=hmax,
        front=hmax > tol_h, straddle=hmin < -tol_h,
        precise=np.maximum.reduceat(bad.astype(np.int8), st) > 0, reach=reach, Lp=Lp, hL=hL,
    )


def central_projection(P: np.ndarray, h: np.ndarray, Lp, hL):
    """Points P (m, 3) at heights h over the receiver's plane projected from a point source
    Lp at height hL (relative to the receiver's origin; per point or one for all), and
    which of them are not safely below it (``bad``; projected to Lp there)."""
    den = hL - h
    safe = den > SLAB_DELTA * hL
    t = np.where(safe, hL / np.where(safe, den, 1.0), 0.0)
    return Lp + t[:, None] * (P - Lp), ~safe


def project_points(X: np.ndarray, rf: ReceiverFrame, src: Source) -> np.ndarray:
    """Points X (m, 3), relative to the receiver's origin, projected from the source onto its
    plane, as 2D points (m, 2) in its frame (the caller keeps X below a point source)."""
    n = rf.n
    h = height(X, n)
    if src.point:
        Lp = src.p - rf.c
        hL = dot3(Lp, n)
        Y = Lp + (hL / (hL - h))[:, None] * (X - Lp)
    else:
        Y = X - (h / dot3(n, src.p))[:, None] * src.p
    return np.stack([dots_with(Y, rf.u), dots_with(Y, rf.v)], axis=1)


def project_geometry(pd: PolyData, j: int, geom, src: Source, rf: ReceiverFrame):
    """Map a geometry in polygon j's own frame to 3D and project it from the source onto the
    receiver's frame."""
    cj, uj, vj = pd.c[j], pd.u[j], pd.v[j]

    def proj(xy2):
        return project_points(cj - rf.c + xy2[:, :1] * uj + xy2[:, 1:2] * vj, rf, src)

    return shapely.transform(geom, proj)
