"""Flat numpy view of a scene's polygons (:class:`PolyData`), built once per clipper run.

Every polygon gets its unit front normal ``n``, plane offset ``o`` (n·x = o), centroid ``c``
(mean of the outer ring, as :func:`jaxshade.scene.polygon_plane`), and an orthonormal frame
(u, v) with u × v = n, so that counter-clockwise in (u, v) is counter-clockwise seen from the
front. Local 2D coordinates are taken about ``c``: keeping the origin on the polygon is what
makes the 1e6-offset scenes exact to the last bits.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely
from jaxtyping import Bool, Float, Int

from ..scene import Scene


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
    u /= np.linalg.norm(u)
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
    # object index of each polygon (the planes' provenance, see plane_table.py)
    poly_obj: Int[np.ndarray, " N"] | None = None

    @property
    def n_polygons(self) -> int:
        return int(self.n.shape[0])


def _plane_frame(vertices: np.ndarray):
    """(n, c, u, v) of a polygon's outer ring (k, 3): Newell normal, centroid, frame."""
    r0 = vertices - vertices[0]
    n = cross(r0, np.roll(r0, -1, axis=0)).sum(axis=0)
    n = n / np.linalg.norm(n)
    u, v = frame_of(n)
    return n, vertices.mean(axis=0), u, v


def poly_data(scene: Scene) -> PolyData:
    """The scene's polygons (``Scene.flat_polygons`` order) as a :class:`PolyData`."""
    flat = scene.flat_polygons()
    if not flat:
        raise ValueError("the scene has no polygons")
    frames = [_plane_frame(poly.vertices) for _, _, poly, _ in flat]
    rings = [[np.asarray(r, dtype=np.float64) for r in poly.rings] for _, _, poly, _ in flat]
    verts, vpoly, vstart, ea, eb, epoly, estart = [], [], [0], [], [], [], [0]
    own2d = []
    nv = 0
    for gi, ((_, c, u, v), rr) in enumerate(zip(frames, rings, strict=True)):
        loc = []
        for r in rr:
            k = r.shape[0]
            idx = nv + np.arange(k)
            ea.append(idx)
            eb.append(nv + (np.arange(k) + 1) % k)
            epoly.append(np.full(k, gi))
            verts.append(r)
            vpoly.append(np.full(k, gi))
            nv += k
            d = r - c
            loc.append(np.stack([d @ u, d @ v], axis=1))
        own2d.append(shapely.Polygon(loc[0], loc[1:]))
        vstart.append(nv)
        estart.append(nv)
    ns, cs, us, vs = ([f[m] for f in frames] for m in range(4))
    vert = np.concatenate(verts)
    vert_poly = np.concatenate(vpoly)
    poly_vstart = np.asarray(vstart)
    lo = np.minimum.reduceat(vert, poly_vstart[:-1], axis=0)
    hi = np.maximum.reduceat(vert, poly_vstart[:-1], axis=0)
    glo, ghi = lo.min(axis=0), hi.max(axis=0)
    return PolyData(
        n=np.asarray(ns),
        o=np.asarray([float(n @ c) for n, c in zip(ns, cs, strict=True)]),
        c=np.asarray(cs),
        u=np.asarray(us),
        v=np.asarray(vs),
        two_sided=np.asarray([bool(poly.two_sided) for _, _, poly, _ in flat]),
        rings=rings,
        vert=vert,
        vert_poly=vert_poly,
        poly_vstart=poly_vstart,
        edge_a=np.concatenate(ea),
        edge_b=np.concatenate(eb),
        edge_poly=np.concatenate(epoly),
        poly_estart=np.asarray(estart),
        poly_nrings=np.asarray([len(r) for r in rings]),
        lo=lo,
        hi=hi,
        diag=float(np.linalg.norm(ghi - glo)),
        bbox_center=0.5 * (glo + ghi),
        own2d=own2d,
        poly_obj=np.asarray([oi for oi, _, _, _ in flat], dtype=np.int64),
    )
