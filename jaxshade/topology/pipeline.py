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
from .broad_phase import occluder_candidates
from .candidate_lines import LineSet, PolygonPlane, RawPlane, edge_plane_lines, joined, line_in_box
from .clip import grown_box, halfplane_poly
from .coplanar import coplanar_below
from .labels import label_parts, polygon_parts
from .plane_table import PlaneTable
from .polygon_data import PolyData, poly_data
from .reused_shadows import ReusedLit, reuse_lit
from .shadow_polygons import shadows_on
from .snap import grid_of, subtract_on_grid
from .sources import Source, eye_source, light_sources, sides
from .types import LIT, NEAR, VISIBLE, VISLIT, Topology


@dataclass(frozen=True, eq=False)
class LitRegion:
    """Receiver's LIT region for one light: the side of its plane the light is on, the
    region (MultiPolygon in its frame) and the candidate lines its shadows brought."""

    side: int
    geom: shapely.MultiPolygon
    lines: LineSet


@dataclass(frozen=True, eq=False)
class _Clipper:
    """Everything every receiver needs: the polygons, the sources, their sides and candidate
    occluders per receiver (or the LIT fragments reused from ``shadows``), the eye."""

    pd: PolyData
    tol_h: float
    srcs: list[Source]
    side: list[np.ndarray]  # per light: sides()
    cands: list[list[np.ndarray]] | None  # per light, per receiver (None when reusing)
    reused: dict[tuple[int, int], ReusedLit] | None
    eye: Source | None
    eye_side: np.ndarray | None
    eye_cands: list[np.ndarray] | None
    near: float


def _clipper(scene: Scene, pd: PolyData, camera: bool, shadows: Topology | None) -> _Clipper:
    srcs = light_sources(scene)
    # a polygon that a source grazes casts nothing for it (see sides())
    side = [sides(pd, s) for s in srcs]
    reused = cands = None
    if shadows is not None:
        reused = reuse_lit(scene, pd, shadows, srcs)
    else:
        cands = [occluder_candidates(pd, s, side[k]) for k, s in enumerate(srcs)]
    eye = eye_side = eye_cands = None
    near = 0.0
    if camera:
        eye, near = eye_source(scene, pd)
        eye_side = sides(pd, eye)
        eye_cands = occluder_candidates(pd, eye, eye_side)
    return _Clipper(pd, 1e-9 * pd.diag, srcs, side, cands, reused, eye, eye_side, eye_cands,
                    near)


def compute_topology(
    scene: Scene, *, camera: bool = True, shadows: Topology | None = None,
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
        ValueError: ``shadows`` does not belong to this scene's geometry and lights.
        TypeError: ``shadows`` is not a Topology.
    """
    pd = poly_data(scene)
    cl = _clipper(scene, pd, camera, shadows)
    planes = PlaneTable(pd)
    receiver_plane = np.array([planes.intern(PolygonPlane(i)) for i in range(pd.n_polygons)],
                              dtype=np.int64)
    frags: list[Fragment] = []
    for i in range(pd.n_polygons):
        R = pd.own2d[i]
        g = grid_of(R.bounds)
        rlines = LineSet()
        edge_plane_lines(pd, i, i, rlines)
        lit = _lit_fragments(cl, i, g, rlines, frags)
        if cl.eye is not None:
            _camera_fragments(cl, i, g, rlines, lit, frags)
    topo = assemble(scene, pd, planes, receiver_plane, frags, cl.near)
    if base is None:
        return topo
    return dataclasses.replace(topo, planes=planes.table(poly_data(base)))


def compute_shadows(scene: Scene) -> Topology:
    """LIT fragments only (camera independent), for every light of the scene."""
    return compute_topology(scene, camera=False)


def compute_view(scene: Scene, shadows: Topology) -> Topology:
    """``compute_topology(scene, shadows=shadows)``: one view (the scene's camera) of a shadow
    computation shared by many views."""
    return compute_topology(scene, shadows=shadows)


def _lit_fragments(cl: _Clipper, i: int, g: float, rlines: LineSet,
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
        parts = polygon_parts(subtract_on_grid(pd.own2d[i], polys, g), g)
        labelled = label_parts(parts, joined(rlines, lines), g, f"polygon {i}, light {k}")
        frags.extend(Fragment(i, LIT, k, part, g) for part in labelled)
        if parts:
            lit[k] = LitRegion(sgn, shapely.MultiPolygon(parts), lines)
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


def _camera_fragments(cl: _Clipper, i: int, g: float, rlines: LineSet,
                      lit: dict[int, LitRegion], frags: list[Fragment]) -> None:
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
    vparts = polygon_parts(subtract_on_grid(Rn, polys + cpolys, g), g)
    vl = joined(rlines, nlines, slines, clines)
    for part in label_parts(vparts, vl, g, f"polygon {i}, camera"):
        frags.append(Fragment(i, VISIBLE, -1, part, g))
    if not vparts:
        return
    vgeom = shapely.MultiPolygon(vparts)
    for k, lr in lit.items():
        if lr.side != sgn:
            continue
        bparts = polygon_parts(shapely.intersection(vgeom, lr.geom, grid_size=g), g)
        for part in label_parts(bparts, joined(vl, lr.lines), g,
                                f"polygon {i}, camera and light {k}"):
            frags.append(Fragment(i, VISLIT, k, part, g))
