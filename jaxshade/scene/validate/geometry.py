"""Pass 2, geometry: one function per polygon rule, run over all polygons of a scene.

In order (the first broken rule is reported): finite coordinates, no repeated consecutive
vertices, non-zero area, planar outer ring, holes in the polygon's plane, simple rings, holes
inside the outer ring and not overlapping, and uv maps that are non-degenerate and affine.
Geometric tests are vectorised with numpy over rings or polygons of equal vertex count;
simplicity uses shapely on each ring projected to its plane.

Tolerances: lengths use ``REL_TOL × scene bounding-box diagonal``; uv residuals use
``REL_TOL × the polygon's uv bounding-box diagonal``. Nothing is repaired here.
"""

from __future__ import annotations

import dataclasses
from collections import defaultdict

import numpy as np
import shapely

from ..model import Polygon, SceneError
from . import limits
from .messages import fail, g3
from .planes import Frames, RingFits, Rings


@dataclasses.dataclass(frozen=True)
class Polys:
    """The polygons under test, with the names messages give them.

    ``polys[i]`` is the polygon, ``where[i]`` its ``object 'name' polygon k``; ``src`` the file.
    """

    polys: list[Polygon]
    where: list[str]
    src: str

    def fail(self, i: int, message: str) -> SceneError:
        return fail(self.src, self.where[i], message)


def check_geometry(
    polys: list[tuple[str, int, Polygon]], src: str, emitters: list[tuple[int, Polygon]] = ()
) -> None:
    """Run every geometric rule on ``(object name, polygon index, polygon)`` triples, and on
    the rings of area lights, ``(light index, the emitter as a Polygon)``: an emitter is a
    polygon to every rule (planar, simple, non-zero area, holes inside), named ``light k``."""
    P = Polys([p for _, _, p in polys] + [p for _, p in emitters],
              [f"object {n!r} polygon {pi}" for n, pi, _ in polys]
              + [f"light {k}" for k, _ in emitters], src)  # fmt: skip
    rings = Rings(P.polys)
    coordinates_finite(P, rings)
    lo, hi = rings.pts.min(axis=0), rings.pts.max(axis=0)
    tol = limits.REL_TOL * float(np.linalg.norm(hi - lo))
    no_repeated_vertices(P, rings, tol)
    newell = rings.newell()
    fits = RingFits.of(rings, newell)
    nonzero_area(P, rings, fits, newell, tol)
    outer = np.nonzero(rings.k == 0)[0]  # outer rings come in polygon order
    planar(P, outer, fits, tol)
    frames = Frames.of(fits.normal[outer], fits.centre[outer])
    holes_in_plane(P, rings, frames, tol)
    simple_rings(P, frames)
    for i, p in enumerate(P.polys):
        if p.holes:
            holes_valid(P, i, frames, tol)
    uv_affine(P, frames)


def coordinates_finite(P: Polys, rings: Rings) -> None:
    """Finite, and not so large (``limits.MAX_COORD``) that float64 geometry loses precision."""
    for bad, what in (
        (~np.isfinite(rings.pts), "is {x!r}, not finite"),
        (np.abs(rings.pts) > limits.MAX_COORD, f"is beyond ±{limits.MAX_COORD:g}: {{x:.6g}}"),
    ):
        if bad.any():
            j, c = (int(t) for t in np.argwhere(bad)[0])
            r = int(rings.ring_of[j])
            ring = "vertex" if rings.k[r] == 0 else f"hole {rings.k[r] - 1} vertex"
            x = float(rings.pts[j, c])
            raise P.fail(
                int(rings.poly[r]),
                f"{ring} {j - int(rings.start[r])} component {c} " + what.format(x=x),
            )


def no_repeated_vertices(P: Polys, rings: Rings, tol: float) -> None:
    """No two consecutive vertices within ``tol`` (also the last and the first)."""
    d = np.linalg.norm(rings.pts[rings.nxt] - rings.pts, axis=1)
    bad = np.nonzero(d <= tol)[0]
    if not len(bad):
        return
    j = int(bad[0])
    r = int(rings.ring_of[j])
    a, b = j - rings.start[r], rings.nxt[j] - rings.start[r]
    extra = " (the last vertex must not repeat the first)" if b == 0 else ""
    raise P.fail(
        int(rings.poly[r]),
        f"{rings.label(r)}repeated consecutive vertices: vertex {b} repeats vertex {a} "
        f"(distance {g3(d[j])}, tolerance {g3(tol)}){extra}",
    )


def nonzero_area(P: Polys, rings: Rings, fits: RingFits, newell: np.ndarray, tol: float) -> None:
    """Not all vertices of a ring within ``tol`` of one line. (A simple ring that is not
    collinear has non-zero area; a self-intersecting one is reported by :func:`simple_rings`.)"""
    bad = np.nonzero(fits.width <= tol)[0]
    if not len(bad):
        return
    r = int(bad[0])
    raise P.fail(
        int(rings.poly[r]),
        f"{rings.label(r)}zero area: area {g3(0.5 * np.linalg.norm(newell[r]))}, the "
        f"vertices lie within {g3(fits.width[r])} of a line (tolerance {g3(tol)})",
    )


def planar(P: Polys, outer: np.ndarray, fits: RingFits, tol: float) -> None:
    """Every vertex of the outer ring within ``tol`` of its least-squares plane."""
    bad = np.nonzero(fits.dev[outer] > tol)[0]
    if not len(bad):
        return
    r = int(outer[bad[0]])
    raise P.fail(
        int(bad[0]),
        f"not planar: vertex {int(fits.worst[r])} is {g3(fits.dev[r])} from the best-fit plane "
        f"(tolerance {g3(tol)})",
    )


def holes_in_plane(P: Polys, rings: Rings, frames: Frames, tol: float) -> None:
    """Every hole vertex within ``tol`` of its polygon's (outer ring's) plane."""
    for ri, k in enumerate(rings.k):
        if k == 0:
            continue
        i = int(rings.poly[ri])
        dev = np.abs((rings.rings[ri] - frames.centre[i]) @ frames.normal[i])
        j = int(dev.argmax())
        if dev[j] > tol:
            raise P.fail(
                i,
                f"hole {k - 1} not in the polygon's plane: vertex {j} is {g3(dev[j])} from it "
                f"(tolerance {g3(tol)})",
            )


def simple_rings(P: Polys, frames: Frames) -> None:
    """The outer ring of every hole-free polygon is simple (batched by vertex count)."""
    by_len: dict[int, list[int]] = defaultdict(list)
    for i, p in enumerate(P.polys):
        if not p.holes:
            by_len[len(p.vertices)].append(i)
    for ids in by_len.values():
        ids_a = np.array(ids)
        V = np.stack([np.asarray(P.polys[i].vertices, dtype=np.float64) for i in ids])
        geoms = shapely.polygons(shapely.linearrings(frames.to2d_batch(ids_a, V)))
        ok = shapely.is_valid(geoms)
        if not ok.all():
            b = int(np.argmin(ok))
            reason = shapely.is_valid_reason(geoms[b])
            raise P.fail(ids[b], f"self-intersecting ring: {frames.where_3d(ids[b], reason)}")


def holes_valid(P: Polys, i: int, frames: Frames, tol: float) -> None:
    """Polygon i with holes: a simple outer ring, each hole a simple ring inside it, no two
    holes overlapping, and the whole a valid polygon."""
    p = P.polys[i]
    shell = shapely.Polygon(frames.to2d(i, np.asarray(p.vertices, dtype=np.float64)))
    if not shell.is_valid:
        reason = shapely.is_valid_reason(shell)
        raise P.fail(i, f"self-intersecting ring: {frames.where_3d(i, reason)}")
    hs = []
    for k, h in enumerate(p.holes):
        hp = shapely.Polygon(frames.to2d(i, np.asarray(h, dtype=np.float64)))
        if not hp.is_valid:
            reason = shapely.is_valid_reason(hp)
            raise P.fail(i, f"hole {k} is a self-intersecting ring: {frames.where_3d(i, reason)}")
        if not shell.covers(hp):
            raise P.fail(i, f"hole {k} is not inside the outer ring")
        hs.append(hp)
    for a in range(len(hs)):
        for b in range(a + 1, len(hs)):
            if hs[a].intersection(hs[b]).area > tol * max(hs[a].length, hs[b].length):
                raise P.fail(i, f"holes {a} and {b} overlap")
    full = shapely.Polygon(shell.exterior.coords, [h.exterior.coords for h in hs])
    if not full.is_valid:
        reason = frames.where_3d(i, shapely.is_valid_reason(full))
        raise P.fail(i, f"invalid polygon with holes: {reason}")


def _uv_batches(P: Polys) -> list[list[int]]:
    """Polygons with uv, grouped by vertex count; one with holes_uv is a batch of its own."""
    by_len: dict[int, list[int]] = defaultdict(list)
    for i, p in enumerate(P.polys):
        if p.uv is None:
            continue
        if p.holes_uv:
            by_len[-1 - i].append(i)  # its own batch: the hole points join the fit
        else:
            by_len[len(p.vertices)].append(i)
    return list(by_len.values())


def _uv_points(p: Polygon) -> tuple[np.ndarray, np.ndarray]:
    """(points (m, 3), uv (m, 2)) of a polygon's uv map, hole rings included with holes_uv."""
    pr = [np.asarray(p.vertices, dtype=np.float64)]
    ur = [np.asarray(p.uv, dtype=np.float64)]
    if p.holes_uv:
        pr += [np.asarray(h, dtype=np.float64) for h in p.holes]
        ur += [np.asarray(h, dtype=np.float64) for h in p.holes_uv]
    return np.concatenate(pr), np.concatenate(ur)


def uv_affine(P: Polys, frames: Frames) -> None:
    """Each uv map is non-degenerate (:func:`uv_not_collinear`) and affine on the plane."""
    for ids in _uv_batches(P):
        pts, uvs = zip(*(_uv_points(P.polys[i]) for i in ids), strict=True)
        U = np.stack(uvs)
        uv_not_collinear(P, ids, U)
        X = frames.to2d_batch(np.array(ids), np.stack(pts))
        D = np.concatenate([X, np.ones(X.shape[:2] + (1,))], axis=-1)
        res = np.linalg.norm(D @ (np.linalg.pinv(D) @ U) - U, axis=-1)  # (k, m)
        utol = limits.REL_TOL * np.linalg.norm(U.max(axis=1) - U.min(axis=1), axis=1)
        worst = res.argmax(axis=1)
        wv = res[np.arange(len(ids)), worst]
        badk = np.nonzero(wv > utol)[0]
        if len(badk):
            b = int(badk[0])
            raise P.fail(
                ids[b],
                f"non-affine uv: uv of vertex {int(worst[b])} is {g3(wv[b])} from the affine map "
                f"fitted to the polygon (tolerance {g3(utol[b])})",
            )


def uv_not_collinear(P: Polys, ids: list[int], U: np.ndarray) -> None:
    """The uv coordinates of each polygon in the batch (k, m, 2) span a plane."""
    s = np.linalg.svd(U - U.mean(axis=1, keepdims=True), compute_uv=False)  # (k, 2)
    degen = s[:, 1] <= limits.REL_TOL * s[:, 0]
    if degen.any():
        b = int(np.argmax(degen))
        raise P.fail(
            ids[b],
            f"degenerate uv: the uv coordinates are collinear (singular values "
            f"{g3(s[b, 0])}, {g3(s[b, 1])})",
        )
