"""The clipper's driver: per receiver, per source, snap-rounded booleans, labels, assembly."""

from __future__ import annotations

import numpy as np
import shapely

from ..scene import DirectionalLight, Scene
from ._labels import label_parts, polygon_parts
from ._lines import LineSet, line_in_box
from ._polys import PolyData, cross, poly_data
from ._shadow import BIG, SLAB_DELTA, Source, grown_box, halfplane_poly, shadows_on, sides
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


def compute_topology(
    scene: Scene, *, camera: bool = True, shadows: Topology | None = None
) -> Topology:
    """LIT fragments for every light and, with ``camera``, VISIBLE and VISLIT fragments.

    Args:
        scene: a validated scene.
        camera: also run camera hidden-surface removal (eye as a point source, near plane at
            1e-4 × scene diagonal) and intersect with the lit fragments.
        shadows: a topology from ``compute_shadows`` of a scene with the same polygons and
            lights (any camera): its LIT fragments are reused instead of recomputed (the
            paper's one shadow computation for many views). The result equals the one computed
            from scratch (same signature, same vertices).

    Returns:
        A :class:`~jaxshade.topology.types.Topology`; ``vertex_xyz`` holds the exact vertices
        recomputed from the labels, ``vertex_snapped`` the clipper's grid coordinates.

    Raises:
        TopologyError: the snapped output could not be explained by the candidate planes (a bug).
        ValueError: ``shadows`` does not belong to this scene's geometry and lights.
        TypeError: ``shadows`` is not a Topology.
    """
    pd = poly_data(scene)
    N = pd.n_polygons
    tol_h = 1e-9 * pd.diag
    srcs = _sources(scene)
    # a polygon that a source grazes casts nothing for it (see sides())
    side = [sides(pd, s) for s in srcs]
    reused = None
    if shadows is not None:
        reused = _reuse_lit(scene, pd, shadows, srcs)
    else:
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
            if reused is not None:
                got = reused.get((i, k))
                if got is None:
                    continue
                labelled, geom, lines = got
                for part in labelled:
                    frags.append((i, LIT, k, part, g))
                lit_geom[k] = (sgn, geom, lines)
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
                # fixed = (0, 0, 0, near): the plane's normal is the view direction, recomputed
                # from the camera wherever it is needed, so the topology's signature does not
                # change when the eye moves (a fit of the eye keeps its compiled topology)
                spec = ("raw", NEAR, -1, (0.0, 0.0, 0.0, near), (0.0,) * 3, (0.0,) * 3)
                nlines.add(w, rhs, [line_in_box((a / nrm, b / nrm, rhs / nrm),
                                                grown_box(R.bounds, 0.1))], [spec],
                           pd.u[i], pd.v[i])
        polys, slines = shadows_on(pd, i, sgn, eye_src, eye_cands[i], tol_h)
        # coincident polygons: the lower global index is the visible one (no z-fighting)
        cpolys, clines = _coplanar_below(pd, i, eye_cands[i], tol_h)
        vis = _lit(Rn, polys + cpolys, g)
        vparts = polygon_parts(vis, g)
        vl = LineSet()
        for ls in (rlines, nlines, slines, clines):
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


def compute_view(scene: Scene, shadows: Topology) -> Topology:
    """``compute_topology(scene, shadows=shadows)``: one view (the scene's camera) of a shadow
    computation shared by many views."""
    return compute_topology(scene, shadows=shadows)


def _coplanar_below(pd: PolyData, i: int, cand: np.ndarray, tol_h: float):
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
    polys = []
    for j in cand.tolist():
        P = pd.vert[pd.poly_vstart[j] : pd.poly_vstart[j + 1]] - c
        if np.max(np.abs(P @ n)) > tol_h:
            continue
        rings = [np.stack([(r - c) @ u, (r - c) @ v], axis=1) for r in pd.rings[j]]
        fp = shapely.Polygon(rings[0], rings[1:])
        if not fp.is_valid:
            fp = shapely.make_valid(fp)
        if not fp.intersects(R) or shapely.intersection(fp, R).area <= 0.0:
            continue
        polys.append(fp)
        e0, e1 = pd.poly_estart[j], pd.poly_estart[j + 1]
        A, B = pd.vert[pd.edge_a[e0:e1]] - c, pd.vert[pd.edge_b[e0:e1]] - c
        w = cross(pd.n[j], B - A)
        seg = np.stack([np.stack([A @ u, A @ v], 1), np.stack([B @ u, B @ v], 1)], axis=1)
        lines.add(w, np.einsum("ij,ij->i", w, A), seg,
                  [("edge", j, int(e)) for e in range(e0, e1)], u, v)
    return polys, lines


def _check_shadows(scene: Scene, pd: PolyData, shadows) -> None:
    """ValueError naming what differs when ``shadows`` is not this scene's shadow topology."""
    if not isinstance(shadows, Topology):
        raise TypeError(f"shadows must be a Topology (from compute_shadows), got "
                        f"{type(shadows).__name__}")
    N, K = pd.n_polygons, len(scene.lights)
    n_sh = int(shadows.receiver_plane.shape[0])
    if n_sh != N:
        raise ValueError(f"shadows has {n_sh} polygons, the scene {N}")
    lit = shadows.frag_kind == LIT
    used = np.unique(shadows.frag_light[lit])
    if used.size and (used.min() < 0 or used.max() >= K):
        raise ValueError(f"shadows has LIT fragments of light {int(used.max())}, the scene has "
                         f"{K} lights")
    # the lights: every SHADOW plane names its light; compare the lights' own parameters via
    # the planes' normals at this scene's parameters to those stored implicitly in the LIT
    # vertices (a moved light moves its shadow vertices off their snapped positions)
    rp = shadows.planes.fixed[shadows.receiver_plane]
    mine = np.concatenate([pd.n, pd.o[:, None]], axis=1)
    diff = np.abs(rp - mine).max(axis=1)
    bad = np.nonzero(~(diff <= 1e-12 * max(1.0, pd.diag)))[0]
    if bad.size:
        raise ValueError(f"shadows was computed for other geometry: polygon {int(bad[0])}'s "
                         f"plane differs by {float(diff[bad[0]]):.3g}")
    if shadows.vertex_snapped is not None and lit.any():
        from .recompute import recompute_vertices

        vl = np.concatenate([np.concatenate(shadows.rings_of(f))
                             for f in np.nonzero(lit)[0]])
        try:
            xyz = recompute_vertices(shadows, scene)[vl]
        except ValueError as e:
            raise ValueError(f"shadows does not fit this scene's lights: {e}") from e
        err = np.linalg.norm(xyz - shadows.vertex_xyz[vl], axis=1)
        worst = int(np.argmax(err))
        if not err[worst] <= 1e-9 * pd.diag:
            k = int(shadows.frag_light[np.searchsorted(shadows.frag_ring_start, np.searchsorted(
                shadows.ring_start, vl[worst], side="right") - 1, side="right") - 1])
            raise ValueError(f"shadows was computed for other lights: a vertex of light {k} "
                             f"moves by {float(err[worst]):.3g} at this scene's lights")


def _segment_of(pd: PolyData, i: int, pl: Planes, p: int, abc, srcs, box) -> np.ndarray:
    """The 2D segment (2, 2) the clipper gives plane p's line on receiver i, as shadows_on does:
    a SHADOW plane's occluder edge projected from its light (where that projection is regular
    and moderate), else the line inside the receiver's grown box."""
    if pl.kind[p] == SHADOW:
        src = srcs[int(pl.light[p])]
        c, n = pd.c[i], pd.n[i]
        P = np.stack([pl.a[p], pl.b[p]]) - c
        h = P @ n
        if src.point:
            Lp = src.p - c
            hL = float(Lp @ n)
            den = hL - h if hL > 0 else h - hL
            hL_abs = abs(hL)
            if np.all(den > SLAB_DELTA * hL_abs):
                X = Lp + (hL / (hL - h))[:, None] * (P - Lp)
            else:
                X = None
        else:
            X = P - (h / float(n @ src.p))[:, None] * src.p
        if X is not None:
            xy = np.stack([X @ pd.u[i], X @ pd.v[i]], axis=1)
            big = grown_box(pd.own2d[i].bounds, BIG)
            if np.all((xy[:, 0] >= big[0]) & (xy[:, 0] <= big[2]) & (xy[:, 1] >= big[1])
                      & (xy[:, 1] <= big[3])):
                return xy
    return line_in_box(tuple(abc), box)


def _reuse_lit(scene: Scene, pd: PolyData, shadows: Topology, srcs) -> dict:
    """Per (receiver, light): the LIT fragments of ``shadows`` as labelled parts, their union in
    the receiver's frame (from the snapped vertices), and the candidate lines of their edges."""
    _check_shadows(scene, pd, shadows)
    t = shadows
    pl = t.planes
    m, q = plane_equations(pl, scene, origin=t.origin)
    snapped = t.vertex_snapped if t.vertex_snapped is not None else t.vertex_xyz
    # a spec that interns to exactly the stored row (same floats -> same key, same index)
    specs = [("raw", int(pl.kind[p]), int(pl.light[p]), tuple(pl.fixed[p].tolist()),
              tuple(pl.a[p].tolist()), tuple(pl.b[p].tolist())) for p in range(len(pl))]
    out: dict = {}
    for f in np.nonzero(t.frag_kind == LIT)[0].tolist():
        i, k = int(t.frag_polygon[f]), int(t.frag_light[f])
        c, u, v = pd.c[i], pd.u[i], pd.v[i]
        g = grid_of(pd.own2d[i].bounds)
        part, rings2d = [], []
        for ring in t.rings_of(f):
            X = snapped[ring] - c
            xy = np.stack([X @ u, X @ v], axis=1)
            vp = t.vertex_planes[ring]
            mm, qq = m[vp[:, 1:]], q[vp[:, 1:]] - np.einsum("ijk,k->ij", m[vp[:, 1:]], c - t.origin)
            # each label plane's trace a s + b t = q' in the receiver's frame, (a, b) unit
            ab = np.stack([mm @ u, mm @ v], axis=-1)  # (k, 2 planes, 2)
            nab = np.maximum(np.linalg.norm(ab, axis=-1), 1e-300)
            ab, qq = ab / nab[..., None], qq / nab
            sin = np.abs(ab[:, 0, 0] * ab[:, 1, 1] - ab[:, 0, 1] * ab[:, 1, 0])
            part.append([(specs[a], specs[b], xy[r], float(sin[r]), snapped[ring[r]])
                         for r, (a, b) in enumerate(vp[:, 1:].tolist())])
            rings2d.append((xy, vp[:, 1:], ab, qq))
        ent = out.setdefault((i, k), ([], [], {}, g))
        ent[0].append(part)
        ent[1].append(shapely.Polygon(np.round(rings2d[0][0] / g) * g,
                                      [np.round(r[0] / g) * g for r in rings2d[1:]]))
        # candidate lines: every label plane of the ring's vertices, with the extent of the
        # ring's vertices on it as its segment
        for xy, pq, ab, qq in rings2d:
            for col in (0, 1):
                for r in range(xy.shape[0]):
                    p = int(pq[r, col])
                    ent[2].setdefault(p, (ab[r, col], qq[r, col], []))[2].append(xy[r])
    res = {}
    for key, (labelled, polys, lines_of, g) in out.items():
        i = key[0]
        geom = shapely.union_all(polys) if len(polys) > 1 else polys[0]
        if not isinstance(geom, shapely.MultiPolygon):
            geom = shapely.MultiPolygon(
                [p for p in shapely.get_parts(geom) if isinstance(p, shapely.Polygon)])
        ls = LineSet()
        if lines_of:
            ps = sorted(lines_of)
            abc = np.array([[*lines_of[p][0], lines_of[p][1]] for p in ps])
            box = grown_box(pd.own2d[i].bounds, 0.1)
            segs = []
            for r, p in enumerate(ps):
                # the clipper's segment, stretched over the LIT vertices on the line: a merged
                # collinear run (aligned occluder edges) carries one of its planes at both ends
                pts = np.concatenate([_segment_of(pd, i, pl, p, abc[r], srcs, box),
                                      np.asarray(lines_of[p][2])])
                tt = pts @ np.array([-abc[r, 1], abc[r, 0]])  # position along the line
                segs.append([pts[int(np.argmin(tt))], pts[int(np.argmax(tt))]])
            # planes are given directly by their 2D trace (unit normal in the (u, v) frame)
            w = abc[:, 0:1] * pd.u[i] + abc[:, 1:2] * pd.v[i]
            ls.add(w, abc[:, 2], np.asarray(segs), [specs[p] for p in ps], pd.u[i], pd.v[i])
        res[key] = (labelled, geom, ls)
    return res


def _assemble(scene, pd, planes, receiver_plane, frags, near) -> Topology:
    fpoly, fkind, flight, frs, rs = [], [], [], [0], [0]
    vp, snapped, grid, sins = [], [], [], []
    for i, kind, light, part, g in frags:
        fpoly.append(i)
        fkind.append(kind)
        flight.append(light)
        c, u, v = pd.c[i], pd.u[i], pd.v[i]
        for ring in part:
            for vert in ring:
                sp, sq, xy, s = vert[:4]
                vp.append((receiver_plane[i], planes.intern(sp), planes.intern(sq)))
                # a reused LIT vertex carries its 3D snapped point (no round trip through 2D)
                snapped.append(vert[4] if len(vert) > 4 else c + xy[0] * u + xy[1] * v)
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
