"""Flat numpy view of a scene's polygons (:class:`PolyData`), built once per clipper run.

Every polygon gets its unit front normal ``n``, plane offset ``o`` (n·x = o), centroid ``c``
(mean of the outer ring, as :func:`jaxshade.scene.polygon_plane`), and an orthonormal frame
(u, v) with u × v = n, so that counter-clockwise in (u, v) is counter-clockwise seen from the
front. Local 2D coordinates are taken about ``c``: keeping the origin on the polygon is what
makes the 1e6-offset scenes exact to the last bits.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import shapely

from ..scene.model import Scene, newell_normals, norm3, ring_means, row_dots, row_norms

if TYPE_CHECKING:  # annotations only: strings, never evaluated (__future__)
    from jaxtyping import Bool, Float, Int


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """np.cross for (..., 3) arrays without its axis bookkeeping (hot path on tiny arrays)."""
    a, b = np.asarray(a), np.asarray(b)
    ax, ay, az = a[..., 0], a[..., 1], a[..., 2]
    bx, by, bz = b[..., 0], b[..., 1], b[..., 2]
    out = np.empty(np.broadcast_shapes(a.shape, b.shape), dtype=np.result_type(a, b))
    np.subtract(ay * bz, az * by, out=out[..., 0])
    np.subtract(az * bx, ax * bz, out=out[..., 1])
    np.subtract(ax * by, ay * bx, out=out[..., 2])
    return out


def frame_of(n: Float[np.ndarray, "3"]) -> tuple[np.ndarray, np.ndarray]:
    """An orthonormal (u, v) with u × v = n, for a unit normal n."""
    axis = np.zeros(3)
    axis[int(np.argmin(np.abs(n)))] = 1.0
    u = cross(axis, n)
    u /= norm3(u)
    return u, cross(n, u)


@dataclass(frozen=True, eq=False)
class PolyData:
    n: Float[np.ndarray, "N 3"]
    o: Float[np.ndarray, " N"]
    c: Float[np.ndarray, "N 3"]
    u: Float[np.ndarray, "N 3"]
    v: Float[np.ndarray, "N 3"]
    two_sided: Bool[np.ndarray, " N"]
    rings: list[list[np.ndarray]]  # per polygon: outer ring first, then holes, each (k, 3)
    vert: Float[np.ndarray, "M 3"]  # every ring vertex of every polygon
    vert_poly: Int[np.ndarray, " M"]
    poly_vstart: Int[np.ndarray, " N+1"]
    edge_a: Int[np.ndarray, " E"]  # vertex index of each ring edge's start
    edge_b: Int[np.ndarray, " E"]  # ... and end (the next vertex of the same ring)
    edge_poly: Int[np.ndarray, " E"]
    poly_estart: Int[np.ndarray, " N+1"]
    poly_nrings: Int[np.ndarray, " N"]
    lo: Float[np.ndarray, "N 3"]
    hi: Float[np.ndarray, "N 3"]
    diag: float
    bbox_center: Float[np.ndarray, "3"]
    own2d: list  # per polygon: shapely Polygon in its own (u, v) frame about c
    # per polygon: own2d's bounds (x0, y0, x1, y1), the floats ``own2d[i].bounds`` gives
    own_bounds: list[tuple[float, float, float, float]]
    own_box: Float[np.ndarray, "N 4"]  # the same numbers as one array (for many rows at once)
    # object index of each polygon (the planes' provenance, see plane_table.py)
    poly_obj: Int[np.ndarray, " N"] | None = None

    @property
    def n_polygons(self) -> int:
        return int(self.n.shape[0])


def _plane_frames(outer: list[np.ndarray]):
    """(n, c, u, v), each (N, 3), of the polygons' outer rings (each (k, 3)): the Newell
    normal (:func:`~jaxshade.scene.newell_normals`, batched), the centroid, the frame of
    :func:`frame_of` for all polygons at once — bit-identical to ``scene.polygon_plane``."""
    n = newell_normals(outer)
    n /= row_norms(n)[:, None]
    c = ring_means(outer)  # as polygon_plane: numpy's own mean, bit for bit
    axis = np.zeros_like(n)
    axis[np.arange(n.shape[0]), np.argmin(np.abs(n), axis=1)] = 1.0
    u = cross(axis, n)
    u /= row_norms(u)[:, None]
    return n, c, u, cross(n, u)


def poly_data(scene: Scene) -> PolyData:
    """The scene's polygons (``Scene.flat_polygons`` order) as a :class:`PolyData`."""
    flat = scene.flat_polygons()
    if not flat:
        raise ValueError("the scene has no polygons")
    rings = [[np.asarray(r, dtype=np.float64) for r in poly.rings] for _, _, poly, _ in flat]
    n, c, u, v = _plane_frames([rr[0] for rr in rings])
    nrings = np.asarray([len(rr) for rr in rings])
    ring_len = np.asarray([r.shape[0] for rr in rings for r in rr])
    ring_poly = np.repeat(np.arange(len(rings)), nrings)
    vert = np.concatenate([r for rr in rings for r in rr])
    vert_ring = np.repeat(np.arange(ring_len.size), ring_len)
    vert_poly = ring_poly[vert_ring]
    ring_start = np.concatenate([[0], np.cumsum(ring_len)[:-1]])
    # edges: each ring vertex to the next one of the same ring
    edge_b = np.arange(vert.shape[0]) + 1
    edge_b[ring_start + ring_len - 1] = ring_start
    poly_vstart = np.concatenate([[0], np.cumsum(np.bincount(vert_poly, minlength=len(rings)))])
    # local 2D coordinates about each polygon's centroid, then the polygons in one GEOS call
    d = vert - c[vert_poly]
    loc = np.stack([np.einsum("ij,ij->i", d, u[vert_poly]),
                    np.einsum("ij,ij->i", d, v[vert_poly])], axis=1)  # fmt: skip
    own2d = shapely.polygons(shapely.linearrings(loc, indices=vert_ring),
                             indices=ring_poly)  # fmt: skip
    own_box = shapely.bounds(own2d)
    own_bounds = [tuple(b) for b in own_box.tolist()]
    own2d = own2d.tolist()
    lo = np.minimum.reduceat(vert, poly_vstart[:-1], axis=0)
    hi = np.maximum.reduceat(vert, poly_vstart[:-1], axis=0)
    glo, ghi = lo.min(axis=0), hi.max(axis=0)
    return PolyData(
        n=n,
        o=row_dots(n, c),  # as polygon_plane
        c=c,
        u=u,
        v=v,
        two_sided=np.asarray([bool(poly.two_sided) for _, _, poly, _ in flat]),
        rings=rings,
        vert=vert,
        vert_poly=vert_poly,
        poly_vstart=poly_vstart,
        edge_a=np.arange(vert.shape[0]),
        edge_b=edge_b,
        edge_poly=vert_poly,
        poly_estart=poly_vstart,
        poly_nrings=nrings,
        lo=lo,
        hi=hi,
        diag=float(np.linalg.norm(ghi - glo)),
        bbox_center=0.5 * (glo + ghi),
        own2d=own2d,
        own_bounds=own_bounds,
        own_box=own_box,
        poly_obj=np.asarray([oi for oi, _, _, _ in flat], dtype=np.int64),
    )
