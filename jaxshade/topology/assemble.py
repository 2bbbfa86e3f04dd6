"""Labelled fragments to a :class:`~jaxshade.topology.types.Topology`, verified vertex by vertex.

Every vertex is recomputed in 3D from its three planes and must lie within
24 g / |sin| + 8 g (+ 1e-12 × the scene diagonal) of the clipper's snapped corner, else
:class:`TopologyError` (never a silent fallback).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..scene.model import Scene
from .labels import LabelledVertex
from .plane_table import PlaneTable
from .polygon_data import PolyData
from .recompute import plane_equations, solve_vertices
from .types import Topology, TopologyError


@dataclass(frozen=True, eq=False)
class Fragment:
    """One fragment before assembly: receiver polygon, kind (LIT, VISIBLE, VISLIT), light
    (-1 for VISIBLE), its rings of labelled vertices (outer first) and the receiver's grid."""

    polygon: int
    kind: int
    light: int
    rings: list[list[LabelledVertex]]
    grid: float


def assemble(scene: Scene, pd: PolyData, planes: PlaneTable, receiver_plane: np.ndarray,
             frags: list[Fragment], near: float) -> Topology:
    """Intern every vertex's planes, recompute and check the vertices, build the Topology."""
    fpoly, fkind, flight, frs, rs = [], [], [], [0], [0]
    specs, owner, xys, given, grid, sins = [], [], [], {}, [], []
    for fr in frags:
        i = fr.polygon
        fpoly.append(i)
        fkind.append(fr.kind)
        flight.append(fr.light)
        for ring in fr.rings:
            for vert in ring:
                specs.extend(vert.planes)
                # a reused LIT vertex carries its 3D snapped point (no round trip through 2D)
                if vert.snapped is not None:
                    given[len(owner)] = vert.snapped
                owner.append(i)
                xys.append(vert.position)
                grid.append(fr.grid)
                sins.append(vert.sin)
            rs.append(rs[-1] + len(ring))
        frs.append(frs[-1] + len(fr.rings))
    owner = np.asarray(owner, dtype=np.int64)
    xy = np.asarray(xys, dtype=np.float64).reshape(-1, 2)
    snapped = pd.c[owner] + xy[:, :1] * pd.u[owner] + xy[:, 1:] * pd.v[owner]
    for k, p in given.items():
        snapped[k] = p
    # interned in vertex order, each vertex's two planes in order, as one at a time
    pq = np.asarray(planes.intern_many(specs), dtype=np.int64).reshape(-1, 2)
    table = planes.table()
    vp = np.column_stack([np.asarray(receiver_plane, dtype=np.int64)[owner], pq]).reshape(-1, 3)
    grid = np.asarray(grid, dtype=np.float64)
    origin = pd.bbox_center
    m, q = plane_equations(table, scene, origin=origin)
    xyz, det = solve_vertices(m, q, vp, origin)
    _check_vertices(xyz, snapped, grid, np.asarray(sins), vp, rs, table, pd.diag)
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


def _check_vertices(xyz, snapped, grid, sins, vp, rs, table, diag: float) -> None:
    """TopologyError naming the first vertex farther from its snapped corner than allowed."""
    # snapped vertex within a few grid units of both lines -> within ~tol / sin of the corner
    lim = 24.0 * grid / np.maximum(sins, 1e-300) + 8.0 * grid + 1e-12 * diag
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
