"""Recover plane labels for the clipper's snapped output polygons (architecture.md, "labels").

Edges are labelled, not vertices: an output edge gets every candidate line whose segment both its
endpoints lie within ``tol`` of. Edges shorter than ``short`` (snap-rounding artefacts near a
point where several lines meet) are collapsed; consecutive edges sharing a line are merged; a
vertex is then the pair of lines of the two runs that meet there, the best-conditioned pair
(largest |sin| of the angle between the lines) when a run matches several lines. Between two
nearly parallel runs (|sin| < CONCURRENT_SIN) a short edge can be a real step, not an
artefact: the junction is then its two corners on a line that crosses both runs.

Data: a run of edges is a :class:`Run`; while a ring is labelled its vertices are
:class:`RingVertex` (two line indices into the receiver's :class:`LineSet`); where two lines
are asked to meet, :func:`_junction` answers with a :class:`Junction` (a corner, the same line,
or no corner); the result is :class:`LabelledVertex` (two line specs).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
import shapely

from .candidate_lines import LineSet, LineSpec
from .ragged import ragged_index
from .types import TopologyError

if TYPE_CHECKING:  # annotations only: strings, never evaluated (__future__)
    from jaxtyping import Float

# lines closer to parallel than this cannot make a corner (see _merge_collinear)
PARALLEL = 1e-9
THIN = 8.0  # drop output pieces (and holes) with area < THIN × grid × perimeter
DENSE_PAIRS = 4096  # up to this many (edge, line) pairs, test them all (else an STRtree)


class LabelledVertex(NamedTuple):
    """A fragment vertex: the two line specs whose planes (with the receiver's) meet there.

    position: the clipper's snapped 2D point in the receiver's frame, as two floats (a tuple
    pickles in half the time of a 2-vector, and the workers send every vertex back); sin: |sin|
    of the angle between the two lines; snapped: the snapped 3D point when known directly (a
    vertex reused from another topology), else None (``position`` in the receiver's frame).
    A named tuple, not a dataclass: made in the workers and unpickled in the main process,
    16,702 of them at 10,001 polygons, in half the time (and made in an eighth).
    """

    planes: tuple[LineSpec, LineSpec]
    position: tuple[float, float]
    sin: float
    snapped: Float[np.ndarray, "3"] | None = None


class RingVertex:
    """A vertex while its ring is labelled: lines (p before it, q after it) as indices into
    the receiver's LineSet, the snapped 2D position (two floats: a tuple, or an array (2,)
    where :func:`_junction` averaged two) and |sin| of the angle between them.

    A plain class with slots (compared by identity), not a frozen dataclass: the labeller
    makes one per vertex (16,702 at 10,001 polygons under a sun), and a frozen dataclass's
    ``__init__`` costs three ``object.__setattr__`` calls. Never changed once made."""

    __slots__ = ("lines", "position", "sin")

    def __init__(self, lines: tuple[int, int],
                 position: tuple[float, float] | Float[np.ndarray, "2"], sin: float) -> None:
        self.lines, self.position, self.sin = lines, position, sin


class Run:
    """Consecutive output edges first..last (edge indices in the ring) sharing ``lines``
    (slots, compared by identity, never changed: as :class:`RingVertex`)."""

    __slots__ = ("lines", "first", "last")

    def __init__(self, lines: frozenset[int], first: int, last: int) -> None:
        self.lines, self.first, self.last = lines, first, last


class Meeting(enum.Enum):
    """How two lines meet at a set of coincident snapped points."""

    CORNER = "corner"  # they make a corner within the grid of the points: one vertex
    SAME_LINE = "same line"  # p = q: no corner there, the points drop out
    NO_CORNER = "no corner"  # nearly parallel, or their meeting point is too far


@dataclass(frozen=True, eq=False)
class Junction:
    """The answer of :func:`_junction`: the meeting, and the vertex for a CORNER."""

    meeting: Meeting
    vertex: RingVertex | None = None

    def vertices(self) -> list[RingVertex]:
        """The vertices this junction puts in a ring: one for a corner, none otherwise."""
        return [] if self.vertex is None else [self.vertex]


def polygon_parts(geom, g: float) -> list[shapely.Polygon]:
    """The non-thin polygons of a geometry, exterior counter-clockwise, holes clockwise, in a
    canonical order (by centroid, not GEOS's: the fragment order is part of the signature,
    and the same region computed from other inputs (reused shadows) must give the same one)."""
    return polygon_parts_many([geom], [g])[0]


def polygon_parts_many(geoms, gs) -> list[list[shapely.Polygon]]:
    """:func:`polygon_parts` of each geometry on its grid: the GEOS calls made once for all
    geometries (a part with holes thinner than THIN is rebuilt without them)."""
    gs = np.asarray(gs, dtype=np.float64)
    out: list[list] = [[] for _ in range(gs.size)]
    if gs.size == 0:
        return out
    parts, owner = shapely.get_parts(np.asarray(geoms, dtype=object), return_index=True)
    ok = (shapely.get_type_id(parts) == shapely.GeometryType.POLYGON) & ~shapely.is_empty(parts)
    parts, owner = parts[ok], owner[ok]
    ok = ~(shapely.area(parts) < THIN * gs[owner] * shapely.length(parts))
    parts, owner = parts[ok], owner[ok]
    for k in np.flatnonzero(shapely.get_num_interior_rings(parts) > 0).tolist():
        part, g = parts[k], gs[owner[k]]
        holes = [r for r in part.interiors if shapely.Polygon(r).area >= THIN * g * r.length]
        if len(holes) != len(part.interiors):
            parts[k] = shapely.Polygon(part.exterior, holes)
    if parts.size == 0:
        return out
    parts = shapely.orient_polygons(parts, exterior_cw=False)
    cen = shapely.get_coordinates(shapely.centroid(parts))
    order = np.lexsort((cen[:, 1], cen[:, 0], owner))  # polygon_parts' order, per geometry
    for k in order.tolist():
        out[owner[k]].append(parts[k])
    return out


def label_parts(parts: list[shapely.Polygon], lines: LineSet, g: float, where: str):
    """Label every ring of every part.

    Returns a list (per part) of lists (per ring, outer first) of :class:`LabelledVertex`.
    """
    return label_many([LabelJob(parts, lines, g, where)])[0]


@dataclass(frozen=True, eq=False)
class LabelJob:
    """The arguments of one :func:`label_parts` call (for :func:`label_many`)."""

    parts: list[shapely.Polygon]
    lines: LineSet
    g: float
    where: str


def label_many(jobs: list[LabelJob]) -> list[list]:
    """:func:`label_parts` of every job, the same result for each as alone.

    The array work (rings out of GEOS, the edge-line tests) is done once for all jobs: a
    receiver's labelling is a few small polygons against a few dozen lines, where the cost of
    a numpy call is its overhead, not its size. Only elementwise operations mix jobs, so a
    job's labels do not depend on the jobs beside it.
    """
    out: list[list] = [[] for _ in jobs]
    live = [j for j, job in enumerate(jobs) if job.parts]
    if not live:
        return out
    arrs = [jobs[j].lines.arrays() for j in live]
    for j, (abc, _) in zip(live, arrs, strict=True):
        if abc.shape[0] == 0:
            raise TopologyError(f"{jobs[j].where}: output polygons but no candidate lines")
    n_parts = np.array([len(jobs[j].parts) for j in live])
    parts = [p for j in live for p in jobs[j].parts]
    # every ring of every part (outer first): one GEOS call; a ring's closing point repeats its
    # first, so edge k of a ring runs from its point k to point k + 1 of the closed ring
    rings_per_part = shapely.get_num_interior_rings(parts) + 1
    coords, owner = shapely.get_coordinates(shapely.get_rings(parts), return_index=True)
    closing = np.r_[owner[1:] != owner[:-1], True]
    first = np.flatnonzero(~closing)
    P, Q = coords[first], coords[first + 1]
    ring_len = np.bincount(owner, minlength=owner[-1] + 1) - 1
    ring_job = np.repeat(np.repeat(np.arange(len(live)), n_parts), rings_per_part)
    edge_job = np.repeat(ring_job, ring_len)
    n_e = np.bincount(edge_job, minlength=len(live))
    n_l = np.array([a.shape[0] for a, _ in arrs])
    l_off = np.r_[0, np.cumsum(n_l)]
    e_off = np.r_[0, np.cumsum(n_e)]
    abc = np.concatenate([a for a, _ in arrs])
    seg = np.concatenate([sg for _, sg in arrs])
    tol = 4.0 * np.array([jobs[j].g for j in live])
    # (edge, line) pairs of each job: all of them where there are few (for the few lines of
    # most receivers, cheaper than a tree; the same matches, as _near implies the tree's
    # test), else those an STRtree of its segments finds within 2 tol
    dense = n_e * n_l <= DENSE_PAIRS
    de = np.flatnonzero(dense[edge_job])
    li, _ = ragged_index(l_off[edge_job[de]], n_l[edge_job[de]])
    eis, lis = [np.repeat(de, n_l[edge_job[de]])], [li]
    for q in np.flatnonzero(~dense).tolist():
        e0, l0 = e_off[q], l_off[q]
        tree = shapely.STRtree(shapely.linestrings(arrs[q][1]))
        eg = shapely.linestrings(np.stack([P[e0 : e_off[q + 1]], Q[e0 : e_off[q + 1]]], axis=1))
        qe, ql = tree.query(eg, predicate="dwithin", distance=2.0 * tol[q])
        eis.append(qe + e0)
        lis.append(ql + l0)
    ei, li = np.concatenate(eis), np.concatenate(lis)
    ok = np.all(_near(np.stack([P[ei], Q[ei]]), abc[li], seg[li], tol[edge_job[ei]]), axis=0)
    ei, li = ei[ok], li[ok] - l_off[edge_job[ei[ok]]]  # line indices local to their job
    match: list[list[int]] = [[] for _ in range(P.shape[0])]
    for e, ln in zip(ei.tolist(), li.tolist(), strict=True):
        match[e].append(ln)
    # the labeller reads them one at a time: Python lists, converted once for all jobs
    length = np.hypot(*(Q - P).T).tolist()
    ring_start = np.r_[0, np.cumsum(ring_len)].tolist()
    r_off = np.r_[0, np.cumsum(np.bincount(ring_job, minlength=len(live)))].tolist()
    p_off = np.r_[0, np.cumsum(n_parts)]
    # each ring's part within its job
    ring_part = np.repeat(np.arange(p_off[-1]) - np.repeat(p_off[:-1], n_parts),
                          rings_per_part).tolist()
    P, abc, l_off = P.tolist(), abc.tolist(), l_off.tolist()
    for q, j in enumerate(live):
        r0, r1 = r_off[q], r_off[q + 1]
        out[j] = _label_job(jobs[j], abc[l_off[q] : l_off[q + 1]], P, length, match,
                            ring_start[r0 : r1 + 1], ring_part[r0:r1])
    return out


def _label_job(job: LabelJob, abc: list, P: list, length: list, match: list[list[int]],
               ring_start: list[int], ring_part: list[int]) -> list:
    """One job's labelled parts from its rings' edges (items ``ring_start[r]`` to
    ``ring_start[r + 1]`` of ``P`` (start points [x, y]), ``length`` and ``match``) and its
    lines ``abc``."""
    g, specs, where = job.g, job.lines.spec, job.where
    tol, short = 4.0 * g, 8.0 * g
    out: list[list] = [[] for _ in job.parts]
    dropped = [False] * len(job.parts)
    for r, pi in enumerate(ring_part):
        e0, e1 = ring_start[r], ring_start[r + 1]
        sets = [frozenset(match[e]) for e in range(e0, e1)]
        ring = _label_ring(P[e0:e1], sets, length[e0:e1], short, tol, abc, specs, where)
        if ring is None:
            # a ring that collapses under the grid: a whole part when it is the outer ring
            if not out[pi]:
                dropped[pi] = True
            continue
        if not dropped[pi]:
            out[pi].append(ring)
    parts = []
    for p, d in zip(out, dropped, strict=True):
        if p and not d:
            islands: list[list[RingVertex]] = []
            parts.append([_canonical(r, specs) for r in _merge_touching_rings(p, abc, g, islands)])
            parts += [[_canonical(r, specs)] for r in islands]
    return parts


def _canonical(ring: list[RingVertex], specs: list[LineSpec]) -> list[LabelledVertex]:
    """Start at the smallest label pair (shapely's choice of first vertex must not change the
    topology's signature) and name the lines by their specs."""
    keys = [v.lines for v in ring]
    r0 = keys.index(min(keys))  # the first of the smallest, as min over the indices
    # each line's spec read once (consecutive vertices share a line)
    spec = {k: specs[k] for k in {k for pq in keys for k in pq}}
    return [LabelledVertex((spec[v.lines[0]], spec[v.lines[1]]),
                           (float(v.position[0]), float(v.position[1])), v.sin)
            for v in ring[r0:] + ring[:r0]]


def _junction(abc, p: int, q: int, points: tuple[RingVertex, ...], g: float) -> Junction:
    """Where line p (before) meets line q (after) at ``points`` (coincident positions,
    snapped): a CORNER (one vertex at the points' mean position) when the lines meet within
    ``g`` of the points' own exact positions, SAME_LINE when p = q, else NO_CORNER."""
    if p == q:
        return Junction(Meeting.SAME_LINE)
    if _sin(abc, p, q) < CONCURRENT_SIN:
        return Junction(Meeting.NO_CORNER)
    x = _meet(abc, p, q)
    if max(np.hypot(*(x - _meet(abc, *v.lines))) for v in points) >= g:
        return Junction(Meeting.NO_CORNER)
    pos = np.mean([v.position for v in points], axis=0)
    return Junction(Meeting.CORNER, RingVertex((p, q), pos, _sin(abc, p, q)))


def _merge_touching_rings(rings: list[list[RingVertex]], abc, g: float, islands: list):
    """Join two rings of one part that share an edge (reversed) in exact coordinates; and
    mend holes that cross in exact coordinates (:func:`_split_self_overlap`, whose islands
    are appended to ``islands``: parts of their own; :func:`_splice_overlap`).

    Where an occluder pierces the receiver, its shadow (on one side of the piercing line) and
    the region it hides from the eye (on the other) both end on that line, between the same two
    piercing points: in exact coordinates two holes of a VISLIT fragment share an edge, which
    is no valid polygon (the snapped output kept a sliver of a grid unit between them). The
    union of the two is one ring: traverse the first up to the shared edge, the second from
    it, and make each end of the shared edge one vertex on the lines before and after it.
    """
    for a in range(len(rings) - 1, 0, -1):  # holes that cross themselves (rare)
        split = _split_self_overlap(rings[a], abc, g)
        if split is not None:
            rings[a], island, second = split
            if island is not None:
                islands.append(island)
            if second is not None:
                rings.append(second)
    changed = True
    while changed and len(rings) > 1:
        changed = False
        xs = [_exact(r, abc) for r in rings]
        for a in range(len(rings)):
            for b in range(a + 1, len(rings)):
                merged = _splice(rings[a], rings[b], xs[a], xs[b], abc, g)
                if merged is None and a > 0:  # two holes (ring 0 is the outer ring)
                    merged = _splice_overlap(rings[a], rings[b], xs[a], xs[b], abc, g)
                if merged is not None:
                    rings[a] = _collapse_concurrent(merged, abc, g)
                    del rings[b]
                    changed = True
                    break
            if changed:
                break
    return rings


def _overlapping_edges(xa, xb, la, lb, g):
    """(i, j) pairs of an edge xa[i] -> xa[i+1] (on line la[i]) and an edge xb[j] -> xb[j+1]
    (on lb[j]) that lie on nearly one line, antiparallel (each edge's ends within ``g`` of
    the other's line) and overlap by more than ``g`` along it."""
    xa1, xb1 = np.roll(xa, -1, axis=0), np.roll(xb, -1, axis=0)

    def dist(pts, lines):  # |a x + b y - c| of every point (n, 2) to every line (m, 3): (m, n)
        return np.abs(lines[:, :1] * pts[None, :, 0] + lines[:, 1:2] * pts[None, :, 1]
                      - lines[:, 2:])  # fmt: skip

    near = ((dist(xb, la) < g) & (dist(xb1, la) < g)
            & (dist(xa, lb).T < g) & (dist(xa1, lb).T < g))  # (na, nb)
    out = []
    for i, j in np.argwhere(near).tolist():
        da, db = xa1[i] - xa[i], xb1[j] - xb[j]
        len_a = float(np.hypot(*da))
        if len_a < g or float(np.dot(da, db)) >= 0.0:
            continue
        u = da / len_a
        t0, t1 = float(np.dot(xb[j] - xa[i], u)), float(np.dot(xb1[j] - xa[i], u))
        if min(len_a, max(t0, t1)) - max(0.0, min(t0, t1)) > g:
            out.append((i, j))
    return out


def _edge_lines(ring, abc) -> np.ndarray:
    return np.array([abc[v.lines[1]] for v in ring], dtype=np.float64)


def _cross_ends(ra, i, rb, j, abc, g):
    """The two vertices that end the stretch where edge i of ``ra`` and edge j of ``rb`` lie
    on nearly one line: (at rb[j+1]: ra's edge line and rb[j+1]'s next line; at ra[i+1]: rb's
    edge line and ra[i+1]'s next line), or None when either is no corner."""
    nb, na = len(rb), len(ra)
    at_b = _junction(abc, ra[i].lines[1], rb[(j + 1) % nb].lines[1], (rb[(j + 1) % nb],), g)
    at_a = _junction(abc, rb[j].lines[1], ra[(i + 1) % na].lines[1], (ra[(i + 1) % na],), g)
    if at_b.meeting is not Meeting.CORNER or at_a.meeting is not Meeting.CORNER:
        return None
    return at_b.vertex, at_a.vertex


def _exact(ring: list[RingVertex], abc) -> np.ndarray:
    """The exact positions (n, 2) of a ring's vertices: where their two lines meet."""
    return np.array([_meet(abc, *v.lines) for v in ring])


def _simple(ring, abc) -> bool:
    return len(ring) >= 3 and shapely.LinearRing(_exact(ring, abc)).is_simple


def _splice_overlap(ra, rb, xa, xb, abc, g):
    """Two holes that cross in exact coordinates along a stretch where an edge of each lies
    on nearly one line, antiparallel (:func:`_overlapping_edges`), joined into one; else None.

    Two occluders whose edges the eye sees along nearly one sight line (a lifted box's bottom
    edge and a floor box's top edge at the same y) hide floor regions that end on nearly
    coincident lines: the snapped holes are a grid unit apart, but with their exact vertices
    they can cross, overlapping by a sliver (1e-18 units²), which is no valid polygon. Their
    union: ra up to ra[i], a vertex where rb[j+1]'s next line leaves ra's line, rb from
    rb[j+2] up to rb[j], a vertex where ra[i+1]'s next line leaves rb's line. Only holes whose
    exact rings cross are joined (holes a sliver apart are a valid polygon), into a simple
    ring."""
    lo, hi = np.maximum(xa.min(0), xb.min(0)), np.minimum(xa.max(0), xb.max(0))
    if np.any(lo > hi + g):
        return None
    pairs = _overlapping_edges(xa, xb, _edge_lines(ra, abc), _edge_lines(rb, abc), g)
    if not pairs:
        return None
    if not shapely.LinearRing(xa).intersects(shapely.LinearRing(xb)):
        return None
    na, nb = len(ra), len(rb)
    for i, j in pairs:
        ends = _cross_ends(ra, i, rb, j, abc, g)
        if ends is None:
            continue
        ring = ([ra[(i + 1 + k) % na] for k in range(1, na)] + [ends[0]]
                + [rb[(j + 1 + k) % nb] for k in range(1, nb)] + [ends[1]])  # fmt: skip
        if _simple(ring, abc):
            return ring
    return None


def _split_self_overlap(ring, abc, g):
    """A hole ring that crosses itself in exact coordinates along a stretch where two of its
    edges lie on nearly one line, antiparallel: (the hole, an island or None, a second hole);
    else None.

    The snapped ring ran along both edges a grid unit apart, through a channel that joined
    the loop between them to the rest; in exact coordinates the channel closes. The ring
    splits there into two rings, each closed by a vertex where a nearly coincident edge's
    line meets the line after the other's end: the one of the hole's orientation stays a
    hole, the other, of the opposite orientation, is an island (a region inside the hole that
    belongs to the fragment: a part of its own) — or, of the hole's orientation too, a second
    hole."""
    x = _exact(ring, abc)
    lines = _edge_lines(ring, abc)
    pairs = [(i, j) for i, j in _overlapping_edges(x, x, lines, lines, g)
             if i < j and (j - i) % len(ring) not in (1, len(ring) - 1)]  # fmt: skip
    if not pairs or shapely.LinearRing(x).is_simple:
        return None
    n = len(ring)
    for i, j in pairs:
        ends = _cross_ends(ring, i, ring, j, abc, g)
        if ends is None:
            continue
        one = [ring[(j + 1 + k) % n] for k in range(1, (i - j) % n)] + [ends[0]]  # j+2 .. i
        two = [ring[(i + 1 + k) % n] for k in range(1, (j - i) % n)] + [ends[1]]  # i+2 .. j
        if not (_simple(one, abc) and _simple(two, abc)):
            continue
        # holes are clockwise (polygon_parts_many); a counter-clockwise loop is an island
        hole1, hole2 = (not shapely.is_ccw(shapely.LinearRing(_exact(r, abc))) for r in (one, two))
        if hole1 and hole2:
            return one, None, two
        if hole1:
            return one, two, None
        if hole2:
            return two, one, None
    return None


def _splice(ra, rb, xa, xb, abc, g):
    """``ra`` and ``rb`` joined across an edge ra[i] -> ra[i+1] equal to rb[j+1] -> rb[j]
    (exact positions within ``g``), or None."""
    lo, hi = np.maximum(xa.min(0), xb.min(0)), np.minimum(xa.max(0), xb.max(0))
    if np.any(lo > hi + g):
        return None
    na, nb = len(ra), len(rb)
    xa1, xb1 = np.roll(xa, -1, axis=0), np.roll(xb, -1, axis=0)
    d1 = np.hypot(*(xb[None, :, :] - xa1[:, None, :]).transpose(2, 0, 1))  # |B[j] - A[i+1]|
    d2 = np.hypot(*(xb1[None, :, :] - xa[:, None, :]).transpose(2, 0, 1))  # |B[j+1] - A[i]|
    long = np.hypot(*(xa1 - xa).T) >= g
    for i, j in np.argwhere((d1 < g) & (d2 < g) & long[:, None]):
        i, j = int(i), int(j)
        ai, ai1, bj, bj1 = ra[i], ra[(i + 1) % na], rb[j], rb[(j + 1) % nb]
        j1 = _junction(abc, ai.lines[0], bj1.lines[1], (ai, bj1), g)  # A[i] = B[j+1]
        j2 = _junction(abc, bj.lines[0], ai1.lines[1], (bj, ai1), g)  # B[j] = A[i+1]
        if Meeting.NO_CORNER in (j1.meeting, j2.meeting):
            continue
        path_a = [ra[(i + 2 + k) % na] for k in range(na - 2)]  # A[i+2] .. A[i-1]
        path_b = [rb[(j + 2 + k) % nb] for k in range(nb - 2)]  # B[j+2] .. B[j-1]
        ring = j2.vertices() + path_a + j1.vertices() + path_b
        if len(ring) >= 3:
            return ring
    return None


def _near(p, abc, seg, tol):
    """Whether points p (..., K, 2) are within ``tol`` of lines abc (K, 3) and ``2 tol`` of
    their segments seg (K, 2, 2); (..., K) booleans."""
    px, py = p[..., 0], p[..., 1]
    dline = np.abs(abc[:, 0] * px + abc[:, 1] * py - abc[:, 2])
    s0x, s0y = seg[:, 0, 0], seg[:, 0, 1]
    dx, dy = seg[:, 1, 0] - s0x, seg[:, 1, 1] - s0y
    dd = dx * dx + dy * dy
    t = np.clip(((px - s0x) * dx + (py - s0y) * dy) / np.where(dd > 0, dd, 1.0), 0.0, 1.0)
    dseg = np.hypot(px - s0x - t * dx, py - s0y - t * dy)
    return (dline <= tol) & (dseg <= 2.0 * tol)


# Lines are rows (a, b, c) of a list of Python floats below: the labeller reads them one at a
# time, where indexing a numpy array costs more than the arithmetic.
def _dist(abc_row, p) -> float:
    return abs(abc_row[0] * p[0] + abc_row[1] * p[1] - abc_row[2])


def _sin(abc, x, y) -> float:
    return abs(abc[x][0] * abc[y][1] - abc[x][1] * abc[y][0])


def _merge_collinear(runs: list[Run], xy, abc, tol, short, sets) -> list[Run]:
    """Merge neighbouring runs on coincident lines (collinear edges of different polygons,
    e.g. the shadows of two aligned box tops): the vertex between them is not a corner.

    Also merge runs on *parallel* lines less than ``short`` apart at their junction (a receiver
    edge and a shadow edge a few grid units from it): snap rounding turned the sub-grid step
    between them into one slanted edge, and the junction would be between parallel lines.

    The merged run gets one line set at both ends (:func:`_run_lines`), so that its two end
    vertices share a plane: two different planes can cut the receiver along one line (a box
    edge's shadow plane and the sight plane of the box's bottom edge; sight planes of collinear
    sub-edges of a subdivided face), and an edge must lie on a plane of both its vertices.
    """
    m = len(xy)
    # Pairs (runs[r-1], runs[r]) are tried in order r = 0, 1, ... (r = 0: the last and the
    # first run), and after a merge the scan starts again from r = 0. Whether a pair merges
    # depends on its two runs only, so the pairs before the merged run, unchanged, would fail
    # again: the scan resumes at the merged run's pair instead (the same merges in the same
    # order, without the quadratic re-scan), from r = 0 when the merged run is first or last.
    start = 0
    while len(runs) >= 2:
        merged = None
        for r in range(start, len(runs)):
            a, b = runs[r - 1], runs[r]
            if a is b:
                break
            pa, pb = xy[a.first], xy[(b.last + 1) % m]
            pj = xy[b.first]
            if len(a.lines) == 1 and len(b.lines) == 1:  # most runs: one pair, no generator
                (x,), (y,) = a.lines, b.lines
                # _dist and _sin written out (the same arithmetic): this test runs for
                # every junction of every ring
                (ax, bx, cx), (ay, by, cy) = abc[x], abc[y]
                hit = ((abs(ax * pb[0] + bx * pb[1] - cx) <= tol
                        and abs(ay * pa[0] + by * pa[1] - cy) <= tol)
                       or (abs(ax * by - bx * ay) < PARALLEL
                           and abs(ax * pj[0] + bx * pj[1] - cx)
                           + abs(ay * pj[0] + by * pj[1] - cy) <= short))
            else:
                hit = _any_collinear(a.lines, b.lines, pa, pb, pj, abc, tol, short)
            if hit and _real_step(a, b, xy, abc, tol, sets):
                hit = False
            if hit:
                one = _run_lines(a.lines | b.lines, pa, pb, abc, tol)
                runs[r - 1] = Run(one, a.first, b.last)
                del runs[r]
                merged = r
                break
        if merged is None:
            break
        at = (merged - 1) % len(runs)  # where the merged run now is
        start = 0 if at in (0, len(runs) - 1) else at
    return runs


def _any_collinear(xs, ys, pa, pb, pj, abc, tol, short) -> bool:
    """:func:`_merge_collinear`'s test of two runs on several lines: whether some line x of
    ``xs`` and y of ``ys`` are one line at the runs' far ends ``pb`` and ``pa``, or nearly
    parallel lines through the junction ``pj`` (``_dist`` and ``_sin`` written out, the same
    arithmetic; a line's distances to ``pb`` and ``pj`` made once)."""
    for x in xs:
        ax, bx, cx = abc[x]
        dxb = abs(ax * pb[0] + bx * pb[1] - cx)
        dxj = abs(ax * pj[0] + bx * pj[1] - cx)
        for y in ys:
            ay, by, cy = abc[y]
            if ((dxb <= tol and abs(ay * pa[0] + by * pa[1] - cy) <= tol)
                    or (abs(ax * by - bx * ay) < PARALLEL
                        and dxj + abs(ay * pj[0] + by * pj[1] - cy) <= short)):
                return True
    return False


def _real_step(a: Run, b: Run, xy, abc, tol, sets) -> bool:
    """Whether runs ``a`` and ``b``, on parallel lines at least a grid unit (``tol / 4``)
    apart, are joined by a real step: a short edge between them on a line crossing both
    (:func:`_step_through`), not the slanted edge snap rounding makes of a sub-grid step."""
    m = len(xy)
    if (a.last + 1) % m == b.first:
        return False
    pj = xy[b.first]
    if min(_dist(abc[x], pj) + _dist(abc[y], pj) for x in a.lines for y in b.lines) < tol / 4:
        return False
    lines = _between(sets, a.last, b.first, m)
    return _step_through(a.lines, b.lines, lines, xy[(a.last + 1) % m], pj, abc, tol,
                         0.0) is not None  # fmt: skip


def _run_lines(cands, p0, p1, abc, tol) -> frozenset:
    """The lines of a merged run from p0 to p1: those within ``tol`` of both ends, else the
    single line nearest to both (parallel runs ``short`` apart; the vertex check allows it)."""
    both = frozenset(x for x in cands if _dist(abc[x], p0) <= tol and _dist(abc[x], p1) <= tol)
    if both:
        return both
    return frozenset([min(sorted(cands), key=lambda x: max(_dist(abc[x], p0), _dist(abc[x], p1)))])


def _meet_xy(abc, x, y) -> tuple[float, float]:
    """Where lines x and y meet (2D); the caller ensures they are not parallel."""
    (a1, b1, c1), (a2, b2, c2) = abc[x], abc[y]
    det = a1 * b2 - a2 * b1
    return (c1 * b2 - c2 * b1) / det, (a1 * c2 - a2 * c1) / det


def _meet(abc, x, y) -> np.ndarray:
    """:func:`_meet_xy` as an array (2,)."""
    return np.array(_meet_xy(abc, x, y))


# a merged vertex's lines must be at least this far from parallel (|sin|), else keep the run
CONCURRENT_SIN = 1e-6


def _collapse_concurrent(ring: list[RingVertex], abc, g: float) -> list[RingVertex]:
    """Drop runs whose exact length is below one grid unit ``g``: three concurrent lines.

    Where an occluder edge pierces the receiver, the occluder's own plane, the edge's shadow
    plane and its sight plane all cut the receiver through one point (they share the edge), for
    every light and eye. Snap rounding can leave a run of a few grid units on the middle line
    between the other two; its exact length is zero (to rounding), and the two vertices computed
    from different plane pairs differ by rounding in an arbitrary direction, which can fold the
    ring (a self-intersecting projected fragment). The run is replaced by one vertex on the
    lines before and after it, so that consecutive vertices still share a plane.
    """
    changed = True
    while changed and len(ring) > 3:
        changed = False
        at = [_meet_xy(abc, *v.lines) for v in ring]
        for k in range(len(ring)):
            j = (k + 1) % len(ring)
            (p, _), (_, q) = ring[k].lines, ring[j].lines
            dx, dy = at[k][0] - at[j][0], at[k][1] - at[j][1]
            # hypot(dx, dy) >= max(|dx|, |dy|) (a faithful hypot of a value at least that
            # double): np.hypot only where the run may be that short
            if p == q or abs(dx) >= g or abs(dy) >= g or np.hypot(dx, dy) >= g:
                continue
            merged = _junction(abc, p, q, (ring[k], ring[j]), g)
            if merged.meeting is not Meeting.CORNER:
                continue
            ring = [merged.vertex if i == k else v for i, v in enumerate(ring) if i != j]
            changed = True
            break
    return ring


def _runs(order: list[int], sets: list[frozenset]) -> list[Run]:
    """The runs of consecutive edges (in ``order``) that share a line."""
    runs = []
    cur, first = sets[order[0]], order[0]
    last = first
    for k in order[1:]:
        nxt = cur & sets[k]
        if nxt:
            cur, last = nxt, k
        else:
            runs.append(Run(cur, first, last))
            cur, first, last = sets[k], k, k
    runs.append(Run(cur, first, last))
    return runs


def _best_pair(sa: frozenset, sb: frozenset, abc) -> tuple[float, tuple[int, int]]:
    """(|sin|, (a, b)): the best-conditioned pair of a line of ``sa`` and one of ``sb``;
    among pairs within 2x of the best, the first in creation order, so that a small parameter
    change does not flip the choice (stable signature)."""
    if len(sa) == 1 and len(sb) == 1:  # most vertices: one line on either side
        (a,), (b,) = sa, sb
        return abs(abc[a][0] * abc[b][1] - abc[a][1] * abc[b][0]), (a, b)
    pairs = [(abs(abc[a][0] * abc[b][1] - abc[a][1] * abc[b][0]), a, b)
             for a in sorted(sa) for b in sorted(sb)]
    top = max(p[0] for p in pairs)
    bs, ba, bb = min((p for p in pairs if p[0] >= 0.5 * top), key=lambda p: (p[1], p[2]))
    return bs, (ba, bb)


def _between(sets: list[frozenset], la: int, fb: int, m: int) -> frozenset:
    """The lines of the short (dropped) edges after edge ``la`` and before edge ``fb``."""
    out: frozenset = frozenset()
    k = (la + 1) % m
    while k != fb:
        out |= sets[k]
        k = (k + 1) % m
    return out


def _far_corner(abc, pair: tuple[int, int], sin: float, pos, tol: float) -> bool:
    """Whether the lines of ``pair`` meet too far from the snapped junction ``pos`` to be its
    corner: nearly parallel (|sin| < CONCURRENT_SIN), or meeting more than 16 ``tol`` away
    (a snapped corner is within ``tol`` of both lines: of its meeting point, ~tol / |sin|)."""
    if sin < CONCURRENT_SIN:
        return True
    x, y = _meet_xy(abc, *pair)
    return np.hypot(x - pos[0], y - pos[1]) > 16.0 * tol


def _step_through(sa, sb, lines, p_end, p_start, abc, tol, sin) -> list[RingVertex] | None:
    """Two vertices for a junction between runs (``sa``, ``sb``) whose best pair of lines,
    of |sin| ``sin``, meets far from it (:func:`_far_corner`), that the short edges between
    them turn across; else None.

    Short edges are dropped as snap-rounding artefacts where lines meet, but where the runs'
    own lines do not meet at the junction a short edge can be real: the shadow of a wall the
    sun grazes steps a few grid units sideways to another nearly parallel shadow line, whose
    meeting point with the first line is far away (tenths of a unit); or three shadow lines
    meet at one point, and the snapped ring leaves it along the middle one and comes back
    along a short edge on a fourth line. The junction is then two corners, on a line ``c`` of
    the short edges that crosses both runs better than they cross each other: (a, c) at the
    end of the first run (``p_end``) and (c, b) at the start of the next (``p_start``), each
    within the vertex check's distance of where its lines meet. Among such lines, the
    best-conditioned (the largest smaller |sin|; within 2x of it, the first in creation order,
    as _best_pair)."""
    found = []
    for c in sorted(lines - sa - sb):
        s1, (a, _) = _best_pair(sa, frozenset([c]), abc)
        s2, (_, b) = _best_pair(frozenset([c]), sb, abc)
        if min(s1, s2) < CONCURRENT_SIN or min(s1, s2) <= sin:
            continue
        x1, x2 = _meet_xy(abc, a, c), _meet_xy(abc, c, b)
        if (np.hypot(x1[0] - p_end[0], x1[1] - p_end[1]) > 6.0 * tol / s1 + 2.0 * tol
                or np.hypot(x2[0] - p_start[0], x2[1] - p_start[1]) > 6.0 * tol / s2 + 2.0 * tol
                # a step shorter than a grid unit is no step: a, b and c meet at one point
                # (the step's two corners would be one point with two labels)
                or np.hypot(x1[0] - x2[0], x1[1] - x2[1]) < 0.25 * tol):
            continue
        found.append((min(s1, s2), c, (a, s1), (b, s2)))
    if not found:
        return None
    top = max(f[0] for f in found)
    _, c, (a, s1), (b, s2) = next(f for f in found if f[0] >= 0.5 * top)
    return [RingVertex((a, c), (float(p_end[0]), float(p_end[1])), s1),
            RingVertex((c, b), (float(p_start[0]), float(p_start[1])), s2)]


def _label_ring(xy, sets, lens, short, tol, abc, specs, where) -> list[RingVertex] | None:
    """One ring's vertices from its snapped points ``xy`` (m lists [x, y]), the line set of
    each edge and the edge lengths (m floats); None when the ring collapses under the grid."""
    m = len(xy)
    keep = [k for k in range(m) if lens[k] >= short]
    if len(keep) < 3:
        return None
    for k in keep:
        if not sets[k]:
            raise TopologyError(
                f"{where}: output edge {xy[k]} -> {xy[(k + 1) % m]} "
                f"(length {lens[k]:.3g}) lies on no candidate line"
            )
    L = len(keep)
    # junction position between long edge keep[j-1] and keep[j]: middle of collapsed chain
    start = None
    for j in range(L):
        if not (sets[keep[j - 1]] & sets[keep[j]]):
            start = j
            break
    if start is None:
        return None  # all edges on one line: a degenerate sliver
    runs = _merge_collinear(_runs(keep[start:] + keep[:start], sets), xy, abc, tol, short, sets)
    if len(runs) < 3:
        return None
    ring = []
    for r in range(len(runs)):
        sa, la = runs[r - 1].lines, runs[r - 1].last
        sb, fb = runs[r].lines, runs[r].first
        # snapped junction: from the end of edge la to the start of edge fb (short edges between)
        p_end = xy[(la + 1) % m]
        p_start = xy[fb]
        # 0.5 (p_end + p_start), coordinate by coordinate: the numbers numpy's would give
        pos = (0.5 * (p_end[0] + p_start[0]), 0.5 * (p_end[1] + p_start[1]))
        bs, best = _best_pair(sa, sb, abc)
        if (la + 1) % m != fb and _far_corner(abc, best, bs, pos, tol):
            step = _step_through(sa, sb, _between(sets, la, fb, m), p_end, p_start, abc, tol, bs)
            if step is not None:
                ring += step
                continue
        if bs < 1e-12:
            raise TopologyError(
                f"{where}: vertex near {list(pos)} is between parallel lines "
                f"{specs[best[0]]} and {specs[best[1]]}"
            )
        ring.append(RingVertex(best, pos, bs))
    return _collapse_concurrent(ring, abc, short / 8.0)  # keeps at least 3 vertices
