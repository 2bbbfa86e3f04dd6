"""The clipper's driver: per receiver, per source, snap-rounded booleans, labels, assembly."""

from __future__ import annotations

import numpy as np
import shapely

from ..scene import DirectionalLight, Scene
from ._labels import label_parts, polygon_parts
from ._lines import LineSet, line_in_box
from ._polys import PolyData, cross, poly_data
from ._shadow import Source, grown_box, halfplane_poly, shadows_on, sides
from .recompute import plane_equations, solve_vertices
from .types import (
    FIXED,
    LIT,
    NEAR,
    SHADOW,
    SIGHT,
    VISIBLE,
    VISLIT,
    Planes,
    Topology,
    TopologyError,
)

GRID_BITS = 32  # grid = 2^-32 × the receiver's 2D bbox diagonal (a power of two)
NEAR_FRACTION = 1e-4  # camera near distance, × scene diagonal (docs/conventions.md)


def grid_of(bounds) -> float:
    d = float(np.hypot(bounds[2] - bounds[0], bounds[3] - bounds[1]))
    return float(2.0 ** (round(np.log2(d)) - GRID_BITS))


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
        e1, e2 = _perp_frame(src.p)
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


def _perp_frame(d):
    axis = np.zeros(3)
    axis[int(np.argmin(np.abs(d)))] = 1.0
    e1 = cross(axis, d)
    e1 /= np.linalg.norm(e1)
    return e1, cross(d, e1)


class _Planes:
    """The planes table under construction: specs interned in creation order, deduplicated."""

    def __init__(self, pd: PolyData) -> None:
        self.pd = pd
        self.rows: list[tuple] = []
        self.by_key: dict = {}
        self.by_spec: dict = {}

    def intern(self, spec: tuple) -> int:
        hit = self.by_spec.get(spec)
        if hit is not None:
            return hit
        pd = self.pd
        z3, z4 = (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0)
        tag = spec[0]
        if tag == "edge":
            _, r, e = spec
            a, b = pd.vert[pd.edge_a[e]], pd.vert[pd.edge_b[e]]
            n = cross(pd.n[r], b - a)
            row = (FIXED, -1, (*n.tolist(), float(n @ a)), z3, z3)
        elif tag == "plane":
            p = spec[1]
            row = (FIXED, -1, (*pd.n[p].tolist(), float(pd.o[p])), z3, z3)
        elif tag == "shadow":
            _, kind, light, e = spec
            a, b = pd.vert[pd.edge_a[e]], pd.vert[pd.edge_b[e]]
            row = (kind, light if kind == SHADOW else -1, z4, tuple(a.tolist()),
                   tuple(b.tolist()))
        else:  # raw
            _, kind, light, fixed, a, b = spec
            row = (kind, light if kind == SHADOW else -1, tuple(fixed), tuple(a), tuple(b))
        key = row
        idx = self.by_key.get(key)
        if idx is None:
            idx = len(self.rows)
            self.rows.append(row)
            self.by_key[key] = idx
        self.by_spec[spec] = idx
        return idx

    def table(self) -> Planes:
        if not self.rows:
            z = np.zeros((0,))
            return Planes(z.astype(int), z.astype(int), np.zeros((0, 4)), np.zeros((0, 3)),
                          np.zeros((0, 3)))
        return Planes(
            kind=np.array([r[0] for r in self.rows], dtype=np.int64),
            light=np.array([r[1] for r in self.rows], dtype=np.int64),
            fixed=np.array([r[2] for r in self.rows], dtype=np.float64),
            a=np.array([r[3] for r in self.rows], dtype=np.float64),
            b=np.array([r[4] for r in self.rows], dtype=np.float64),
        )


def _sources(scene: Scene) -> list[Source]:
    out = []
    for k, lt in enumerate(scene.lights):
        if isinstance(lt, DirectionalLight):
            d = np.asarray(lt.direction, dtype=np.float64)
            out.append(Source(False, d / np.linalg.norm(d), SHADOW, k))
        else:
            out.append(Source(True, np.asarray(lt.position, dtype=np.float64), SHADOW, k))
    return out


def _edge_lines(pd: PolyData, i: int) -> LineSet:
    c, u, v = pd.c[i], pd.u[i], pd.v[i]
    e0, e1 = pd.poly_estart[i], pd.poly_estart[i + 1]
    A, B = pd.vert[pd.edge_a[e0:e1]] - c, pd.vert[pd.edge_b[e0:e1]] - c
    w = cross(pd.n[i], B - A)
    seg = np.stack([np.stack([A @ u, A @ v], 1), np.stack([B @ u, B @ v], 1)], axis=1)
    ls = LineSet()
    ls.add(w, np.einsum("ij,ij->i", w, A), seg, [("edge", i, int(e)) for e in range(e0, e1)],
           u, v)
    return ls


def on_grid(geoms, g: float):
    """Geometries with every coordinate rounded to the grid g, repaired where that pinched them.

    GEOS's snap-rounding overlay rounds its inputs to the grid anyway, but computes its noding
    from the raw coordinates first; subnormal or off-grid slivers there gave "divide by zero"
    warnings and, once, a wrong union (an edge skipping two corners). Inputs already on the grid
    keep the overlay well-formed. Rounding can pinch a sub-grid sliver into an invalid ring, so
    invalid results are repaired (``make_valid``); that only happens at sub-grid scale.
    """
    arr = shapely.transform(np.asarray(geoms, dtype=object), lambda xy: np.round(xy / g) * g)
    bad = ~shapely.is_valid(arr)
    if np.any(bad):
        arr[bad] = shapely.make_valid(arr[bad])
    return arr


def _lit(R, polys, g):
    """R − ∪ polys on the grid g (R and polys in the receiver's frame).

    The union is computed in floating precision from on-grid inputs (3× faster than a
    snap-rounded union) and snap rounding is applied once, by the difference.
    """
    R = on_grid([R], g)[0]
    if not polys:
        return shapely.set_precision(R, g)
    return shapely.difference(R, shapely.union_all(on_grid(polys, g)), grid_size=g)


def compute_topology(scene: Scene, *, camera: bool = True) -> Topology:
    """LIT fragments for every light and, with ``camera``, VISIBLE and VISLIT fragments.

    Args:
        scene: a validated scene.
        camera: also run camera hidden-surface removal (eye as a point source, near plane at
            1e-4 × scene diagonal) and intersect with the lit fragments.

    Returns:
        A :class:`~jaxshade.topology.types.Topology`; ``vertex_xyz`` holds the exact vertices
        recomputed from the labels, ``vertex_snapped`` the clipper's grid coordinates.

    Raises:
        TopologyError: the snapped output could not be explained by the candidate planes (a bug).
    """
    pd = poly_data(scene)
    N = pd.n_polygons
    tol_h = 1e-9 * pd.diag
    srcs = _sources(scene)
    # a polygon that a source grazes casts nothing for it (see sides())
    side = [sides(pd, s) for s in srcs]
    cands = [[c[side[k][c] != 0] for c in candidates(pd, s)] for k, s in enumerate(srcs)]
    planes = _Planes(pd)
    receiver_plane = np.array([planes.intern(("plane", i)) for i in range(N)], dtype=np.int64)

    eye_src = None
    near = 0.0
    if camera:
        cam = scene.camera
        eye = np.asarray(cam.eye, dtype=np.float64)
        f = np.asarray(cam.target, dtype=np.float64) - eye
        f /= np.linalg.norm(f)
        near = NEAR_FRACTION * pd.diag
        eye_src = Source(True, eye, SIGHT, -1, near_f=f, near_p0=eye + near * f)
        eye_side = sides(pd, eye_src)
        eye_cands = [c[eye_side[c] != 0] for c in candidates(pd, eye_src)]

    frags: list[tuple] = []  # (polygon, kind, light, labelled part)
    for i in range(N):
        R = pd.own2d[i]
        g = grid_of(R.bounds)
        where = f"polygon {i}"
        rlines = _edge_lines(pd, i)
        lit_geom: dict[int, tuple] = {}
        for k, src in enumerate(srcs):
            sgn = int(side[k][i])
            if sgn == 0 or (sgn < 0 and not pd.two_sided[i]):
                continue
            polys, lines = shadows_on(pd, i, sgn, src, cands[k][i], tol_h)
            geom = _lit(R, polys, g)
            parts = polygon_parts(geom, g)
            allx = LineSet()
            allx.extend(rlines)
            allx.extend(lines)
            for part in label_parts(parts, allx, g, f"{where}, light {k}"):
                frags.append((i, LIT, k, part, g))
            if parts:
                lit_geom[k] = (sgn, shapely.MultiPolygon(parts), lines)
        if eye_src is None:
            continue
        sgn = int(eye_side[i])
        if sgn == 0:
            continue
        c = pd.c[i]
        z = (pd.rings[i][0] - eye_src.p) @ eye_src.near_f
        nlines = LineSet()
        if np.all(z < near):
            continue
        Rn = R
        if np.any(z < near):
            f = eye_src.near_f
            w, rhs = f, f @ (eye_src.near_p0 - c)
            a, b = w @ pd.u[i], w @ pd.v[i]
            nrm = np.hypot(a, b)
            if nrm > 1e-12:
                Rn = shapely.intersection(
                    R, halfplane_poly(-a / nrm, -b / nrm, -rhs / nrm, grown_box(R.bounds, 0.1)))
                spec = ("raw", NEAR, -1, (*f.tolist(), near), (0.0,) * 3, (0.0,) * 3)
                nlines.add(w, rhs, [line_in_box((a / nrm, b / nrm, rhs / nrm),
                                                grown_box(R.bounds, 0.1))], [spec],
                           pd.u[i], pd.v[i])
        polys, slines = shadows_on(pd, i, sgn, eye_src, eye_cands[i], tol_h)
        vis = _lit(Rn, polys, g)
        vparts = polygon_parts(vis, g)
        vl = LineSet()
        for ls in (rlines, nlines, slines):
            vl.extend(ls)
        for part in label_parts(vparts, vl, g, f"{where}, camera"):
            frags.append((i, VISIBLE, -1, part, g))
        if not vparts:
            continue
        vgeom = shapely.MultiPolygon(vparts)
        for k, (lsgn, lgeom, llines) in lit_geom.items():
            if lsgn != sgn:
                continue
            both = shapely.intersection(vgeom, lgeom, grid_size=g)
            bparts = polygon_parts(both, g)
            bl = LineSet()
            bl.extend(vl)
            bl.extend(llines)
            for part in label_parts(bparts, bl, g, f"{where}, camera and light {k}"):
                frags.append((i, VISLIT, k, part, g))

    return _assemble(scene, pd, planes, receiver_plane, frags, near)


def compute_shadows(scene: Scene) -> Topology:
    """LIT fragments only (camera independent), for every light of the scene."""
    return compute_topology(scene, camera=False)


def _assemble(scene, pd, planes, receiver_plane, frags, near) -> Topology:
    fpoly, fkind, flight, frs, rs = [], [], [], [0], [0]
    vp, snapped, grid, sins = [], [], [], []
    for i, kind, light, part, g in frags:
        fpoly.append(i)
        fkind.append(kind)
        flight.append(light)
        c, u, v = pd.c[i], pd.u[i], pd.v[i]
        for ring in part:
            for sp, sq, xy, s in ring:
                vp.append((receiver_plane[i], planes.intern(sp), planes.intern(sq)))
                snapped.append(c + xy[0] * u + xy[1] * v)
                grid.append(g)
                sins.append(s)
            rs.append(rs[-1] + len(ring))
        frs.append(frs[-1] + len(part))
    table = planes.table()
    vp = np.asarray(vp, dtype=np.int64).reshape(-1, 3)
    snapped = np.asarray(snapped, dtype=np.float64).reshape(-1, 3)
    grid = np.asarray(grid, dtype=np.float64)
    origin = pd.bbox_center
    m, q = plane_equations(table, scene, origin=origin)
    xyz, det = solve_vertices(m, q, vp, origin)
    # snapped vertex within a few grid units of both lines -> within ~tol / sin of the corner
    sins = np.asarray(sins)
    lim = 24.0 * grid / np.maximum(sins, 1e-300) + 8.0 * grid + 1e-12 * pd.diag
    err = np.linalg.norm(xyz - snapped, axis=1)
    bad = np.nonzero(~(err <= lim))[0]
    if bad.size:
        v = int(bad[0])
        f = int(np.searchsorted(np.asarray(rs), v, side="right")) - 1
        raise TopologyError(
            f"{bad.size} vertices do not match their labels; first: vertex {v} (ring {f}) "
            f"planes {vp[v].tolist()} kinds {table.kind[vp[v]].tolist()}: recomputed "
            f"{xyz[v].tolist()}, clipper {snapped[v].tolist()}, |diff| {err[v]:.3g} > "
            f"{lim[v]:.3g} (grid {grid[v]:.3g}, |sin| {sins[v]:.3g})"
        )
    return Topology(
        planes=table,
        receiver_plane=receiver_plane,
        frag_polygon=np.asarray(fpoly, dtype=np.int64),
        frag_kind=np.asarray(fkind, dtype=np.int64),
        frag_light=np.asarray(flight, dtype=np.int64),
        frag_ring_start=np.asarray(frs, dtype=np.int64),
        ring_start=np.asarray(rs, dtype=np.int64),
        vertex_planes=vp,
        vertex_xyz=xyz,
        near=near,
        origin=origin,
        vertex_snapped=snapped,
        vertex_grid=grid,
    )
