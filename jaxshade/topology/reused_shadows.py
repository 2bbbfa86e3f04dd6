"""The LIT fragments of a shadow topology, reused for another view (``compute_view``).

Per (receiver, light): the fragments as labelled parts, their union in the receiver's frame
(from the snapped vertices), and the candidate lines of their edges, which the VISLIT step
needs: the label planes of the LIT vertices, each with the clipper's segment stretched over
the LIT vertices on the line.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely

from ..scene.model import Scene
from .candidate_lines import LineSet, RawPlane, line_in_box
from .clip import grown_box
from .labels import LabelledVertex
from .polygon_data import PolyData
from .project import BIG, SLAB_DELTA
from .ragged import sorted_unique
from .recompute import plane_equations, recompute_vertices
from .snap import grid_of
from .sources import Source
from .types import LIT, SHADOW, Planes, Topology


@dataclass(frozen=True, eq=False)
class ReusedLit:
    """One receiver's LIT fragments for one light, reused: labelled parts, their union
    (a shapely MultiPolygon in the receiver's frame) and the candidate lines of their edges."""

    parts: list[list[list[LabelledVertex]]]
    geom: shapely.MultiPolygon
    lines: LineSet


def check_shadows(scene: Scene, pd: PolyData, shadows) -> None:
    """ValueError naming what differs when ``shadows`` is not this scene's shadow topology."""
    if not isinstance(shadows, Topology):
        raise TypeError(f"shadows must be a Topology (from compute_shadows), got "
                        f"{type(shadows).__name__}")
    N, K = pd.n_polygons, len(scene.lights)
    n_sh = int(shadows.receiver_plane.shape[0])
    if n_sh != N:
        raise ValueError(f"shadows has {n_sh} polygons, the scene {N}")
    lit = shadows.frag_kind == LIT
    used = sorted_unique(shadows.frag_light[lit])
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
        _check_lights(scene, pd, shadows, lit)


def _check_lights(scene: Scene, pd: PolyData, shadows: Topology, lit: np.ndarray) -> None:
    vl = np.concatenate([np.concatenate(shadows.rings_of(f)) for f in np.nonzero(lit)[0]])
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
            big = grown_box(pd.own_bounds[i], BIG)
            if np.all((xy[:, 0] >= big[0]) & (xy[:, 0] <= big[2]) & (xy[:, 1] >= big[1])
                      & (xy[:, 1] <= big[3])):
                return xy
    return line_in_box(tuple(abc), box)


@dataclass(eq=False)
class _Gathered:
    """Per (receiver, light) while reading the shadows: parts, polygons, lines by plane."""

    grid: float
    parts: list
    polys: list
    lines_of: dict  # plane index -> (unit (a, b), q, [2D points of LIT vertices on it])


def reuse_lit(scene: Scene, pd: PolyData, shadows: Topology,
              srcs: list[Source]) -> dict[tuple[int, int], ReusedLit]:
    """Per (receiver, light) with LIT fragments in ``shadows``: the :class:`ReusedLit`."""
    check_shadows(scene, pd, shadows)
    pl = shadows.planes
    # a spec that interns to exactly the stored row (same floats -> same key, same index)
    obj = pl.obj if pl.obj is not None else np.full(len(pl), -1)
    specs = [RawPlane(int(pl.kind[p]), int(pl.light[p]), tuple(pl.fixed[p].tolist()),
                      tuple(pl.a[p].tolist()), tuple(pl.b[p].tolist()), int(obj[p]))
             for p in range(len(pl))]
    res = {}
    for key, got in _gather(scene, pd, shadows, specs).items():
        polys = got.polys
        geom = shapely.union_all(polys) if len(polys) > 1 else polys[0]
        if not isinstance(geom, shapely.MultiPolygon):
            geom = shapely.MultiPolygon(
                [p for p in shapely.get_parts(geom) if isinstance(p, shapely.Polygon)])
        res[key] = ReusedLit(got.parts, geom, _lines(pd, key[0], pl, got.lines_of, specs, srcs))
    return res


def _gather(scene: Scene, pd: PolyData, t: Topology, specs) -> dict[tuple[int, int], _Gathered]:
    m, q = plane_equations(t.planes, scene, origin=t.origin)
    snapped = t.vertex_snapped if t.vertex_snapped is not None else t.vertex_xyz
    out: dict = {}
    for f in np.nonzero(t.frag_kind == LIT)[0].tolist():
        i, k = int(t.frag_polygon[f]), int(t.frag_light[f])
        c, u, v = pd.c[i], pd.u[i], pd.v[i]
        g = grid_of(pd.own_bounds[i])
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
            pos = xy.tolist()
            part.append([LabelledVertex((specs[a], specs[b]), tuple(pos[r]), float(sin[r]),
                                        snapped[ring[r]])
                         for r, (a, b) in enumerate(vp[:, 1:].tolist())])
            rings2d.append((xy, vp[:, 1:], ab, qq))
        ent = out.setdefault((i, k), _Gathered(g, [], [], {}))
        ent.parts.append(part)
        ent.polys.append(shapely.Polygon(np.round(rings2d[0][0] / g) * g,
                                         [np.round(r[0] / g) * g for r in rings2d[1:]]))
        # candidate lines: every label plane of the ring's vertices, with the extent of the
        # ring's vertices on it as its segment
        for xy, pq, ab, qq in rings2d:
            for col in (0, 1):
                for r in range(xy.shape[0]):
                    p = int(pq[r, col])
                    ent.lines_of.setdefault(p, (ab[r, col], qq[r, col], []))[2].append(xy[r])
    return out


def _lines(pd: PolyData, i: int, pl: Planes, lines_of: dict, specs, srcs) -> LineSet:
    """The candidate lines of the reused LIT vertices' label planes on receiver i."""
    ls = LineSet()
    if not lines_of:
        return ls
    ps = sorted(lines_of)
    abc = np.array([[*lines_of[p][0], lines_of[p][1]] for p in ps])
    box = grown_box(pd.own_bounds[i], 0.1)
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
    return ls
