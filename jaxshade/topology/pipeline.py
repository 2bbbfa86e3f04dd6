"""The clipper's driver: per receiver, per source, snap-rounded booleans, labels, assembly.

Per receiver R: the LIT fragments of every light (:func:`.shadow_polygons.shadows_on`, R − ∪
shadows on R's grid, labels), then with the camera the VISIBLE fragments (the eye as a source,
the near plane, coincident polygons) and VISLIT = VISIBLE ∩ LIT(k). See ``docs/topology.md``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import shapely

from ..scene import Scene
from .assemble import Fragment, assemble
from .broad_phase import eye_candidates, in_front, occluder_candidates
from .candidate_lines import LineSet, PolygonPlane, RawPlane, joined, line_in_box
from .clip import grown_box, halfplane_poly
from .coplanar import coplanar_below
from .labels import label_parts, polygon_parts
from .plane_table import PlaneTable
from .polygon_data import PolyData, poly_data
from .prepared import Polygons, prepare_polygons
from .reused_shadows import ReusedLit, reuse_lit
from .shadow_polygons import shadows_on
from .snap import grid_of, subtract_on_grid
from .sources import Source, eye_source, light_sources, sides
from .types import LIT, NEAR, VISIBLE, VISLIT, Topology
from .workers import map_receivers

# A receiver nothing is cast on (and, for the camera, that nothing hides) is labelled once, by
# its own edge lines only, and shared by every light, the camera and every later computation
# on the same Polygons (:meth:`.prepared.Polygons.whole`). False: the general path for those
# too (the tests compare the two).
SHARE_WHOLE = True


@dataclass(frozen=True, eq=False)
class LitRegion:
    """Receiver's LIT region for one light: the side of its plane the light is on, the
    region (MultiPolygon in its frame) and the candidate lines its shadows brought."""

    side: int
    geom: shapely.MultiPolygon
    lines: LineSet
    whole: bool = False  # nothing is cast on the receiver: geom is all of it


@dataclass(frozen=True, eq=False)
class _Clipper:
    """Everything every receiver needs: the polygons, the sources, their sides and candidate
    occluders per receiver (or the LIT fragments reused from ``shadows``), the eye."""

    polys: Polygons
    tol_h: float
    srcs: list[Source]
    side: list[np.ndarray]  # per light: sides()
    cands: list[list[np.ndarray]] | None  # per light, per receiver (None when reusing)
    reused: dict[tuple[int, int], ReusedLit] | None
    eye: Source | None
    eye_side: np.ndarray | None
    eye_cands: list[np.ndarray] | None
    near: float

    @property
    def pd(self) -> PolyData:
        return self.polys.pd


def _clipper(scene: Scene, polys: Polygons, camera: bool, shadows: Topology | None) -> _Clipper:
    pd = polys.pd
    srcs = light_sources(scene)
    # a polygon that a source grazes casts nothing for it (see sides())
    side = [sides(pd, s) for s in srcs]
    reused = cands = None
    tol_h = 1e-9 * pd.diag
    if shadows is not None:
        reused = reuse_lit(scene, pd, shadows, srcs)
    else:
        cands = [in_front(pd, occluder_candidates(pd, s, side[k]), side[k], tol_h)
                 for k, s in enumerate(srcs)]  # fmt: skip
    eye = eye_side = eye_cands = None
    near = 0.0
    if camera:
        eye, near = eye_source(scene, pd)
        eye_side = sides(pd, eye)
        eye_cands = eye_candidates(pd, eye, near, eye_side)
    return _Clipper(polys, tol_h, srcs, side, cands, reused, eye, eye_side, eye_cands,
                    near)


def compute_topology(
    scene: Scene,
    *,
    camera: bool = True,
    shadows: Topology | None = None,
    workers: int = 1,
    polygons: Polygons | None = None,
    base: Scene | None = None,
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
        workers: processes to share the receivers among (:mod:`.workers`); 1 (the default)
            computes them in this process. The result is the same, bit for bit, for any count.
        polygons: the scene's polygons from :func:`.prepared.prepare_polygons` (to share them
            between computations under other lights); built here when not given.
        base: ``scene`` before object motions (the same polygons, unmoved): the plane table
            is then written in ``base``'s coordinates (``PlaneTable.table(base)``), the ones
            the motion parameters of :class:`~jaxshade.params.RenderParams` act on, while the
            structure and ``vertex_xyz`` are ``scene``'s. With the structure unchanged the
            table equals ``base``'s own, bit for bit (so signatures compare).

    Returns:
        A :class:`~jaxshade.topology.types.Topology`; ``vertex_xyz`` holds the exact vertices
        recomputed from the labels, ``vertex_snapped`` the clipper's grid coordinates.

    Raises:
        TopologyError: the snapped output could not be explained by the candidate planes (a bug).
        ValueError: ``shadows`` does not belong to this scene's geometry and lights, or
            ``polygons`` are not this scene's, or ``workers`` < 1.
        TypeError: ``shadows`` is not a Topology.
    """
    if int(workers) != workers or workers < 1:
        raise ValueError(f"compute_topology(workers=...) must be an integer >= 1, got {workers!r}")
    if polygons is None:
        polygons = prepare_polygons(scene)
    elif not polygons.matches(scene):
        raise ValueError("compute_topology(polygons=...): not this scene's polygons")
    pd = polygons.pd
    cl = _clipper(scene, polygons, camera, shadows)
    planes = PlaneTable(pd)
    receiver_plane = np.array([planes.intern(PolygonPlane(i)) for i in range(pd.n_polygons)],
                              dtype=np.int64)
    polygons.receiver_lines(0)  # every receiver's edge lines, made here once for all workers
    frags = map_receivers(receiver_fragments, cl, pd.n_polygons, int(workers))
    topo = assemble(scene, pd, planes, receiver_plane, frags, cl.near)
    if base is None:
        return topo
    return dataclasses.replace(topo, planes=planes.table(poly_data(base)))


def compute_shadows(scene: Scene, *, workers: int = 1,
                    polygons: Polygons | None = None) -> Topology:
    """LIT fragments only (camera independent), for every light of the scene (``workers``,
    ``polygons``: as :func:`compute_topology`)."""
    return compute_topology(scene, camera=False, workers=workers, polygons=polygons)


def compute_view(scene: Scene, shadows: Topology, *, workers: int = 1) -> Topology:
    """``compute_topology(scene, shadows=shadows)``: one view (the scene's camera) of a shadow
    computation shared by many views."""
    return compute_topology(scene, shadows=shadows, workers=workers)


def receiver_fragments(cl: _Clipper, i: int) -> list[Fragment]:
    """Receiver i's fragments: LIT for every light, then (camera) VISIBLE and VISLIT."""
    frags: list[Fragment] = []
    g = grid_of(cl.pd.own2d[i].bounds)
    lit = _lit_fragments(cl, i, g, frags)
    if cl.eye is not None:
        _camera_fragments(cl, i, g, lit, frags)
    return frags


def _lit_fragments(cl: _Clipper, i: int, g: float,
                   frags: list[Fragment]) -> dict[int, LitRegion]:
    """Append receiver i's LIT fragments of every light to ``frags``; per light that lights
    some of it, its :class:`LitRegion`."""
    pd = cl.pd
    lit: dict[int, LitRegion] = {}
    for k, src in enumerate(cl.srcs):
        sgn = int(cl.side[k][i])
        if sgn == 0 or (sgn < 0 and not pd.two_sided[i]):
            continue
        if cl.reused is not None:
            got = cl.reused.get((i, k))
            if got is None:
                continue
            frags.extend(Fragment(i, LIT, k, part, g) for part in got.parts)
            lit[k] = LitRegion(sgn, got.geom, got.lines)
            continue
        polys, lines = shadows_on(pd, i, sgn, src, cl.cands[k][i], cl.tol_h)
        whole = SHARE_WHOLE and not polys
        if whole:  # lit whole: its own edges are its only lines
            parts, labelled = cl.polys.whole(i, g, f"polygon {i}, light {k}")
            lines = LineSet()
        else:
            parts = polygon_parts(subtract_on_grid(pd.own2d[i], polys, g), g)
            labelled = (label_parts(parts, joined(cl.polys.receiver_lines(i), lines), g,
                                    f"polygon {i}, light {k}") if parts else [])  # fmt: skip
        if not parts:
            continue
        frags.extend(Fragment(i, LIT, k, part, g) for part in labelled)
        lit[k] = LitRegion(sgn, shapely.MultiPolygon(parts), lines, whole=whole)
    return lit


def _near_clip(cl: _Clipper, i: int, z: np.ndarray):
    """Receiver i cut to the half-plane in front of the camera's near plane (where some
    vertex, height ``z`` along the view direction, is behind it), and the near plane's line."""
    pd, eye, near = cl.pd, cl.eye, cl.near
    R = pd.own2d[i]
    nlines = LineSet()
    if not np.any(z < near):
        return R, nlines
    w = eye.near_f
    rhs = w @ (eye.near_p0 - pd.c[i])
    a, b = w @ pd.u[i], w @ pd.v[i]
    nrm = np.hypot(a, b)
    if not nrm > 1e-12:
        return R, nlines
    box = grown_box(R.bounds, 0.1)
    Rn = shapely.intersection(R, halfplane_poly(-a / nrm, -b / nrm, -rhs / nrm, box))
    # fixed = (0, 0, 0, near): the plane's normal is the view direction, recomputed from the
    # camera wherever it is needed, so the topology's signature does not change when the eye
    # moves (a fit of the eye keeps its compiled topology)
    spec = RawPlane(NEAR, -1, (0.0, 0.0, 0.0, near), (0.0,) * 3, (0.0,) * 3)
    nlines.add(w, rhs, [line_in_box((a / nrm, b / nrm, rhs / nrm), box)], [spec], pd.u[i],
               pd.v[i])
    return Rn, nlines


def _camera_fragments(cl: _Clipper, i: int, g: float, lit: dict[int, LitRegion],
                      frags: list[Fragment]) -> None:
    """Append receiver i's VISIBLE fragments, and VISLIT for every light in ``lit`` on the
    eye's side of it, to ``frags``."""
    pd, eye = cl.pd, cl.eye
    sgn = int(cl.eye_side[i])
    if sgn == 0:
        return
    z = (pd.rings[i][0] - eye.p) @ eye.near_f
    if np.all(z < cl.near):
        return
    Rn, nlines = _near_clip(cl, i, z)
    polys, slines = shadows_on(pd, i, sgn, eye, cl.eye_cands[i], cl.tol_h)
    # coincident polygons: the lower global index is the visible one (no z-fighting)
    cpolys, clines = coplanar_below(pd, i, cl.eye_cands[i], cl.tol_h)
    # seen whole (no near cut, nothing in front, no coincident polygon below)
    whole = SHARE_WHOLE and Rn is pd.own2d[i] and not polys and not cpolys
    if whole:
        vparts, vlabelled = cl.polys.whole(i, g, f"polygon {i}, camera")
        vl = cl.polys.receiver_lines(i)
    else:
        vparts = polygon_parts(subtract_on_grid(Rn, polys + cpolys, g), g)
        vl = joined(cl.polys.receiver_lines(i), nlines, slines, clines)
        vlabelled = label_parts(vparts, vl, g, f"polygon {i}, camera")
    for part in vlabelled:
        frags.append(Fragment(i, VISIBLE, -1, part, g))
    if not vparts:
        return
    vgeom = shapely.MultiPolygon(vparts)
    for k, lr in lit.items():
        if lr.side != sgn:
            continue
        if whole and lr.whole:  # seen whole and lit whole
            blabelled = vlabelled
        else:
            bparts = polygon_parts(shapely.intersection(vgeom, lr.geom, grid_size=g), g)
            blabelled = label_parts(bparts, joined(vl, lr.lines), g,
                                    f"polygon {i}, camera and light {k}")
        for part in blabelled:
            frags.append(Fragment(i, VISLIT, k, part, g))
