"""The clipper's driver: per receiver, per source, snap-rounded booleans, labels, assembly.

Per receiver R: the LIT fragments of every light (:func:`.shadow_polygons.shadows_on`, R − ∪
shadows on R's grid, labels), then with the camera the VISIBLE fragments (the eye as a source,
the near plane, coincident polygons) and VISLIT = VISIBLE ∩ LIT(k). See ``docs/topology.md``.

The receivers are taken in blocks (:data:`.workers.BLOCK`, :func:`receiver_block`): each
stage runs for every receiver of the block at once — shadows per source, lit regions, what
the eye sees, then the labels — since a receiver's work is many small array and GEOS calls
whose cost is their overhead. Every batched stage gives each receiver what its one-receiver
form gives, bit for bit (``tests/test_topology_batched.py``), so the topology does not depend
on the block size or the worker count.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import shapely

from ..io import stages
from ..scene.model import Scene
from .assemble import Fragment, assemble
from .broad_phase import EyeCandidates, in_front, occluder_candidates
from .candidate_lines import LineSet, PolygonPlane, RawPlane, joined, line_in_box
from .clip import grown_box, halfplane_poly
from .coplanar import coplanar_below_many, coplanar_candidates
from .labels import LabelJob, label_many, polygon_parts, polygon_parts_many
from .plane_table import PlaneTable
from .polygon_data import PolyData, poly_data
from .prepared import Polygons, prepare_polygons
from .reused_shadows import ReusedLit, reuse_lit
from .shadow_polygons import shadows_on_many
from .snap import grids_of, subtract_many
from .sources import Source, eye_source, light_sources, sides
from .types import LIT, NEAR, VISIBLE, VISLIT, Topology
from .workers import frozen_heap, map_receivers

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
    geom: shapely.MultiPolygon | None  # None without a camera (nothing needs it)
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
    cands: list[list[np.ndarray]] | None  # per light, per receiver (None when reusing),
    # before in_front (_block_shadows applies it to a block's lists)
    reused: dict[tuple[int, int], ReusedLit] | None
    eye: Source | None
    eye_side: np.ndarray | None
    eye_cands: EyeCandidates | list[np.ndarray] | None  # per receiver: cands[i]
    near: float
    grids: np.ndarray  # per receiver: its snap grid (snap.grid_of)
    # (N, K): the (receiver, light) pairs whose LIT fragments are wanted (None: all)
    wanted: np.ndarray | None = None

    @property
    def pd(self) -> PolyData:
        return self.polys.pd


def _clipper(scene: Scene, polys: Polygons, camera: bool, shadows: Topology | None,
             wanted: np.ndarray | None = None) -> _Clipper:
    pd = polys.pd
    srcs = light_sources(scene)
    # a polygon that a source grazes casts nothing for it (see sides())
    side = [sides(pd, s) for s in srcs]
    reused = cands = None
    tol_h = 1e-9 * pd.diag
    if shadows is not None:
        reused = reuse_lit(scene, pd, shadows, srcs)
    else:
        # per block, in the workers, the candidates with no vertex in front dropped (in_front)
        cands = [occluder_candidates(pd, s, side[k]) for k, s in enumerate(srcs)]
    eye = eye_side = eye_cands = None
    near = 0.0
    if camera:
        eye, near = eye_source(scene, pd)
        eye_side = sides(pd, eye)
        # each worker makes its own receivers' lists (EyeCandidates.prefetch)
        eye_cands = EyeCandidates(pd, eye, near, eye_side)
    grids = grids_of(pd.own_box)
    return _Clipper(polys, tol_h, srcs, side, cands, reused, eye, eye_side, eye_cands,
                    near, grids, wanted)


@stages.timed("topology")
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
            the motion parameters of :class:`~jaxshade.rendering.params.RenderParams` act on, while
            the structure and ``vertex_xyz`` are ``scene``'s. With the structure unchanged the table
            equals ``base``'s own, bit for bit (so signatures compare).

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
    with frozen_heap():  # the scene and set-up out of the collector's walks (workers.py)
        return _compute_topology(scene, camera, shadows, int(workers), polygons, base, None)


def _compute_topology(scene: Scene, camera: bool, shadows: Topology | None, workers: int,
                      polygons: Polygons | None, base: Scene | None,
                      wanted: np.ndarray | None) -> Topology:
    if polygons is None:
        polygons = prepare_polygons(scene)
    elif not polygons.matches(scene):
        raise ValueError("compute_topology(polygons=...): not this scene's polygons")
    pd = polygons.pd
    cl = _clipper(scene, polygons, camera, shadows, wanted)
    planes = PlaneTable(pd)
    receiver_plane = np.array(planes.intern_many([PolygonPlane(i) for i in range(pd.n_polygons)]),
                              dtype=np.int64)
    frags = map_receivers(receiver_block, cl, pd.n_polygons, int(workers))
    topo = assemble(scene, pd, planes, receiver_plane, frags, cl.near)
    if base is None:
        return topo
    return dataclasses.replace(topo, planes=planes.table(poly_data(base)))


def compute_shadows(scene: Scene, *, workers: int = 1, polygons: Polygons | None = None,
                    wanted: np.ndarray | None = None) -> Topology:
    """LIT fragments only (camera independent), for every light of the scene (``workers``,
    ``polygons``: as :func:`compute_topology`).

    ``wanted`` (N, K) bool, optional: compute receiver i's fragments for light k only where
    ``wanted[i, k]`` (the others are left out, as if unlit); each one computed is the same,
    bit for bit, as without ``wanted``. Sun studies reusing topologies use it
    (:mod:`jaxshade.sun._reuse`).
    """
    if wanted is None:
        return compute_topology(scene, camera=False, workers=workers, polygons=polygons)
    wanted = np.asarray(wanted, dtype=bool)
    if wanted.shape != (len(scene.flat_polygons()), len(scene.lights)):
        raise ValueError(f"compute_shadows(wanted=...): shape {wanted.shape}, expected "
                         "(polygons, lights)")
    if int(workers) != workers or workers < 1:
        raise ValueError(f"compute_shadows(workers=...) must be an integer >= 1, got "
                         f"{workers!r}")
    with frozen_heap():
        return _compute_topology(scene, False, None, int(workers), polygons, None, wanted)


def compute_view(scene: Scene, shadows: Topology, *, workers: int = 1) -> Topology:
    """``compute_topology(scene, shadows=shadows)``: one view (the scene's camera) of a shadow
    computation shared by many views."""
    return compute_topology(scene, shadows=shadows, workers=workers)


def receiver_fragments(cl: _Clipper, i: int) -> list[Fragment]:
    """Receiver i's fragments: LIT for every light, then (camera) VISIBLE and VISLIT."""
    return receiver_block(cl, i, i + 1)


def receiver_block(cl: _Clipper, lo: int, hi: int) -> list[Fragment]:
    """The fragments of receivers lo..hi-1 in order, as :func:`receiver_fragments` of each
    gives them; their labels are made together (:func:`.labels.label_many`)."""
    block = _Block(cl.polys)
    prefetch = getattr(cl.eye_cands, "prefetch", None)  # a plain list (tests) has none
    if prefetch is not None:
        prefetch(range(lo, hi))
    depth = {} if cl.eye is None else {i: _eye_depths(cl, i) for i in range(lo, hi)
                                       if int(cl.eye_side[i]) != 0}  # fmt: skip
    seen_rows = [i for i, z in depth.items() if not np.all(z < cl.near)]
    shadows = _block_shadows(cl, lo, hi, seen_rows)
    _block_lit_regions(cl, shadows)
    seen = _block_visible(cl, seen_rows, depth, shadows)
    for i in range(lo, hi):
        g = float(cl.grids[i])
        lit = _lit_fragments(cl, i, g, block, shadows)
        if i in seen:
            _camera_fragments(cl, i, g, lit, block, seen[i])
    return block.fragments()


@dataclass(frozen=True, eq=False)
class _Visible:
    """What the eye sees of a receiver: the side of its plane the eye is on, whether it is
    seen whole, the VISIBLE parts (whole: :meth:`.prepared.Polygons.whole_parts`) and their
    candidate lines."""

    side: int
    whole: bool
    parts: list
    lines: LineSet


def _block_visible(cl: _Clipper, rows: list[int], depth: dict[int, np.ndarray],
                   shadows: dict[tuple[int, int], tuple]) -> dict[int, _Visible]:
    """The :class:`_Visible` of each receiver of ``rows`` (those the eye may see), the
    differences and parts of all of them made at once."""
    pd = cl.pd
    # coincident polygons: the lower global index is the visible one (no z-fighting)
    cop = coplanar_below_many(
        pd, rows, coplanar_candidates(pd, rows, [cl.eye_cands[i] for i in rows], cl.tol_h),
        cl.tol_h)
    out: dict[int, _Visible] = {}
    todo = []  # (receiver, near-clipped region, what hides it, lines)
    for i, (cpolys, clines) in zip(rows, cop, strict=True):
        Rn, nlines = _near_clip(cl, i, depth[i])
        polys, slines = shadows[(i, -1)]
        # seen whole (no near cut, nothing in front, no coincident polygon below)
        if SHARE_WHOLE and Rn is pd.own2d[i] and not polys and not cpolys:
            out[i] = _Visible(int(cl.eye_side[i]), True, [], cl.polys.receiver_lines(i))
        else:
            todo.append((i, Rn, polys + cpolys,
                         joined(cl.polys.receiver_lines(i), nlines, slines, clines)))
    whole = sorted(i for i, v in out.items() if v.whole)
    if whole:
        cl.polys.prefetch_whole(whole, cl.grids)
    grids = cl.grids[[t[0] for t in todo]]
    regions = subtract_many([t[1] for t in todo], [t[2] for t in todo], grids,
                            covered_empty=True)
    for (i, _, _, vl), parts in zip(todo, polygon_parts_many(regions, grids), strict=True):
        out[i] = _Visible(int(cl.eye_side[i]), False, parts, vl)
    return out


def _lit_side(cl: _Clipper, k: int, i: int) -> int:
    """The side of receiver i's plane light k is on, 0 when the light does not light it."""
    if cl.wanted is not None and not cl.wanted[i, k]:
        return 0
    sgn = int(cl.side[k][i])
    return 0 if sgn < 0 and not cl.pd.two_sided[i] else sgn


def _block_shadows(cl: _Clipper, lo: int, hi: int,
                   seen: list[int]) -> dict[tuple[int, int], tuple]:
    """Per (receiver, source) the block needs — source k a light, -1 the eye (for the
    receivers ``seen``) — the shadows (:func:`.shadow_polygons.shadows_on`), made for all
    receivers of a source at once."""
    pd = cl.pd
    out: dict[tuple[int, int], tuple] = {}
    if cl.reused is None:
        _block_light_shadows(cl, lo, hi, out)
    if cl.eye is not None:
        got = shadows_on_many(pd, seen, [int(cl.eye_side[i]) for i in seen], cl.eye,
                              [cl.eye_cands[i] for i in seen], cl.tol_h)  # fmt: skip
        out.update(((i, -1), r) for i, r in zip(seen, got, strict=True))
    return out


BATCH_PAIRS = 1 << 16  # (receiver, candidate) pairs per pass of several lights


def _directional(cl: _Clipper) -> bool:
    """Every source a directional light (then one pass serves them all)."""
    return all(not (x.point or x.area) and x.near_f is None for x in cl.srcs)


def _block_light_shadows(cl: _Clipper, lo: int, hi: int,
                         out: dict[tuple[int, int], tuple]) -> None:
    """The lights' part of :func:`_block_shadows`: the (receiver, light) pairs of the block
    that the light lights, in passes of at most :data:`BATCH_PAIRS` (receiver, candidate)
    pairs (bounded memory) -- a light at a time, or, when all are directional, all of them in
    one pass (each pair's numbers are elementwise its own, so the same shadows bit for bit:
    a sun study's representative suns each light a few receivers, :mod:`jaxshade.sun._reuse`).
    Only the lit receivers' lists are filtered: a site's back faces (4,000 of 10,001 under a
    sun) would be a third of the pairs whose heights ``in_front`` computes."""
    pd = cl.pd
    n = len(cl.srcs)
    groups = [range(n)] if _directional(cl) else [[k] for k in range(n)]
    for group in groups:
        keys = [(i, k) for k in group for i in range(lo, hi) if _lit_side(cl, k, i) != 0]
        if not keys:
            continue
        sizes = np.cumsum([cl.cands[k][i].size for i, k in keys])
        cuts = np.searchsorted(sizes, BATCH_PAIRS * np.arange(1, sizes[-1] // BATCH_PAIRS + 1),
                               side="right")
        for part in np.split(np.arange(len(keys)), cuts):
            if part.size == 0:
                continue
            ks = [keys[q] for q in part.tolist()]
            rows = [i for i, _ in ks]
            front = in_front(pd, [cl.cands[k][i] for i, k in ks], cl.side[ks[0][1]], cl.tol_h,
                             receivers=np.array(rows, dtype=np.int64),
                             list_sides=np.array([int(cl.side[k][i]) for i, k in ks]))
            src = [cl.srcs[k] for _, k in ks] if len(group) > 1 else cl.srcs[group[0]]
            got = shadows_on_many(pd, rows, [_lit_side(cl, k, i) for i, k in ks], src, front,
                                  cl.tol_h)
            out.update(zip(ks, got, strict=True))


def _block_lit_regions(cl: _Clipper, shadows: dict[tuple[int, int], tuple]) -> None:
    """Append to each light's entry in ``shadows`` the parts of the receiver less its
    shadows on its grid (:func:`.snap.subtract_on_grid`, :func:`.labels.polygon_parts`),
    made for the whole block at once; of a receiver a light casts nothing on, its whole
    parts are made instead (:meth:`.prepared.Polygons.prefetch_whole`), unless
    :data:`SHARE_WHOLE` is off."""
    keys = [key for key in shadows if key[1] >= 0 and (shadows[key][0] or not SHARE_WHOLE)]
    grids = cl.grids[[i for i, _ in keys]]
    regions = subtract_many([cl.pd.own2d[i] for i, _ in keys],
                            [shadows[key][0] for key in keys], grids, covered_empty=True)
    for key, parts in zip(keys, polygon_parts_many(regions, grids), strict=True):
        shadows[key] = (*shadows[key], parts)
    if SHARE_WHOLE:
        cl.polys.prefetch_whole(sorted({i for (i, k), sh in shadows.items()
                                        if k >= 0 and not sh[0]}), cl.grids)


def _eye_depths(cl: _Clipper, i: int) -> np.ndarray:
    """Receiver i's outer vertices' depths along the view direction."""
    return (cl.pd.rings[i][0] - cl.eye.p) @ cl.eye.near_f


class _Block:
    """A block of receivers' fragments waiting for their labels: the label jobs and, in
    order, the fragments each job's labelled parts become.

    A receiver lit or seen whole is one job for every light and the camera, and its labels
    are kept on the :class:`~.prepared.Polygons` for later computations (sun studies)."""

    def __init__(self, polys: Polygons) -> None:
        self.polys = polys
        self.jobs: list[LabelJob] = []
        self.ready: dict[int, list] = {}  # job -> labelled parts known already
        self.whole_job: dict[int, int] = {}  # receiver -> its whole job in this block
        # in order: (polygon, kind, light, g, job), or a list of fragments given ready-made
        self.entries: list[tuple[int, int, int, float, int] | list[Fragment]] = []

    def job(self, parts: list, lines: LineSet, g: float, where: str) -> int:
        self.jobs.append(LabelJob(parts, lines, g, where))
        return len(self.jobs) - 1

    def whole(self, i: int, g: float, where: str) -> tuple[list, int]:
        """(parts, job) of receiver i whole (:meth:`.prepared.Polygons.whole_parts`)."""
        parts = self.polys.whole_parts(i, g)
        got = self.whole_job.get(i)
        if got is None:
            got = self.job(parts, self.polys.receiver_lines(i), g, where)
            known = self.polys.whole_labels(i, g)
            if known is not None:
                self.ready[got] = known
            self.whole_job[i] = got
        return parts, got

    def add(self, i: int, kind: int, light: int, g: float, job: int) -> None:
        self.entries.append((i, kind, light, g, job))

    def add_ready(self, frags: list[Fragment]) -> None:
        self.entries.append(frags)

    def fragments(self) -> list[Fragment]:
        todo = [j for j in range(len(self.jobs)) if j not in self.ready]
        # the receivers' own edge lines, made together for the jobs that will read them
        self.polys.make_lines_of([self.jobs[j].lines for j in todo if self.jobs[j].parts])
        labelled = dict(self.ready)
        labelled.update(zip(todo, label_many([self.jobs[j] for j in todo]), strict=True))
        for i, j in self.whole_job.items():
            if j not in self.ready:
                self.polys.keep_whole_labels(i, self.jobs[j].g, labelled[j])
        out: list[Fragment] = []
        for e in self.entries:
            if isinstance(e, list):
                out.extend(e)
                continue
            i, kind, light, g, j = e
            out.extend(Fragment(i, kind, light, part, g) for part in labelled[j])
        return out


def _lit_fragments(cl: _Clipper, i: int, g: float, block: _Block,
                   shadows: dict[tuple[int, int], tuple]) -> dict[int, LitRegion]:
    """Add receiver i's LIT fragments of every light to ``block``; per light that lights
    some of it, its :class:`LitRegion`."""
    lit: dict[int, LitRegion] = {}
    for k in range(len(cl.srcs)):
        sgn = _lit_side(cl, k, i)
        if sgn == 0:
            continue
        if cl.reused is not None:
            got = cl.reused.get((i, k))
            if got is None:
                continue
            block.add_ready([Fragment(i, LIT, k, part, g) for part in got.parts])
            lit[k] = LitRegion(sgn, got.geom, got.lines)
            continue
        polys, lines, *made = shadows[(i, k)]  # made: the lit parts, unless lit whole
        whole = SHARE_WHOLE and not polys
        where = f"polygon {i}, light {k}"
        if whole:  # lit whole: its own edges are its only lines
            parts, job = block.whole(i, g, where)
            lines = LineSet()
        else:
            parts = made[0]
            job = block.job(parts, joined(cl.polys.receiver_lines(i), lines), g, where)
        if not parts:
            continue
        block.add(i, LIT, k, g, job)
        # the region itself only for the camera's VISLIT
        geom = shapely.MultiPolygon(parts) if cl.eye is not None else None
        lit[k] = LitRegion(sgn, geom, lines, whole=whole)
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
                      block: _Block, seen: _Visible) -> None:
    """Add receiver i's VISIBLE fragments (``seen``), and VISLIT for every light in ``lit``
    on the eye's side of it, to ``block``."""
    if seen.whole:
        vparts, vjob = block.whole(i, g, f"polygon {i}, camera")
    else:
        vparts = seen.parts
        vjob = block.job(vparts, seen.lines, g, f"polygon {i}, camera")
    block.add(i, VISIBLE, -1, g, vjob)
    if not vparts:
        return
    vgeom = shapely.MultiPolygon(vparts)
    for k, lr in lit.items():
        if lr.side != seen.side:
            continue
        if seen.whole and lr.whole:  # seen whole and lit whole
            bjob = vjob
        else:
            bparts = polygon_parts(shapely.intersection(vgeom, lr.geom, grid_size=g), g)
            bjob = block.job(bparts, joined(seen.lines, lr.lines), g,
                             f"polygon {i}, camera and light {k}")
        block.add(i, VISLIT, k, g, bjob)
