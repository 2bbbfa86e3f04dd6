"""Topology events at the evaluation point: where the lit areas' derivatives may be one-sided.

The clipper's topology is a smooth function of the parameters between *events*, where the
discrete structure changes; there the lit areas are continuous (or, for a grazed face, jump)
but their derivative may differ on the two sides. This module finds the events a scene sits on,
within the clipper's own tolerances, in numpy (no JAX), from the scene's geometry alone:

==========================  ===================================================  =======
kind                        what touches what                                    kink
==========================  ===================================================  =======
``contact``                 a vertex or edge of one object's polygon lies in     yes
                            another object's polygon (on its plane, inside it
                            or on its boundary): a box resting on a floor, a
                            face flush with a wall, an overhang's edge on it
``grazing``                 a light lies in a polygon's plane (the clipper's     jump
                            grazing rule: |cos| ≤ ``sources.GRAZING``)
``coincident-shadow``       an edge lies in the shadow plane of another edge     yes
                            (their shadows run along one line: a fin's shadow
                            along a window's edge)
``shadow-through-vertex``   a vertex lies behind an edge on its shadow plane     no
                            (a shadow edge through a receiver's corner)
``vertex-on-shadow-plane``  a vertex lies between the light and an edge, on      no
                            its shadow plane (its shadow on the edge's)
``shadows-cross-on-edge``   the shadows of two edges cross exactly on another    no
                            polygon's edge (the light's ray through a point of
                            that edge passes through both edges)
==========================  ===================================================  =======

"kink" says whether the first derivatives of lit areas may differ on the two sides: a
line sweeping past a point (the last three kinds) changes an area by a triangle, O(δ²), so
first derivatives agree there (second ones do not); a contact or two coincident shadow lines
change it by O(δ). Every event is reported all the same; the derivatives on each side
(``jaxshade.rendering.lit_area``) say whether they differ.

Contact events count only when one of the two objects moves (``moving``); light events for
every light (``lights=True``) and, with ``lights=False``, only those involving a moving
object. The tolerance is the clipper's: 1e-9 × the scene diagonal (the distance under which a
vertex is on a plane). Broad phases are bounding boxes in an STRtree, so detection costs a
small fraction of a clipper run.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import shapely

from ..scene.model import AreaLight, Scene
from .polygon_data import PolyData, cross, poly_data
from .sources import Source, light_sources, sides

if TYPE_CHECKING:  # annotations only: strings, never evaluated (__future__)
    from collections.abc import Iterable

    from jaxtyping import Float, Int

TOL = 1e-9  # × scene diagonal: the clipper's on-plane distance (shadow_polygons, step 3)
# relative: two one-sided derivatives closer than this are one (they come from nudged
# topologies whose vertices are conditioned like the nudge: round-off ~1e-10 relative)
SIDE_TOL = 1e-7
KINKS = {"contact": True, "grazing": True, "coincident-shadow": True,
         "shadow-through-vertex": False, "vertex-on-shadow-plane": False,
         "shadows-cross-on-edge": False}  # fmt: skip

class TopologyEventWarning(UserWarning):
    """Issued once when a ``LitAreas`` or ``Renderer`` is built at parameters on an event
    whose derivatives may be one-sided: plain ``jax.grad`` there returns one side."""


_VERBS = {"contact": "touches", "coincident-shadow": "has an edge in a shadow plane of",
          "shadow-through-vertex": "has a vertex on a shadow edge of",
          "vertex-on-shadow-plane": "has a vertex on a shadow plane of",
          "shadows-cross-on-edge": "has an edge through a crossing of shadow edges of"}  # fmt: skip


@dataclass(frozen=True)
class TopologyEvent:
    """One event the scene sits on.

    ``kind``: a key of :data:`KINKS`; ``objects``: the names of the objects involved (the
    one that touches, then the one touched; one name for ``grazing``); ``polygons``: their
    global polygon indices (``Scene.flat_polygons`` order), sorted; ``light``: the light
    index, −1 for ``contact``; ``kink``: whether first derivatives may differ on the two sides
    (``grazing``: the grazed polygon's own lit area jumps).
    """

    kind: str
    objects: tuple[str, ...]
    polygons: tuple[int, ...]
    light: int
    kink: bool

    def describe(self) -> str:
        """One line: ``contact: 'box' touches 'floor' (polygons 1, 2, 0)``."""
        polys = ", ".join(map(str, self.polygons))
        lt = f" for light {self.light}" if self.light >= 0 else ""
        if self.kind == "grazing":
            return (f"grazing: light {self.light} lies in the plane of '{self.objects[0]}' "
                    f"(polygons {polys})")
        what = _VERBS[self.kind]
        return (f"{self.kind}: '{self.objects[0]}' {what} '{self.objects[-1]}'{lt} "
                f"(polygons {polys})")

    def as_dict(self) -> dict:
        """The JSON form (``docs/formats.md``, the areas object's ``events``)."""
        return {"kind": self.kind, "objects": list(self.objects), "polygons": list(self.polygons),
                "light": self.light, "kink": self.kink, "description": self.describe()}  # fmt: skip


@dataclass(frozen=True)
class OneSidedDerivative:
    """A derivative an event makes one-sided: ∂(lit area of ``polygon`` for ``light``)/∂
    (parameter ``wrt``, component ``axis``), from below (``left``) and from above (``right``),
    scene units² per parameter unit.

    ``wrt``: ``"light"`` (light ``light``'s position, or its direction vector as written) or
    ``"object"`` (the object's translation, ``axis`` ``tx``/``ty``/``tz``, or rotation vector,
    ``rx``/``ry``/``rz``, radians); ``plain``: what plain ``jax.grad`` / ``jacfwd`` returns
    there (the clipper's own topology at the point: one side, or neither); ``jump``: the lit
    area itself differs on the two sides (a grazed face); ``events``: indices into the
    result's ``events``.
    """

    polygon: int
    light: int
    wrt: str
    axis: str
    left: float
    right: float
    plain: float
    jump: bool
    events: tuple[int, ...]

    @property
    def plain_side(self) -> str:
        """Which side plain ``jax.grad`` returns: ``"left"``, ``"right"`` or ``"neither"``."""
        tol = SIDE_TOL * max(1.0, abs(self.left), abs(self.right))
        if abs(self.plain - self.left) <= tol:
            return "left"
        return "right" if abs(self.plain - self.right) <= tol else "neither"

    def as_dict(self) -> dict:
        """The JSON form (``docs/formats.md``, a row's ``one_sided``)."""
        return {"light": self.light, "wrt": self.wrt, "axis": self.axis, "left": self.left,
                "right": self.right, "plain": self.plain, "plain_side": self.plain_side,
                "jump": self.jump, "events": list(self.events)}  # fmt: skip


def detect_events(
    scene: Scene, *, moving: Iterable[int | str] | None = None, lights: bool = True
) -> tuple[TopologyEvent, ...]:
    """The topology events ``scene`` (at the evaluation point: objects already moved) sits on.

    ``moving``: the objects (indices or names) whose motion is differentiated (None: all;
    empty: none, so no contact events; ``ValueError`` naming an unknown one); ``lights``:
    whether light parameters are (every light's events count; else only those involving a
    moving object). Area lights make no events here (their lit areas have no derivatives).
    Returns events sorted by (kind, light, polygons).
    """
    pd = poly_data(scene)
    names = [o.name for o in scene.objects]
    mov = np.zeros(len(names), bool)
    for m in range(len(names)) if moving is None else moving:
        i = names.index(m) if isinstance(m, str) and m in names else m
        if not isinstance(i, (int, np.integer)) or not 0 <= i < len(names):
            raise ValueError(f"detect_events(moving=...): no object {m!r} in the scene "
                             f"(objects: {', '.join(names)})")  # fmt: skip
        mov[i] = True
    tol = TOL * pd.diag
    found: dict[tuple, set[int]] = {}
    if mov.any():
        _contacts(pd, mov, tol, found)
    for src in light_sources(scene):
        if not src.area and not isinstance(scene.lights[src.light], AreaLight):
            _light_events(pd, src, mov, lights, tol, found)
    out = [TopologyEvent(kind, tuple(names[a] for a in objs), tuple(sorted(polys)), light,
                         KINKS[kind]) for (kind, light, objs), polys in found.items()]  # fmt: skip
    return tuple(sorted(out, key=lambda e: (e.kind, e.light, e.polygons)))


def _add(found: dict, kind: str, light: int, pd: PolyData, p: np.ndarray, q: np.ndarray) -> None:
    """Record events between polygons p[i] (the touching one) and q[i], grouped per
    (kind, light, object pair)."""
    obj = pd.poly_obj
    for a, b in zip(p.tolist(), q.tolist(), strict=True):
        objs = (int(obj[a]),) if kind == "grazing" else (int(obj[a]), int(obj[b]))
        found.setdefault((kind, light, objs), set()).update((a, b))


def _box_pairs(lo_a, hi_a, lo_b, hi_b, pad: float) -> tuple[np.ndarray, np.ndarray]:
    """(i, j) with 3D boxes a_i and b_j (each (n, 3) lo, hi) overlapping within ``pad``:
    an STRtree on x, y, then a z test."""
    if not len(lo_a) or not len(lo_b):
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    tree = shapely.STRtree(shapely.box(lo_b[:, 0] - pad, lo_b[:, 1] - pad, hi_b[:, 0] + pad,
                                       hi_b[:, 1] + pad))  # fmt: skip
    i, j = tree.query(shapely.box(lo_a[:, 0], lo_a[:, 1], hi_a[:, 0], hi_a[:, 1]))
    ok = (lo_a[i, 2] <= hi_b[j, 2] + pad) & (hi_a[i, 2] >= lo_b[j, 2] - pad)
    return i[ok], j[ok]


def _contacts(pd: PolyData, mov: np.ndarray, tol: float, found: dict) -> None:
    """``contact`` events: polygon P's vertices or edges on polygon R's plane and within tol
    of R itself, P and R of different objects, one of them moving."""
    obj = pd.poly_obj
    p, r = _box_pairs(pd.lo, pd.hi, pd.lo, pd.hi, tol)
    keep = (obj[p] != obj[r]) & (mov[obj[p]] | mov[obj[r]])
    p, r = p[keep], r[keep]
    if not p.size:
        return
    counts = np.diff(pd.poly_vstart)[p]
    pair = np.repeat(np.arange(p.size), counts)
    start = np.repeat(pd.poly_vstart[p], counts)
    vidx = start + np.arange(pair.size) - np.repeat(np.cumsum(counts) - counts, counts)
    rr = r[pair]
    on = np.abs(_dots(pd.n[rr], pd.vert[vidx]) - pd.o[rr]) <= tol
    nxt = np.arange(pair.size) + pd.edge_b[vidx] - vidx  # each ring edge's end, same block
    both = on & on[nxt]
    xy = _in_frame(pd, rr, pd.vert[vidx])
    geoms = np.concatenate([shapely.points(xy[on]),
                            shapely.linestrings(np.stack([xy[both], xy[nxt[both]]], axis=1))])
    which = np.concatenate([pair[on], pair[both]])
    target = np.asarray(pd.own2d, dtype=object)[r[which]]
    touch = np.unique(which[shapely.dwithin(geoms, target, tol)])
    _add(found, "contact", -1, pd, p[touch], r[touch])


def _in_frame(pd: PolyData, poly: np.ndarray, x: Float[np.ndarray, "n 3"]) -> np.ndarray:
    """Points x (n, 3) in the own 2D frames of polygons ``poly`` (n,) (about their centroids,
    as ``PolyData.own2d``)."""
    loc = x - pd.c[poly]
    return np.stack([_dots(loc, pd.u[poly]), _dots(loc, pd.v[poly])], axis=1)


def _projection(src: Source, pts: Float[np.ndarray, "n 3"]) -> Float[np.ndarray, "n 3"]:
    """Points (n, 3) in a space where every shadow plane of ``src`` is simple: for a
    directional light, coordinates across the light (z = 0; a shadow plane is a line); for a
    point light, unit directions from it (a shadow plane is a great circle)."""
    if src.point:
        w = pts - src.p
        return w / np.maximum(np.linalg.norm(w, axis=1), 1e-300)[:, None]
    axis = np.zeros(3)
    axis[int(np.argmin(np.abs(src.p)))] = 1.0
    e1 = cross(axis, src.p)
    e1 /= np.linalg.norm(e1)
    e2 = cross(src.p, e1)
    return np.stack([pts @ e1, pts @ e2, np.zeros(len(pts))], axis=1)


def _edge_boxes(src: Source, proj: np.ndarray, ea: np.ndarray, eb: np.ndarray):
    """Boxes (lo, hi) of the edges' images (ea → eb, vertex indices) in the projected space
    (point light: the arc's chord box grown by its sagitta, which holds the arc)."""
    a, b = proj[ea], proj[eb]
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    if src.point:
        sag = 1.0 - np.sqrt(np.clip(1.0 - 0.25 * np.sum((a - b) ** 2, axis=1), 0.0, 1.0))
        lo, hi = lo - sag[:, None], hi + sag[:, None]
    return lo, hi


def _candidates(pd: PolyData, src: Source, proj: np.ndarray, tol: float):
    """Candidate (vertex, edge) pairs whose images in the projected space meet within
    tolerance. Directional light: GEOS's exact distance from each vertex's 2D image to each
    edge's, which is its distance from the edge's shadow plane (within the edge's span);
    point light: boxes of the arcs on the unit sphere (the exact tests follow in 3D)."""
    if src.point:
        elo, ehi = _edge_boxes(src, proj, pd.edge_a, pd.edge_b)
        return _box_pairs(proj, proj, elo, ehi, tol / max(pd.diag, 1e-300))  # angles
    segs = shapely.linestrings(np.stack([proj[pd.edge_a, :2], proj[pd.edge_b, :2]], axis=1))
    return shapely.STRtree(segs).query(shapely.points(proj[:, :2]), predicate="dwithin",
                                       distance=tol)  # fmt: skip


def _crossing_pairs(pd: PolyData, src: Source, proj: np.ndarray, tol: float):
    """Candidate (edge f, edge e) pairs, f ≠ e, whose images in the projected space meet:
    GEOS segment intersections (directional light; a crossing that counts lies tol inside
    both edges) or arc boxes (point light)."""
    if src.point:
        lo, hi = _edge_boxes(src, proj, pd.edge_a, pd.edge_b)
        f, e = _box_pairs(lo, hi, lo, hi, tol / max(pd.diag, 1e-300))
    else:
        segs = shapely.linestrings(np.stack([proj[pd.edge_a, :2], proj[pd.edge_b, :2]],
                                            axis=1))  # fmt: skip
        f, e = shapely.STRtree(segs).query(segs, predicate="intersects")
    keep = f != e
    return f[keep], e[keep]


def _plane_terms(pd: PolyData, src: Source, e: Int[np.ndarray, " n"], x: Float[np.ndarray, "n 3"]):
    """For edges e and points x (one each per row): (distance of x from e's shadow plane,
    scene units; s, where the light's ray through x meets e's line, 0 at its start and 1 at
    its end; whether x lies beyond e from the light; whether x lies on the light's side of the
    ray's origin at all, always true for a directional light)."""
    a, b = pd.vert[pd.edge_a[e]], pd.vert[pd.edge_b[e]]
    w = b - a
    dist = _plane_distance(pd, src, e, x)
    if src.point:
        A, X = a - src.p, x - src.p
    else:
        d = np.broadcast_to(src.p, a.shape)
        A, X = np.zeros_like(a), x - a
    if src.point:  # X = t A + (t s) w: the in-plane least squares for (t, t s)
        aa, aw, ww = _dots(A, A), _dots(A, w), _dots(w, w)
        ra, rw = _dots(A, X), _dots(w, X)
        det = aa * ww - aw * aw
        det = np.where(det == 0, 1e-300, det)
        t = (ra * ww - rw * aw) / det
        s = (rw * aa - ra * aw) / det / np.where(t == 0, 1e-300, t)
        return dist, s, t > 1.0, t > 0.0
    dd = _dots(w, d)
    perp = w - dd[:, None] * d
    s = _dots(X, perp) / np.maximum(_dots(perp, perp), 1e-300)
    return dist, s, _dots(X - s[:, None] * w, d) > 0.0, np.ones(len(e), bool)


def _shadow_normal(pd: PolyData, src: Source, e: np.ndarray) -> np.ndarray:
    """Normals (n, 3) (not normalised) of the shadow planes of edges e."""
    a, b = pd.vert[pd.edge_a[e]], pd.vert[pd.edge_b[e]]
    return cross(a - src.p, b - a) if src.point else cross(b - a, np.broadcast_to(src.p, a.shape))


def _plane_distance(pd: PolyData, src: Source, e: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Distance (n,) of points x from the shadow planes of edges e (scene units)."""
    n, a = _shadow_normal(pd, src, e), pd.vert[pd.edge_a[e]]
    return np.abs(_dots(n, x - a)) / np.maximum(np.sqrt(_dots(n, n)), 1e-300)


def _dots(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.einsum("ij,ij->i", a, b)


def _line_distance(pd: PolyData, e: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Distance (n,) from points x to the lines of edges e."""
    a, b = pd.vert[pd.edge_a[e]], pd.vert[pd.edge_b[e]]
    w = b - a
    return np.linalg.norm(cross(w, x - a), axis=1) / np.maximum(np.linalg.norm(w, axis=1), 1e-300)


def _span(pd: PolyData, e: np.ndarray, tol: float) -> np.ndarray:
    """tol as a fraction of each edge's length (the slack on its parameter s)."""
    return tol / np.maximum(np.linalg.norm(pd.vert[pd.edge_b[e]] - pd.vert[pd.edge_a[e]], axis=1),
                            1e-300)  # fmt: skip


def _light_events(pd: PolyData, src: Source, mov: np.ndarray, lights: bool, tol: float,
                  found: dict) -> None:  # fmt: skip
    """``grazing``, ``coincident-shadow``, ``shadow-through-vertex``,
    ``vertex-on-shadow-plane`` and ``shadows-cross-on-edge`` events of one (point or
    directional) light."""
    side = sides(pd, src)
    obj, k = pd.poly_obj, src.light
    counts = mov[obj] | lights  # (N,) polygons whose events this light's derivatives see
    gz = np.nonzero((side == 0) & counts)[0]
    _add(found, "grazing", k, pd, gz, gz)
    proj = _projection(src, pd.vert)
    u, e = _candidates(pd, src, proj, tol)
    near = _plane_distance(pd, src, e, pd.vert[u]) <= tol  # cheap: most pairs go here
    u, e = u[near], e[near]
    u, e = _keep(pd, side, counts, pd.vert_poly[u], u, e, (pd.vert[u],))
    dist, s, beyond, ahead = _plane_terms(pd, src, e, pd.vert[u])
    span = _span(pd, e, tol)
    hit = (dist <= tol) & (s >= -span) & (s <= 1 + span) & ahead
    hit &= _line_distance(pd, e, pd.vert[u]) > tol  # not on e's own line (shared corners)
    u, e, beyond = u[hit], e[hit], beyond[hit]
    # an edge at u with its other end on e's plane too: the two shadows run along one line
    # (of two collinear overlapping segments, one holds an end of the other: found here)
    coinc = _on_plane_edge(pd, src, u, e, tol)
    for kind, m in (("coincident-shadow", coinc), ("shadow-through-vertex", ~coinc & beyond),
                    ("vertex-on-shadow-plane", ~coinc & ~beyond)):  # fmt: skip
        _add(found, kind, k, pd, pd.vert_poly[u[m]], pd.edge_poly[e[m]])
    _crossings(pd, src, proj, side, counts, tol, found)


def _through(pd: PolyData, src: Source, e: np.ndarray, x: np.ndarray, tol: float) -> np.ndarray:
    """Whether the light's ray through each point x passes through the interior of edge e
    (within tol of its shadow plane, strictly between its ends, x beyond it and off e's
    line: a receiver's edge shared with a neighbour face is no occluder of itself)."""
    dist, s, beyond, ahead = _plane_terms(pd, src, e, x)
    span = _span(pd, e, tol)
    ok = (dist <= tol) & (s > span) & (s < 1 - span) & beyond & ahead
    return ok & (_line_distance(pd, e, x) > tol)


def _crossings(pd: PolyData, src: Source, proj: np.ndarray, side: np.ndarray,
               counts: np.ndarray, tol: float, found: dict) -> None:  # fmt: skip
    """``shadows-cross-on-edge`` events: a point x strictly inside receiver edge f whose
    light ray passes through the interiors of two edges e1, e2 with distinct shadow planes
    (of polygons other than f's, none grazed): the two shadow edges cross on f. Each edge e
    whose shadow plane cuts f inside gives a point on f; two of them at one point (sorted
    along f) make the event."""
    f, e = _crossing_pairs(pd, src, proj, tol)
    ep = pd.edge_poly
    ok = (ep[f] != ep[e]) & (side[ep[f]] != 0) & (side[ep[e]] != 0)
    f, e = f[ok], e[ok]
    a = pd.vert[pd.edge_a[f]]
    w = pd.vert[pd.edge_b[f]] - a
    n = _shadow_normal(pd, src, e)
    nw = _dots(n, w)
    par = np.abs(nw) <= 1e-12 * np.linalg.norm(n, axis=1) * np.linalg.norm(w, axis=1)
    s = np.where(par, -1.0, _dots(n, pd.vert[pd.edge_a[e]] - a) / np.where(par, 1.0, nw))
    span = _span(pd, f, tol)
    inside = (s > span) & (s < 1 - span)
    inside[inside] &= _through(pd, src, e[inside], a[inside] + s[inside, None] * w[inside], tol)
    f, e, s, span = f[inside], e[inside], s[inside], span[inside]
    order = np.lexsort((s, f))
    f, e, s, span = f[order], e[order], s[order], span[order]
    i = np.nonzero((f[1:] == f[:-1]) & (s[1:] - s[:-1] <= span[1:]))[0]
    e1, e2, f = e[i], e[i + 1], f[i]
    # one shadow plane for both (a shared or collinear edge, a coincident shadow): no crossing
    ends = [_plane_distance(pd, src, e1, pd.vert[end[e2]]) <= tol
            for end in (pd.edge_a, pd.edge_b)]  # fmt: skip
    ok = ~(ends[0] & ends[1]) & (counts[ep[f]] | counts[ep[e1]] | counts[ep[e2]])
    for occ in (e1[ok], e2[ok]):
        _add(found, "shadows-cross-on-edge", src.light, pd, ep[f[ok]], ep[occ])


def _keep(
    pd: PolyData, side: np.ndarray, counts: np.ndarray, pq: np.ndarray, q: np.ndarray,
    e: np.ndarray, qpts: tuple[np.ndarray, ...],
) -> tuple[np.ndarray, np.ndarray]:
    """The candidate pairs (q: a vertex or edge of polygon pq, with points ``qpts``; e: an
    edge) that can make an event: other polygons, one of them counted, e's polygon not grazed,
    and not both in the plane of a grazed polygon of their own object (a grazed face's edges,
    shared with its neighbours, share its plane: that is the ``grazing`` event)."""
    pe = pd.edge_poly[e]
    ok = (pq != pe) & (counts[pq] | counts[pe]) & (side[pe] != 0)
    tol, obj = TOL * pd.diag, pd.poly_obj
    ends = (pd.vert[pd.edge_a[e]], pd.vert[pd.edge_b[e]], *qpts)
    for g in np.nonzero(side == 0)[0].tolist():
        own = (obj[pq] == obj[g]) & (obj[pe] == obj[g])
        ok &= ~(own & np.all([np.abs(x @ pd.n[g] - pd.o[g]) <= tol for x in ends], axis=0))
    return q[ok], e[ok]


def _on_plane_edge(pd: PolyData, src: Source, u: np.ndarray, e: np.ndarray,
                   tol: float) -> np.ndarray:  # fmt: skip
    """Whether an edge at vertex u (u → next, or previous → u) has its other end on e's shadow
    plane too, off e's line: a coincident shadow line, reported edge against edge."""
    if not u.size:
        return np.zeros(0, bool)
    prv = np.empty_like(pd.edge_a)
    prv[pd.edge_b] = pd.edge_a  # the edge that ends at each vertex starts there
    out = np.zeros(u.size, bool)
    for other in (pd.edge_b[u], prv[u]):
        x = pd.vert[other]
        out |= (_plane_terms(pd, src, e, x)[0] <= tol) & (_line_distance(pd, e, x) > tol)
    return out


def events_summary(events: tuple[TopologyEvent, ...], limit: int = 3) -> str:
    """The first ``limit`` events' descriptions joined by '; ' (and how many more)."""
    text = "; ".join(ev.describe() for ev in events[:limit])
    return text + (f"; and {len(events) - limit} more" if len(events) > limit else "")


__all__ = ["KINKS", "TOL", "OneSidedDerivative", "TopologyEvent", "TopologyEventWarning",
           "detect_events", "events_summary"]
