"""What a point sees of an area light: the emitter minus the occluders between, exactly.

For a sample point x (where a pixel's centre ray meets a polygon) and an area light E (a planar
polygon, possibly concave, with holes), the part of E that x sees is E minus the central
projections from x, onto E's plane, of every scene polygon between x and E. It is the lit
part of the receiver E under a point light at x, and it is computed the same way as the
clipper's shadows: each occluder is clipped in 3D to the region that can block (the slab
between E's plane and x's height over it, and the pyramid from x over a box around E), then
projected from x; the union of the projections is subtracted from E on a snap grid, and
every edge of the result is labelled by the line it lies on. The receiver's own tangent
plane (the horizon) is not applied here: it depends on the shading normal, and both renderers clip
by it afterwards (the JAX path analytically, the reference path with shapely).

**Lines.** Every edge of a visible part lies on one line of E's plane, named by a kind and an
index (``edge_kind``, ``edge_index``):

================  ===============================================================================
EMITTER_EDGE j    edge j of the emitter's rings (outer ring first, then the holes; edge j runs
                  from ring vertex j to the next): its own line.
OCCLUDER_EDGE e   ring edge e of the scene's polygons (:class:`~.polygon_data.PolyData`'s edge
                  table, ``edge_a``/``edge_b``): E's plane ∩ the plane through x and the edge.
OCCLUDER_PLANE g  polygon g's plane ∩ E's plane, where polygon g crosses E's plane.
================  ===============================================================================

A vertex is the meeting point of the lines of its two edges (the edge that ends there and the
edge that starts there), so the continuous side (the JAX renderer) recomputes every vertex from
x, the emitter and the occluders by intersecting E's plane with two planes.

**Samples.** ``status`` is EMPTY (nothing of E is seen: x behind a one-sided emitter, in its
plane, or every ray blocked), WHOLE (no occluder between: the visible part is E itself; most
samples, found without any polygon operation) or CLIPPED (the labelled boundary below).
Boundaries are flat over all CLIPPED samples: edge t belongs to sample ``edge_sample[t]``,
starts at ``vertex_2d[t]`` (E's 2D frame: origin ``origin``, axes ``u``, ``v``; snapped) and
is followed by edge ``edge_next[t]`` of the same ring; ``vertex_exact[t]`` is that start
recomputed as the meeting point of its two lines (the exact vertex, not the snapped one;
:meth:`VisibleParts.exact_rings`), ``edge_hole[t]`` whether the ring is a hole. Outer rings run
counter-clockwise seen from E's front (``normal``), holes clockwise. ``shapes[s]`` is sample
s's visible part as the clipper's snapped shapely geometry in that frame (E itself when
WHOLE, empty when EMPTY).
"""

from __future__ import annotations

import dataclasses
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import shapely

from ..errors import TopologyError
from ..scene.model import AreaLight, Scene, newell_normal
from .polygon_data import PolyData, cross, frame_of, poly_data
from .snap import grid_of
from .workers import usable_cores

if TYPE_CHECKING:  # annotations only: strings, never evaluated (__future__)
    from jaxtyping import Bool, Float, Int

EMITTER_EDGE, OCCLUDER_EDGE, OCCLUDER_PLANE = 0, 1, 2
EMPTY, WHOLE, CLIPPED = 0, 1, 2
LINE_KIND_NAMES = {EMITTER_EDGE: "emitter edge", OCCLUDER_EDGE: "occluder edge",
                   OCCLUDER_PLANE: "occluder plane"}  # fmt: skip

SLAB_DELTA = 1e-9  # occluder parts above (1 − δ) of x's height over E are dropped (as .project)
BOX_GROWTH = 0.1  # the pyramid's base: E's 2D box grown by this × its diagonal
MATCH_GRID = 8.0  # an edge lies on a line when both its ends are within this many grid units
MIN_THREAD_SAMPLES = 4000  # fewer samples than this per thread: not worth a thread
VERTEX_GRID = 64.0  # a vertex recomputed from its lines lies within this many grid units
IN_PLANE = 1e-9  # x within this × the scene's size of E's plane sees nothing of it


@dataclass(frozen=True, eq=False)
class EmitterFrame:
    """An area light's plane and its 2D frame: origin ``c``, axes ``u``, ``v`` (u × v = ``n``,
    the front normal), the rings in 2D, its edges' 2D segments and lines, and the snap grid."""

    c: Float[np.ndarray, "3"]
    n: Float[np.ndarray, "3"]
    u: Float[np.ndarray, "3"]
    v: Float[np.ndarray, "3"]
    two_sided: bool
    rings3: tuple[Float[np.ndarray, "k 3"], ...]
    edges2: Float[np.ndarray, "J 2 2"]  # edge j: its start and end in 2D
    lines: Float[np.ndarray, "J 3"]  # edge j's line a x + b y = c, (a, b) a unit vector
    shape: shapely.Geometry  # the emitter in 2D, on the grid
    hull3: Float[np.ndarray, "H 3"]  # the 2D convex hull's corners, in 3D, counter-clockwise
    box3: Float[np.ndarray, "4 3"]  # the grown box's corners, in 3D, counter-clockwise
    grid: float

    @staticmethod
    def of(light: AreaLight) -> EmitterFrame:
        rings = [np.asarray(r, dtype=np.float64) for r in light.rings]
        nn = newell_normal(rings[0])
        n = nn / np.linalg.norm(nn)
        c = rings[0].mean(axis=0)
        u, v = frame_of(n)
        to2 = [np.stack([(r - c) @ u, (r - c) @ v], axis=1) for r in rings]
        edges = np.concatenate([np.stack([r, np.roll(r, -1, axis=0)], axis=1) for r in to2])
        d = edges[:, 1] - edges[:, 0]
        ab = np.stack([-d[:, 1], d[:, 0]], axis=1) / np.linalg.norm(d, axis=1)[:, None]
        lines = np.column_stack([ab, np.sum(ab * edges[:, 0], axis=1)])
        bounds = np.concatenate([to2[0].min(axis=0), to2[0].max(axis=0)])
        grid = grid_of(bounds)
        shape = shapely.set_precision(shapely.Polygon(to2[0], to2[1:]), grid)
        hull = np.asarray(shapely.convex_hull(shapely.MultiPoint(to2[0])).exterior.coords)[:-1]
        if shapely.LinearRing(hull).is_ccw is False:
            hull = hull[::-1]
        x0, y0, x1, y1 = bounds
        g = BOX_GROWTH * float(np.hypot(x1 - x0, y1 - y0))
        box = np.array([[x0 - g, y0 - g], [x1 + g, y0 - g], [x1 + g, y1 + g], [x0 - g, y1 + g]])
        lift = lambda p: c + p[:, :1] * u + p[:, 1:] * v  # noqa: E731
        return EmitterFrame(c, n, u, v, bool(light.two_sided), tuple(rings), edges, lines,
                            shape, lift(hull), lift(box), grid)  # fmt: skip


@dataclass(frozen=True, eq=False)
class VisibleParts:
    """What each sample sees of one area light (module docstring: the contract)."""

    light: int
    frame: EmitterFrame
    status: Int[np.ndarray, " S"]
    edge_sample: Int[np.ndarray, " T"]
    edge_kind: Int[np.ndarray, " T"]
    edge_index: Int[np.ndarray, " T"]
    edge_next: Int[np.ndarray, " T"]
    vertex_2d: Float[np.ndarray, "T 2"]
    shapes: np.ndarray  # (S,) shapely geometries in the emitter's 2D frame
    vertex_exact: Float[np.ndarray, "T 2"]  # each edge's start, from its two lines
    edge_hole: Bool[np.ndarray, " T"]  # the edge is on a hole's ring

    @property
    def n_samples(self) -> int:
        return int(self.status.shape[0])

    def exact_rings(self, s: int) -> list[tuple[Float[np.ndarray, "k 2"], bool]]:
        """Sample ``s``'s boundary rings at their exact vertices (2D, the emitter's frame):
        ``(vertices (k, 2), is_hole)`` each; WHOLE: the emitter's own rings; EMPTY: none."""
        if self.status[s] == WHOLE:
            return [(np.stack([(r - self.frame.c) @ self.frame.u, (r - self.frame.c) @
                               self.frame.v], axis=1), k > 0)
                    for k, r in enumerate(self.frame.rings3)]  # fmt: skip
        edges = np.flatnonzero(self.edge_sample == s)
        out, seen = [], set()
        for t in edges.tolist():
            if t in seen:
                continue
            ring = [t]
            seen.add(t)
            while (t := int(self.edge_next[t])) != ring[0]:
                ring.append(t)
                seen.add(t)
            out.append((self.vertex_exact[ring], bool(self.edge_hole[ring[0]])))
        return out

    def edge_prev(self) -> Int[np.ndarray, " T"]:
        """The edge before each edge in its ring (the inverse of ``edge_next``)."""
        prev = np.empty_like(self.edge_next)
        prev[self.edge_next] = np.arange(self.edge_next.shape[0])
        return prev


def visible_parts(
    scene: Scene,
    light: int,
    x: Float[np.ndarray, "S 3"],
    on_polygon: Int[np.ndarray, " S"],
    *,
    pd: PolyData | None = None,
) -> VisibleParts:
    """The visible part of area light ``light`` from each sample point ``x[s]`` on polygon
    ``on_polygon[s]`` (that polygon, and any polygon whose plane holds x, never blocks).

    ``pd``: the scene's :func:`~.polygon_data.poly_data` (made here when not given). Raises
    :class:`TopologyError` when a labelled vertex does not match its snapped position (a bug
    to report, never a silent fallback) and ``ValueError`` for a light that is not an area
    light.
    """
    lt = scene.lights[light]
    if not isinstance(lt, AreaLight):
        raise ValueError(f"visible_parts: light {light} is a {type(lt).__name__}, not an AreaLight")
    x = np.asarray(x, dtype=np.float64).reshape(-1, 3)
    on_polygon = np.asarray(on_polygon, dtype=np.int64).reshape(-1)
    pd = poly_data(scene) if pd is None else pd
    fr = EmitterFrame.of(lt)
    solid = convex_solids(scene)
    s_count = x.shape[0]
    threads = min(usable_cores(), s_count // MIN_THREAD_SAMPLES)
    if threads <= 1:
        return _parts(light, pd, fr, x, on_polygon, solid)
    # every sample's part is its own (its own pairs, union, labels): interleaved chunks, one
    # per core (GEOS and numpy's large loops release the GIL), merged in sample order, so the
    # result is the one-thread result whatever the core count (tested)
    with ThreadPoolExecutor(threads) as ex:
        got = list(ex.map(lambda c: _parts(light, pd, fr, x[c::threads], on_polygon[c::threads],
                                           solid), range(threads)))  # fmt: skip
    return _merge(light, fr, s_count, threads, got)


def _merge(light, fr, s_count, n, chunks) -> VisibleParts:
    """One :class:`VisibleParts` from ``n`` interleaved chunks (chunk c: samples c, c + n, …),
    the edges in sample order and each sample's edges in their chunk's order."""
    status = np.empty(s_count, dtype=np.int8)
    shapes = np.empty(s_count, dtype=object)
    fields = {k: [] for k in ("edge_sample", "edge_kind", "edge_index", "edge_next",
                              "vertex_2d", "vertex_exact", "edge_hole")}  # fmt: skip
    base = 0
    for c, part in enumerate(chunks):
        status[c::n] = part.status
        shapes[c::n] = part.shapes
        for k in fields:
            fields[k].append(getattr(part, k))
        fields["edge_sample"][-1] = part.edge_sample * n + c
        fields["edge_next"][-1] = part.edge_next + base
        base += part.edge_sample.shape[0]
    cat = {k: np.concatenate(v) for k, v in fields.items()}
    order = np.argsort(cat["edge_sample"], kind="stable")
    where = np.empty_like(order)
    where[order] = np.arange(order.size)
    cat = {k: v[order] for k, v in cat.items()}
    cat["edge_next"] = where[cat["edge_next"]]
    return VisibleParts(light, fr, status, cat["edge_sample"], cat["edge_kind"],
                        cat["edge_index"], cat["edge_next"], cat["vertex_2d"], shapes,
                        cat["vertex_exact"], cat["edge_hole"])  # fmt: skip


def _parts(light, pd, fr, x, on_polygon, solid) -> VisibleParts:
    """:func:`visible_parts` of samples ``x`` in one thread."""
    s_count = x.shape[0]
    h = (x - fr.c) @ fr.n
    size = max(float(pd.diag), float(np.ptp(np.concatenate(fr.rings3), axis=0).max()))
    if fr.two_sided:
        seen = np.abs(h) > IN_PLANE * size
    else:
        seen = h > IN_PLANE * size
    status = np.where(seen, WHOLE, EMPTY).astype(np.int8)
    pairs_s, pairs_g = _candidate_pairs(pd, fr, x, h, on_polygon, np.flatnonzero(seen), size,
                                        solid)  # fmt: skip
    shapes = np.empty(s_count, dtype=object)
    shapes[:] = [fr.shape if st == WHOLE else shapely.Polygon() for st in status.tolist()]
    empty = _no_edges(light, fr, status, shapes)
    if not pairs_s.size:
        return empty
    clipped = np.unique(pairs_s)
    regions = _visible_regions(pd, fr, x, h, pairs_s, pairs_g, clipped)
    shapes[clipped] = regions
    status[clipped] = np.where(shapely.is_empty(regions), EMPTY, CLIPPED)
    return _labelled(light, fr, pd, x, status, shapes, pairs_s, pairs_g)


def _no_edges(light, fr, status, shapes) -> VisibleParts:
    z = np.zeros(0, dtype=np.int64)
    return VisibleParts(light, fr, status, z, z, z, z, np.zeros((0, 2)), shapes,
                        np.zeros((0, 2)), np.zeros(0, bool))  # fmt: skip


# ---------------------------------------------------------------------------- which occluders


def convex_solids(scene: Scene) -> np.ndarray:
    """(N,) int: for each flat polygon, the index of its object when that object is a closed
    convex solid with outward normals (every ring edge another face's, run the other way;
    positive signed volume; every vertex on or behind every face's plane), else -1.

    Why: a segment from a point *outside* a convex solid to another point outside enters it
    through a face the first point sees from the front, so from such a point the faces seen
    from behind block nothing more. A point inside or on the solid (a floor point under a
    box resting on it) gets no such culling: there every face may matter."""
    out = np.full(len(scene.flat_polygons()), -1, dtype=np.int64)
    g = 0
    for i, obj in enumerate(scene.objects):
        n = len(obj.polygons)
        if n >= 4 and _is_convex_closed(obj.polygons):
            out[g : g + n] = i
        g += n
    return out


def _is_convex_closed(polygons) -> bool:
    rings = [np.asarray(r, dtype=np.float64) for p in polygons for r in p.rings]
    if any(len(p.rings) > 1 for p in polygons):
        return False
    edges: dict = {}
    for r in rings:
        key = map(tuple, np.round(r, 9))
        nxt = map(tuple, np.round(np.roll(r, -1, axis=0), 9))
        for a, b in zip(key, nxt, strict=True):
            edges[(a, b)] = edges.get((a, b), 0) + 1
    if not all(c == 1 and edges.get((b, a), 0) == 1 for (a, b), c in edges.items()):
        return False
    normals = [newell_normal(p.vertices) for p in polygons]
    # 6 × the volume (each Newell normal is twice its face's area)
    pairs = list(zip(normals, polygons, strict=True))
    if sum(float(nv @ p.vertices.mean(axis=0)) for nv, p in pairs) <= 0:
        return False
    pts = np.concatenate(rings)
    scale = float(np.ptp(pts, axis=0).max())
    for nv, p in pairs:
        unit = nv / np.linalg.norm(nv)
        if np.max((pts - p.vertices[0]) @ unit) > 1e-9 * scale:
            return False
    return True


def _candidate_pairs(pd, fr, x, h, on_polygon, rows, size, solid):
    """(sample, polygon) pairs where the polygon may block part of E from the sample: not the
    sample's own polygon nor one whose plane holds it, nor a convex solid's face seen from
    behind by a sample outside the solid (:func:`convex_solids`), with some vertex strictly
    inside the slab between E's plane and x's height, and not wholly outside one face of the
    pyramid from x over E's convex hull. A pair dropped here blocks nothing; one kept may
    still block nothing (the polygon operations decide)."""
    out_s, out_g = [], []
    abs_h = np.abs(h)
    sgn = np.where(h >= 0, 1.0, -1.0)
    n_poly = pd.n.shape[0]
    vert_h = (pd.vert - fr.c) @ fr.n  # signed height over E's plane
    chunk = max(1, (1 << 22) // max(n_poly, 1))
    back_faces = (solid >= 0)[None, :]
    for start in range(0, rows.size, chunk):
        ss = rows[start : start + chunk]
        xs = x[ss]
        # slab: a vertex strictly between E's plane and x's height (on x's side)
        rel = (vert_h[None, :] * sgn[ss, None]) / abs_h[ss, None]  # (s, M)
        inside = (rel > 0.0) & (rel < 1.0 - SLAB_DELTA)
        any_in = np.logical_or.reduceat(inside, pd.poly_vstart[:-1], axis=1)  # (s, N)
        dist = xs @ pd.n.T - pd.o[None, :]
        own_plane = np.abs(dist) <= IN_PLANE * size
        ok = any_in & ~own_plane & ~(back_faces & (dist < 0) & _outside(dist, solid, size))
        ok[np.arange(ss.size), on_polygon[ss]] = False
        si, gi = np.nonzero(ok)
        if not si.size:
            continue
        si, gi = _pyramid_cull(pd, fr, xs, si, gi)
        out_s.append(ss[si])
        out_g.append(gi)
    if not out_s:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    return np.concatenate(out_s), np.concatenate(out_g)


def _outside(dist, solid, size):
    """(s, N) bool: the sample lies strictly in front of some face of the polygon's convex
    solid (so outside it); False for polygons of no such solid."""
    out = np.zeros(dist.shape, dtype=bool)
    for i in np.unique(solid[solid >= 0]):
        cols = solid == i
        out[:, cols] = (dist[:, cols].max(axis=1) > IN_PLANE * size)[:, None]
    return out


def _pyramid_cull(pd, fr, xs, si, gi):
    """Drop the pairs whose polygon lies wholly outside one side of the pyramid from x over
    E's convex hull (on the side's plane counts as outside: it blocks nothing of E's inside)."""
    hull = fr.hull3
    keep = np.ones(si.size, dtype=bool)
    counts = np.diff(pd.poly_vstart)[gi]
    k_max = int(counts.max())
    idx = pd.poly_vstart[gi][:, None] + np.minimum(np.arange(k_max)[None, :], counts[:, None] - 1)
    pts = pd.vert[idx]  # (Q, k, 3), padded with each polygon's last vertex
    xq = xs[si]
    inner = fr.c - xq  # toward E's centre: every side's inside
    for j in range(hull.shape[0]):
        p, q = hull[j], hull[(j + 1) % hull.shape[0]]
        m = cross(p - xq, q - xq)
        m = m * np.where(np.sum(m * inner, axis=1) < 0, -1.0, 1.0)[:, None]
        side = np.einsum("qkd,qd->qk", pts - xq[:, None, :], m)
        keep &= ~np.all(side <= 0.0, axis=1)
    return si[keep], gi[keep]


# ---------------------------------------------------------------------------- the regions


def _visible_regions(pd, fr, x, h, pairs_s, pairs_g, clipped):
    """E minus the union of the pairs' projected, clipped occluders, per clipped sample."""
    owner, proj = _projections(pd, fr, x, h, pairs_s, pairs_g)
    row = np.searchsorted(clipped, owner)
    k = np.bincount(row, minlength=clipped.size)
    table = np.full((clipped.size, int(k.max())), shapely.Polygon(), dtype=object)
    order = np.argsort(row, kind="stable")
    col = np.arange(order.size) - np.repeat(np.cumsum(k) - k, k)
    table[row[order], col] = proj[order]
    emitter = np.full(table.shape[0], fr.shape, dtype=object)
    # snap rounding, not a floating overlay: floating unary unions of pieces that share
    # edges to the last bit dropped whole pieces without a word (seen: a frame's triangles)
    shadow = shapely.union_all(table, axis=1, grid_size=fr.grid)
    visible = shapely.difference(emitter, shadow, grid_size=fr.grid)
    return shapely.orient_polygons(visible, exterior_cw=False)


def _projections(pd, fr, x, h, pairs_s, pairs_g):
    """The pairs' occluders clipped to the blocking region and projected from x onto E's
    plane: ``(sample of each, shapely polygon in E's 2D frame)``. Convex polygons without
    holes are clipped in 3D, all at once (:func:`_convex_projections`); any other in its own
    plane, where each half-space is a half-plane (:func:`_general_projections`)."""
    simple = _simple_polygons(pd)[pairs_g]
    out = np.empty(pairs_s.size, dtype=object)
    if np.any(simple):
        pts, counts = _polygon_rows(pd)
        g = pairs_g[simple]
        out[simple] = _convex_projections(fr, x, h, pairs_s[simple], pts[g], counts[g])
    if not np.all(simple):
        out[~simple] = _general_projections(pd, fr, x, h, pairs_s[~simple], pairs_g[~simple])
    return pairs_s, out


def _polygon_rows(pd):
    """Every polygon's outer ring padded to one length (with its last vertex): (N, k, 3), and
    the vertex counts (N,)."""
    counts = np.diff(pd.poly_vstart)
    k = int(counts.max())
    idx = pd.poly_vstart[:-1, None] + np.minimum(np.arange(k)[None, :], counts[:, None] - 1)
    return pd.vert[idx], counts


def _general_projections(pd, fr, x, h, ss, gs):
    """Concave polygons and polygons with holes: each clipped in its own plane by the six
    half-spaces of :func:`_clip_planes` (each a half-plane there; one vectorised shapely
    intersection per half-space over all pairs), then every coordinate projected from its
    pair's x."""
    planes = _clip_planes(fr, x[ss], h[ss])  # (Q, 6, 4)
    c, u, v = pd.c[gs], pd.u[gs], pd.v[gs]
    geom = np.asarray([pd.own2d[g] for g in gs.tolist()], dtype=object)
    span = 4.0 * np.max(np.abs(np.asarray(shapely.bounds(geom))), axis=1) + 1.0
    for j in range(planes.shape[1]):
        w, d = planes[:, j, :3], planes[:, j, 3]
        a = np.sum(w * u, axis=1)
        b = np.sum(w * v, axis=1)
        off = d - np.sum(w * c, axis=1)  # w·(c + s u + t v) ≤ d
        geom = shapely.intersection(geom, _half_planes(a, b, off, span))
    coords, owner = shapely.get_coordinates(geom, return_index=True)
    if coords.size:
        z = c[owner] + coords[:, :1] * u[owner] + coords[:, 1:] * v[owner]
        xs, hs = x[ss][owner], h[ss][owner]
        rel = ((z - fr.c) @ fr.n) * np.where(hs >= 0, 1.0, -1.0)
        p = xs + (np.abs(hs) / (np.abs(hs) - rel))[:, None] * (z - xs)
        geom = shapely.set_coordinates(
            geom.copy(), np.stack([(p - fr.c) @ fr.u, (p - fr.c) @ fr.v], axis=1)
        )
    return shapely.make_valid(geom)


def _half_planes(a, b, off, span) -> np.ndarray:
    """Per row, the half-plane a s + b t ≤ off as a polygon: the square of half-width
    ``span`` about the origin cut by the line (corner by corner, vectorised). A degenerate
    row (a = b = 0) is the whole square or nothing."""
    sq = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])
    corners = span[:, None, None] * sq[None]  # (Q, 4, 2)
    # Sutherland–Hodgman on the four corners, lifted to z = 0 for the 3D step
    c3 = np.concatenate([corners, np.zeros((*corners.shape[:2], 1))], axis=2)
    c3 = np.concatenate([c3, np.repeat(c3[:, -1:], 2, axis=1)], axis=1)  # room for 6
    valid = np.arange(6)[None, :] < 4
    valid = np.broadcast_to(valid, (a.size, 6)).copy()
    w = np.column_stack([a, b, np.zeros_like(a)])
    c3, valid = _clip_step(c3, valid, w, off)
    n = valid.sum(axis=1)
    out = np.full(a.size, shapely.Polygon(), dtype=object)
    good = np.flatnonzero(n >= 3)
    if good.size:
        rings = shapely.linearrings(
            c3[good][valid[good]][:, :2], indices=np.repeat(np.arange(good.size), n[good])
        )
        out[good] = shapely.polygons(rings)
    return out


def _simple_polygons(pd) -> np.ndarray:
    """(N,) bool: polygon g is convex and has no holes (the vectorised clip serves it)."""
    nxt = pd.edge_b
    e = pd.vert[nxt] - pd.vert  # each vertex's outgoing edge (rings in order)
    turn = np.einsum("md,md->m", cross(e, e[nxt]), pd.n[pd.vert_poly])
    scale = np.max(np.abs(e), axis=1) ** 2
    convex_at = turn >= -1e-12 * scale
    convex = np.logical_and.reduceat(convex_at, pd.poly_vstart[:-1])
    one_ring = np.array([len(r) == 1 for r in pd.rings], dtype=bool)
    return convex & one_ring


def _clip_planes(fr, x, h):
    """The blocking region as half-spaces w·z ≤ d, (Q, 6, 4): below (1 − δ) of x's height
    over E's plane, above E's plane, inside the pyramid from x over E's grown box."""
    q = x.shape[0]
    sgn = np.where(h >= 0, 1.0, -1.0)[:, None]
    up = fr.n[None, :] * sgn  # toward x
    planes = np.zeros((q, 6, 4))
    planes[:, 0, :3] = up
    planes[:, 0, 3] = np.sum(up * fr.c, axis=1) + (1.0 - SLAB_DELTA) * np.abs(h)
    planes[:, 1, :3] = -up
    planes[:, 1, 3] = -np.sum(up * fr.c, axis=1)
    box = fr.box3
    inner = fr.c - x
    for j in range(4):
        m = cross(box[j] - x, box[(j + 1) % 4] - x)
        m = m * np.where(np.sum(m * inner, axis=1) < 0, -1.0, 1.0)[:, None]
        planes[:, 2 + j, :3] = -m
        planes[:, 2 + j, 3] = -np.sum(m * x, axis=1)
    return planes


def _convex_projections(fr, x, h, ss, rows, counts):
    """Convex pieces ``rows`` (Q, k, 3) (``counts`` (Q,) vertices each) of samples ``ss``,
    vectorised: Sutherland–Hodgman against the six half-spaces of :func:`_clip_planes`, then
    the central projection from each sample's x; shapely polygons in E's 2D frame."""
    n_max = int(counts.max()) + 6
    q = ss.size
    pts = np.concatenate([rows, np.repeat(rows[:, -1:], n_max - rows.shape[1], axis=1)], axis=1)
    valid = np.arange(n_max)[None, :] < counts[:, None]
    planes = _clip_planes(fr, x[ss], h[ss])
    for j in range(planes.shape[1]):
        pts, valid = _clip_step(pts, valid, planes[:, j, :3], planes[:, j, 3])
    xs, hs = x[ss], np.abs(h[ss])
    rel = ((pts - fr.c) @ fr.n) * np.where(h[ss] >= 0, 1.0, -1.0)[:, None]
    t = hs[:, None] / np.where(valid, hs[:, None] - rel, 1.0)
    p = xs[:, None, :] + t[..., None] * (pts - xs[:, None, :])
    p2 = np.stack([(p - fr.c) @ fr.u, (p - fr.c) @ fr.v], axis=-1)
    n_valid = valid.sum(axis=1)
    out = np.full(q, shapely.Polygon(), dtype=object)
    good = np.flatnonzero(n_valid >= 3)
    if good.size:
        coords = p2[good][valid[good]]
        rings = shapely.linearrings(coords, indices=np.repeat(np.arange(good.size), n_valid[good]))
        out[good] = shapely.make_valid(shapely.polygons(rings))
    return out


def _lex_less(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(..., 3) → (...): whether a < b lexicographically (x, then y, then z)."""
    return (a[..., 0] < b[..., 0]) | (
        (a[..., 0] == b[..., 0])
        & ((a[..., 1] < b[..., 1]) | ((a[..., 1] == b[..., 1]) & (a[..., 2] < b[..., 2])))
    )


def _clip_step(pts, valid, w, d):
    """One Sutherland–Hodgman step on padded convex rings: the part where w·z ≤ d."""
    q, n = valid.shape
    f = np.einsum("qkd,qd->qk", pts, w) - d[:, None]
    cnt = valid.sum(axis=1)
    nxt = (np.arange(n)[None, :] + 1) % np.maximum(cnt[:, None], 1)
    f1 = np.take_along_axis(f, nxt, axis=1)
    p1 = np.take_along_axis(pts, nxt[..., None], axis=1)
    keep = valid & (f <= 0)
    cut = valid & (((f < 0) & (f1 > 0)) | ((f > 0) & (f1 < 0)))
    # the crossing of an edge computed from its lexicographically smaller end, whichever way
    # the ring runs: two pieces that share the edge get the same point, bit for bit
    first = _lex_less(pts, p1)
    a, b = np.where(first[..., None], pts, p1), np.where(first[..., None], p1, pts)
    fa, fb = np.where(first, f, f1), np.where(first, f1, f)
    tt = np.where(cut, fa / np.where(cut, fa - fb, 1.0), 0.0)
    inter = a + tt[..., None] * (b - a)
    both = np.stack([keep, cut], axis=2).reshape(q, 2 * n)
    cand = np.stack([pts, inter], axis=2).reshape(q, 2 * n, 3)
    order = np.argsort(~both, axis=1, kind="stable")  # kept points first, in ring order
    new_cnt = both.sum(axis=1)
    width = max(int(new_cnt.max()), 1)
    out = np.take_along_axis(cand, order[:, :width, None], axis=1)
    out_valid = np.arange(width)[None, :] < new_cnt[:, None]
    if width < n:
        pad = np.zeros((q, n - width, 3))
        out = np.concatenate([out, pad], axis=1)
        out_valid = np.concatenate([out_valid, np.zeros((q, n - width), bool)], axis=1)
    return out[:, :n], out_valid[:, :n]


# ---------------------------------------------------------------------------- the labels


def _labelled(light, fr, pd, x, status, shapes, pairs_s, pairs_g) -> VisibleParts:
    """The CLIPPED samples' boundaries, every edge named by its line, vertices checked."""
    rows = np.flatnonzero(status == CLIPPED)
    if not rows.size:
        return _no_edges(light, fr, status, shapes)
    ring_sample, coords, ring_of, ring_hole = _rings(shapes[rows], rows)
    lines, kinds, index, offs = _candidates(fr, pd, x, rows, pairs_s, pairs_g)
    start = np.flatnonzero(np.r_[True, ring_of[1:] != ring_of[:-1]])
    size = np.diff(np.r_[start, ring_of.size])
    first = np.repeat(start, size)
    pos = np.arange(ring_of.size) - first
    nxt = first + (pos + 1) % np.repeat(size, size)
    sample = ring_sample[ring_of]
    which = np.searchsorted(rows, sample)
    best = _match(coords, coords[nxt], lines, offs, which, fr.grid)
    kind, idx = kinds[best], index[best]
    prev = _prev(nxt)
    # an edge on the same line as the one before (the same label, or another label of the
    # same line: the shared edge of two faces, collinear edges) continues it: no vertex there
    keep = ~_same_line(lines[best], lines[best[prev]], fr.grid)
    # a ring left with fewer than three lines has no area: dropped
    n_keep = np.bincount(ring_of, weights=keep, minlength=int(ring_of.max()) + 1)
    keep &= n_keep[ring_of] >= 3
    t = np.flatnonzero(keep)
    new = np.full(ring_of.size, -1)
    new[t] = np.arange(t.size)
    # the next kept edge of the same ring: walk forward (rings are short)
    nk = nxt.copy()
    for _ in range(int(size.max())):
        bad = ~keep[nk]
        if not np.any(bad):
            break
        nk = np.where(bad, nxt[nk], nk)
    parts = VisibleParts(light, fr, status, sample[t], kind[t].astype(np.int64),
                         idx[t].astype(np.int64), new[nk[t]], coords[t], shapes,
                         coords[t], ring_hole[ring_of[t]])  # fmt: skip
    exact = _check_vertices(parts, lines[best[t]])
    return dataclasses.replace(parts, vertex_exact=exact)


def _same_line(l0: np.ndarray, l1: np.ndarray, grid: float) -> np.ndarray:
    """Whether lines (a, b, c) (unit (a, b)) are one line, either way round: parallel to
    rounding and within :data:`MATCH_GRID` grid units of each other."""
    sin = np.abs(l0[:, 0] * l1[:, 1] - l0[:, 1] * l1[:, 0])
    dot = l0[:, 0] * l1[:, 0] + l0[:, 1] * l1[:, 1]
    off = np.abs(l0[:, 2] - np.sign(dot) * l1[:, 2])
    return (sin <= 1e-12) & (off <= MATCH_GRID * grid)


def _prev(nxt: np.ndarray) -> np.ndarray:
    prev = np.empty_like(nxt)
    prev[nxt] = np.arange(nxt.size)
    return prev


def _rings(geoms, rows):
    """(sample of each ring, every ring vertex (without the closing repeat), its ring)."""
    parts, part_of = shapely.get_parts(geoms, return_index=True)
    poly = shapely.get_type_id(parts) == 3  # snap rounding may leave lines: no area
    parts, part_of = parts[poly], part_of[poly]
    rings, ring_part = shapely.get_rings(parts, return_index=True)
    coords, ring_of = shapely.get_coordinates(rings, return_index=True)
    last = np.r_[ring_of[1:] != ring_of[:-1], True]
    hole = np.r_[False, ring_part[1:] == ring_part[:-1]]  # a part's rings: exterior first
    return rows[part_of[ring_part]], coords[~last], ring_of[~last], hole


def _candidates(fr, pd, x, rows, pairs_s, pairs_g):
    """Every line a clipped sample's boundary may lie on, padded per sample: lines (R, C, 3)
    as (a, b, c) with a x + b y = c and (a, b) a unit vector (NaN where there is none), their
    kinds and indices (flat, indexed by ``offs``), and ``offs`` (R, C) into those."""
    keep = np.isin(pairs_s, rows)
    ps, pg = pairs_s[keep], pairs_g[keep]
    e_count = np.diff(pd.poly_estart)[pg]
    e_idx = np.repeat(pd.poly_estart[pg], e_count) + (
        np.arange(int(e_count.sum())) - np.repeat(np.cumsum(e_count) - e_count, e_count)
    )
    e_s = np.repeat(ps, e_count)
    a, b = pd.vert[pd.edge_a[e_idx]], pd.vert[pd.edge_b[e_idx]]
    xs = x[e_s]
    m = cross(a - xs, b - xs)
    occ = np.column_stack([m @ fr.u, m @ fr.v, np.sum(m * (xs - fr.c), axis=1)])
    pl = np.column_stack([pd.n[pg] @ fr.u, pd.n[pg] @ fr.v, pd.o[pg] - pd.n[pg] @ fr.c])
    lines = np.concatenate([fr.lines, occ, pl])
    norm = np.hypot(lines[:, 0], lines[:, 1])
    good = norm > 1e-12 * np.maximum(np.abs(lines[:, 2]), 1.0)
    lines = np.where(good[:, None], lines / np.where(good, norm, 1.0)[:, None], np.nan)
    j = fr.lines.shape[0]
    kinds = np.concatenate([np.full(j, EMITTER_EDGE), np.full(e_idx.size, OCCLUDER_EDGE),
                            np.full(pg.size, OCCLUDER_PLANE)])  # fmt: skip
    index = np.concatenate([np.arange(j), e_idx, pg])
    owner = np.concatenate([np.full(j, -1), e_s, ps])  # -1: every sample's
    which = np.searchsorted(rows, owner[j:])
    per = np.bincount(which, minlength=rows.size)
    c_max = j + int(per.max(initial=0))
    offs = np.full((rows.size, c_max), -1, dtype=np.int64)
    offs[:, :j] = np.arange(j)[None, :]
    order = np.argsort(which, kind="stable")
    col = j + np.arange(order.size) - np.repeat(np.cumsum(per) - per, per)
    offs[which[order], col] = j + order
    return lines, kinds, index, offs


def _match(p0, p1, lines, offs, which, grid):
    """For each edge (p0 → p1) of sample row ``which``, the candidate whose line passes
    nearest both ends (the larger of the two distances); every edge must have one within
    :data:`MATCH_GRID` grid units."""
    cand = offs[which]  # (T, C)
    ln = lines[np.maximum(cand, 0)]
    d0 = np.abs(ln[..., 0] * p0[:, None, 0] + ln[..., 1] * p0[:, None, 1] - ln[..., 2])
    d1 = np.abs(ln[..., 0] * p1[:, None, 0] + ln[..., 1] * p1[:, None, 1] - ln[..., 2])
    score = np.where((cand >= 0) & np.isfinite(d0) & np.isfinite(d1), np.maximum(d0, d1), np.inf)
    k = np.argmin(score, axis=1)
    got = score[np.arange(k.size), k]
    bad = np.flatnonzero(~(got <= MATCH_GRID * grid))
    if bad.size:
        t = int(bad[0])
        raise TopologyError(
            f"visible part of an area light: edge {p0[t].tolist()} -> {p1[t].tolist()} lies on "
            f"no candidate line (nearest {got[t] / grid:.3g} grid units; grid {grid:.3g})"
        )
    return cand[np.arange(k.size), k]


def _check_vertices(parts: VisibleParts, lines) -> np.ndarray:
    """Every vertex, recomputed as the meeting point of its two edges' lines, lies within
    :data:`VERTEX_GRID` grid units of where the clipper put it, over the sine of the angle
    between the lines (two lines that meet at a small angle place their meeting point
    poorly: a grid unit across them is many along them): a failed match is a bug."""
    prev = parts.edge_prev()
    l0, l1 = lines[prev], lines
    det = l0[:, 0] * l1[:, 1] - l0[:, 1] * l1[:, 0]
    ok = np.abs(det) > 1e-14
    safe = np.where(ok, det, 1.0)
    px = (l0[:, 2] * l1[:, 1] - l0[:, 1] * l1[:, 2]) / safe
    py = (l0[:, 0] * l1[:, 2] - l0[:, 2] * l1[:, 0]) / safe
    err = np.hypot(px - parts.vertex_2d[:, 0], py - parts.vertex_2d[:, 1])
    tol = VERTEX_GRID * parts.frame.grid / np.maximum(np.abs(det), 1e-300)  # (a, b) unit: sine
    bad = np.flatnonzero(~(ok & (err <= tol)))
    if bad.size:
        t = int(bad[0])
        names = (LINE_KIND_NAMES[int(parts.edge_kind[prev[t]])],
                 LINE_KIND_NAMES[int(parts.edge_kind[t])])  # fmt: skip
        raise TopologyError(
            f"visible part of area light {parts.light}, sample {int(parts.edge_sample[t])}: "
            f"the vertex at {parts.vertex_2d[t].tolist()} between a {names[0]} and a "
            f"{names[1]} is {err[t] / parts.frame.grid:.3g} grid units from its lines' "
            f"meeting point (they meet at sin {abs(det[t]):.3g})"
        )
    return np.stack([px, py], axis=1)


# ---------------------------------------------------------------------------- whole emitter


def fully_lit_parts(scene: Scene, light: int, pd: PolyData | None = None) -> dict[int, list]:
    """Per polygon, the part that sees *all* of area light ``light`` (the object-space lit
    detail of an area light: its polygons in the polygon's plane), as ``{polygon index:
    [(outer ring (n, 3), holes tuple), ...]}``; polygons with no such part are absent.

    Where a point stops seeing the whole emitter, a ray from it grazes an emitter vertex and
    an occluder edge, or an emitter edge and an occluder vertex (or crosses where an occluder
    meets the polygon): so the part is a union of faces of the arrangement of those lines in
    the polygon's plane. Each face is classified at an interior point by
    :func:`visible_parts` (WHOLE or not), and the WHOLE faces are joined: exact polygons
    (up to the arrangement's floating point), not a sampled test. A polygon that sees the
    emitter partly behind its own plane (the emitter straddling it) sees it whole nowhere.
    """
    lt = scene.lights[light]
    if not isinstance(lt, AreaLight):
        raise ValueError(f"fully_lit_parts: light {light} is not an area light")
    pd = poly_data(scene) if pd is None else pd
    fr = EmitterFrame.of(lt)
    ev = np.concatenate(fr.rings3)
    out: dict[int, list] = {}
    for i in range(pd.n.shape[0]):
        side = (ev - pd.c[i]) @ pd.n[i]
        front = bool(np.all(side > 0)) or (bool(pd.two_sided[i]) and bool(np.all(side < 0)))
        if not front:
            continue
        geom = _whole_region(scene, light, pd, fr, ev, i)
        if geom.is_empty:
            continue
        c, u, v = pd.c[i], pd.u[i], pd.v[i]

        def lift(xy):
            xy = np.asarray(xy)[:-1]
            return c + xy[:, :1] * u + xy[:, 1:] * v

        parts = []
        for pg in shapely.get_parts(shapely.orient_polygons(geom, exterior_cw=False)):
            if isinstance(pg, shapely.Polygon) and pg.area > 0:
                parts.append((lift(pg.exterior.coords),
                              tuple(lift(r.coords) for r in pg.interiors)))  # fmt: skip
        if parts:
            out[i] = parts
    return out


def _whole_region(scene, light, pd, fr, ev, i):
    """Receiver i's part (2D, its frame) that sees the whole emitter (:func:`fully_lit_parts`)."""
    own = pd.own2d[i]
    box_lo = np.minimum.reduceat(pd.vert, pd.poly_vstart[:-1], axis=0)
    box_hi = np.maximum.reduceat(pd.vert, pd.poly_vstart[:-1], axis=0)
    # only what lies in the box around the receiver and the emitter can come between them
    lo, hi = np.minimum(ev.min(axis=0), box_lo[i]), np.maximum(ev.max(axis=0), box_hi[i])
    near = np.flatnonzero(np.all(box_hi >= lo, axis=1) & np.all(box_lo <= hi, axis=1))
    coplanar = np.abs(pd.vert @ pd.n[i] - pd.o[i]) <= IN_PLANE * max(float(pd.diag), 1.0)
    flat_on = np.logical_and.reduceat(coplanar, pd.poly_vstart[:-1])
    occ = [int(g) for g in near.tolist() if g != i and not flat_on[g]]
    if not occ:
        return own
    lines = _candidate_lines(pd, fr, ev, i, occ)
    c, u, v = pd.c[i], pd.u[i], pd.v[i]
    b = np.asarray(own.bounds)
    span = 2.0 * float(np.hypot(b[2] - b[0], b[3] - b[1])) + 1.0
    mid = 0.5 * (b[:2] + b[2:])
    segs, kept = [], []
    for a_, b_, c_ in lines:
        nrm = np.hypot(a_, b_)
        if nrm <= 1e-12:
            continue
        a_, b_, c_ = a_ / nrm, b_ / nrm, c_ / nrm
        kept.append((a_, b_, c_))
        foot = mid + (c_ - a_ * mid[0] - b_ * mid[1]) * np.array([a_, b_])
        if np.hypot(*(foot - mid)) > span:
            continue
        d = np.array([-b_, a_])
        segs.append(shapely.LineString([foot - span * d, foot + span * d]))
    # noded on the receiver's snap grid (the hard-shadow clipper's): faces then share their
    # vertices exactly, and their union has no slivers where two faces' rounding differed
    grid = grid_of(own.bounds)
    noded = shapely.union_all([own.boundary, *segs], grid_size=grid)
    faces = [
        f
        for f in shapely.get_parts(shapely.polygonize(shapely.get_parts(noded)))
        if own.contains(shapely.point_on_surface(f))
    ]
    if not faces:
        return shapely.Polygon()
    reps = np.array([np.asarray(shapely.point_on_surface(f).coords)[0] for f in faces])
    x = c + reps[:, :1] * u + reps[:, 1:] * v
    parts = visible_parts(scene, light, x, np.full(len(faces), i), pd=pd)
    status = parts.status
    if np.all(status == WHOLE):
        return own  # the receiver's own polygon, exactly
    whole = [f for f, st in zip(faces, status.tolist(), strict=True) if st == WHOLE]
    if not whole:
        return shapely.Polygon()
    joined = shapely.intersection(shapely.union_all(whole, grid_size=grid),
                                  shapely.set_precision(own, grid), grid_size=grid)  # fmt: skip
    # the union keeps the arrangement's vertices along straight runs: drop those within a
    # grid unit of their neighbours' line (corners stay)
    joined = shapely.simplify(joined, grid)
    own_lines = [_line_through(r) for r in (own.exterior, *own.interiors)]
    return _exact_corners(joined, np.concatenate([np.asarray(kept).reshape(-1, 3), *own_lines]),
                          grid)  # fmt: skip


def _line_through(ring) -> np.ndarray:
    """(n, 3) unit lines (a, b, c), a s + b t = c, of a shapely ring's edges."""
    xy = np.asarray(ring.coords)
    d = np.diff(xy, axis=0)
    m = np.column_stack([-d[:, 1], d[:, 0]])
    m /= np.maximum(np.hypot(m[:, 0], m[:, 1]), 1e-300)[:, None]
    return np.column_stack([m, np.sum(m * xy[:-1], axis=1)])


def _exact_corners(geom, lines: np.ndarray, grid: float):
    """``geom`` with every vertex moved from the snap grid to the meeting point of the two
    arrangement lines it lies on (the pair within :data:`MATCH_GRID` grid units of it that
    meet at the widest angle), when that point is within :data:`VERTEX_GRID` grid units;
    a vertex without such a pair keeps its grid position."""

    def fix(xy):
        xy = np.array(xy, dtype=np.float64)
        dist = np.abs(xy[:, :1] * lines[None, :, 0] + xy[:, 1:2] * lines[None, :, 1]
                      - lines[None, :, 2])  # fmt: skip
        for q in range(xy.shape[0] - 1):
            near = np.flatnonzero(dist[q] <= MATCH_GRID * grid)
            if near.size < 2:
                continue
            l0 = lines[near[np.argmin(dist[q, near])]]
            sin = np.abs(l0[0] * lines[near, 1] - l0[1] * lines[near, 0])
            if sin.max() <= 1e-9:
                continue
            l1 = lines[near[np.argmax(sin)]]
            det = l0[0] * l1[1] - l0[1] * l1[0]
            p = np.array([l0[2] * l1[1] - l0[1] * l1[2], l0[0] * l1[2] - l0[2] * l1[0]]) / det
            if np.hypot(*(p - xy[q])) <= VERTEX_GRID * grid:
                xy[q] = p
        xy[-1] = xy[0]
        return xy

    parts = []
    for pg in shapely.get_parts(geom):
        if isinstance(pg, shapely.Polygon) and not pg.is_empty:
            parts.append(shapely.Polygon(fix(pg.exterior.coords),
                                         [fix(r.coords) for r in pg.interiors]))  # fmt: skip
    return shapely.MultiPolygon(parts) if len(parts) != 1 else parts[0]


def _candidate_lines(pd, fr, ev, i, occ):
    """(a, b, c) of the lines a s + b t = c in receiver i's frame where seeing the whole
    emitter can start or stop: planes through an emitter vertex and an occluder edge, through
    an emitter edge and an occluder vertex, and the occluders' own planes."""
    c, u, v = pd.c[i], pd.u[i], pd.v[i]
    e_idx = np.concatenate([np.arange(pd.poly_estart[g], pd.poly_estart[g + 1]) for g in occ])
    a, b = pd.vert[pd.edge_a[e_idx]], pd.vert[pd.edge_b[e_idx]]
    seg = np.unique(np.round(np.concatenate([np.minimum(a, b), np.maximum(a, b)], axis=1), 12),
                    axis=0)  # each 3D edge once, either way round  # fmt: skip
    a, b = seg[:, :3], seg[:, 3:]
    verts = np.unique(np.round(pd.vert[np.isin(pd.vert_poly, occ)], 12), axis=0)
    e2 = fr.edges2
    e3 = fr.c + e2[..., :1] * fr.u + e2[..., 1:] * fr.v  # (J, 2, 3)
    planes = []
    for p in ev:  # emitter vertex × occluder edge
        m = cross(a - p, b - p)
        planes.append(np.column_stack([m, np.sum(m * p, axis=1)]))
    for q0, q1 in e3:  # emitter edge × occluder vertex
        m = cross(q0 - verts, q1 - verts)
        planes.append(np.column_stack([m, np.sum(m * verts, axis=1)]))
    planes.append(np.column_stack([pd.n[occ], pd.o[occ]]))
    pl = np.concatenate(planes)
    return np.column_stack([pl[:, :3] @ u, pl[:, :3] @ v, pl[:, 3] - pl[:, :3] @ c])
