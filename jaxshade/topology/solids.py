"""Closed solids among a scene's polygons, for the sun-study signature (:mod:`.arrangement`).

A ray from a point outside a closed surface that meets it enters it first, through a face whose
outward normal points away from the ray. Toward the sun, that is a face turned away from the
sun. So seen from outside, the shadow of a closed solid is the shadow of its faces turned away
from the sun: its faces turned toward the sun can be left out of a receiver's arrangement (they
change where the shadows' inner edges cross, never the lit region).

A *solid* here is a set of polygons (across objects: an EnergyPlus zone is one object per
surface) whose ring edges pair up exactly -- every edge, by its two end points (equal to 1e-9
of the scene diagonal), is run once each way -- or whose only unpaired edges lie in one
horizontal plane at the solid's lowest height (a block standing on the ground, without its
floor): rays toward a sun above the horizon from points no lower than that plane rise and never
pass through the opening. Windows count as faces (their edges pair with the holes they fill);
a door on the floor line notches its wall, leaving edges at floor level that do not pair: they
lie in that lowest plane, so the zone counts as open there, which it may be for the argument.
Anything else unpaired (an edge used three times, a seam higher up) and the set is no solid:
nothing is left out.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .polygon_data import PolyData

if TYPE_CHECKING:  # annotations only: strings, never evaluated (__future__)
    from jaxtyping import Float, Int


@dataclass(frozen=True, eq=False)
class Solids:
    """Per polygon: ``solid`` its solid's index (−1 for none) and ``outward`` its outward unit
    normal (zeros for none). Per solid: ``lo``, ``hi`` its bounding box, ``floor`` the height
    of its open bottom (NaN when closed), ``faces`` its polygons."""

    solid: Int[np.ndarray, " N"]
    outward: Float[np.ndarray, "N 3"]
    lo: Float[np.ndarray, "C 3"]
    hi: Float[np.ndarray, "C 3"]
    floor: Float[np.ndarray, " C"]
    faces: list[Int[np.ndarray, " k"]]

    def may_leave_out(self, pd: PolyData, i: int, sgn: int) -> Int[np.ndarray, " k"]:
        """The solids whose sun-turned faces receiver ``i`` lit from side ``sgn`` may leave
        out: those it is a face of, lit from outside, and those it lies wholly outside the
        bounding box of; for an open solid, only if no vertex of ``i`` is below its
        opening."""
        out = []
        ring = pd.vert[pd.poly_vstart[i] : pd.poly_vstart[i + 1]]
        tol = 1e-9 * pd.diag
        for c in range(self.lo.shape[0]):
            if not np.isnan(self.floor[c]) and ring[:, 2].min() < self.floor[c] - tol:
                continue
            if self.solid[i] == c:
                if np.dot(self.outward[i], sgn * pd.n[i]) > 0:
                    out.append(c)
                continue
            apart = np.any((ring.min(axis=0) > self.hi[c] + tol)
                           | (ring.max(axis=0) < self.lo[c] - tol))
            if apart:
                out.append(c)
        return np.asarray(out, dtype=np.int64)


def closed_solids(pd: PolyData) -> Solids:
    """The scene's solids (see the module's docstring), with outward normals from the sign of
    each one's volume (faces' front normals all out, or all in)."""
    keys, edges = _edge_keys(pd)
    parent = np.arange(pd.n_polygons)

    def find(a):
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    for (_, _), uses in edges.items():
        if len(uses) == 2 and uses[0][1] != uses[1][1]:
            ra, rb = find(uses[0][0]), find(uses[1][0])
            if ra != rb:
                parent[ra] = rb
    root = np.array([find(a) for a in range(pd.n_polygons)])
    solid = np.full(pd.n_polygons, -1, np.int64)
    outward = np.zeros((pd.n_polygons, 3))
    los, his, floors, faces = [], [], [], []
    for r in np.unique(root):
        members = np.flatnonzero(root == r)
        if members.size < 3:
            continue
        got = _solid(pd, members, keys, edges)
        if got is None:
            continue
        sign, floor = got
        c = len(faces)
        solid[members] = c
        outward[members] = sign * pd.n[members]
        los.append(pd.lo[members].min(axis=0))
        his.append(pd.hi[members].max(axis=0))
        floors.append(floor)
        faces.append(members)
    return Solids(solid=solid, outward=outward, lo=np.asarray(los).reshape(-1, 3),
                  hi=np.asarray(his).reshape(-1, 3), floor=np.asarray(floors, dtype=float),
                  faces=faces)


def _edge_keys(pd: PolyData):
    """Per ring edge (in pd's edge order) its undirected key, and per key the (polygon,
    direction) of each use: +1 run from the smaller end point's key to the larger, −1 back.
    A point's key is its coordinates on a grid of 1e-9 × the scene diagonal (a window and
    the hole it fills may differ in the last bits); points that round apart make no pair
    (then no solid: nothing is left out)."""
    q = np.round((pd.vert - pd.bbox_center) / (1e-9 * pd.diag)).astype(np.int64)
    pts = [q[k].tobytes() for k in range(q.shape[0])]
    keys = []
    edges: dict[tuple[bytes, bytes], list[tuple[int, int]]] = {}
    for e in range(pd.edge_a.size):
        a, b = pts[int(pd.edge_a[e])], pts[int(pd.edge_b[e])]
        key, way = ((a, b), 1) if a < b else ((b, a), -1)
        keys.append(key)
        edges.setdefault(key, []).append((int(pd.edge_poly[e]), way))
    return keys, edges


def _solid(pd: PolyData, members: np.ndarray, keys, edges) -> tuple[float, float] | None:
    """(outward sign of the front normals, open bottom's height or NaN) of the polygons
    ``members`` when they form a solid, else None."""
    mine = set(members.tolist())
    open_z = []
    for p in members.tolist():
        for e in range(int(pd.poly_estart[p]), int(pd.poly_estart[p + 1])):
            uses = [u for u in edges[keys[e]] if u[0] in mine]
            if len(uses) == 2 and uses[0][1] != uses[1][1]:
                continue
            if len(uses) != 1:
                return None
            open_z += [pd.vert[int(pd.edge_a[e]), 2], pd.vert[int(pd.edge_b[e]), 2]]
    z0 = float(pd.lo[members, 2].min())
    tol = 1e-9 * pd.diag
    floor = float("nan")
    if open_z:
        if np.max(np.abs(np.asarray(open_z) - z0)) > tol:
            return None
        floor = z0
    # six times the volume (the open bottom at height z0 adds nothing about that height)
    vol = 0.0
    base = np.array([0.0, 0.0, z0])
    for p in members.tolist():
        for ring in pd.rings[p]:
            r = ring - base
            vol += float(np.dot(np.cross(r, np.roll(r, -1, axis=0)).sum(axis=0), r[0]))
    if not abs(vol) > 1e-9 * pd.diag ** 3:
        return None
    return (1.0 if vol > 0 else -1.0), floor
