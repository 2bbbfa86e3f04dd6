"""An independent ray-casting oracle for shadows and camera visibility (numpy only).

Shares no code with ``jaxshade.topology``: planes, frames, point-in-polygon and sampling are
written here from scratch. A point x on a receiver is *lit* by a point light at L when the open
segment x -> L meets no other polygon, by a directional light travelling along d when the ray
x - t d (t > 0) meets none; *seen* by the eye E when the segment x -> E meets none (and x is at
least the near distance in front of the eye). One rule is taken from the clipper's documentation
rather than geometry: a source grazing a polygon's plane (|cos| <= 1e-7) neither lights it nor is
blocked by it (:func:`source_side`). A crossing within ``tol`` of a polygon's boundary
makes the answer ambiguous (returned as such, so tests skip the point).

:func:`oracle_check` compares a computed topology with this oracle at random points; the
tests (``tests/test_topology*.py``, ``tests/hard_cases``), the fuzz cases
(:mod:`jaxshade.testing.fuzz`) and ``experiments/oracle_campaign.py`` all call it.
"""

from __future__ import annotations

import numpy as np
import shapely

from ..scene.model import AreaLight, DirectionalLight, Scene

# only to read the topology under test (its fragments and their rings), never to compute
from ..topology import LIT, VISIBLE, Topology, fragment_polygons

# ----------------------------------------------------------------------------- geometry


class Flat:
    """One polygon in its own plane: unit normal, a point, a 2D frame and its rings in 2D."""

    def __init__(self, rings3d):
        r0 = np.asarray(rings3d[0], dtype=np.float64)
        p0 = r0[0]
        nrm = np.zeros(3)
        for i in range(len(r0)):  # Newell, about the first vertex
            a, b = r0[i] - p0, r0[(i + 1) % len(r0)] - p0
            nrm += np.cross(a, b)
        self.n = nrm / np.linalg.norm(nrm)
        self.p0 = p0
        k = int(np.argmax(np.abs(self.n)))
        e = np.zeros(3)
        e[(k + 1) % 3] = 1.0
        self.e1 = e - (e @ self.n) * self.n
        self.e1 /= np.linalg.norm(self.e1)
        self.e2 = np.cross(self.n, self.e1)
        self.rings = [self.to2d(np.asarray(r, dtype=np.float64)) for r in rings3d]

    def to2d(self, x):
        d = np.asarray(x) - self.p0
        return np.stack([d @ self.e1, d @ self.e2], axis=-1)

    def to3d(self, xy):
        return self.p0 + xy[..., :1] * self.e1 + xy[..., 1:2] * self.e2

    def inside(self, xy):
        """Even-odd inside test and distance to the nearest edge, for (m, 2) points."""
        ins = np.zeros(xy.shape[0], bool)
        dist = np.full(xy.shape[0], np.inf)
        for r in self.rings:
            a, b = r, np.roll(r, -1, axis=0)
            for (ax, ay), (bx, by) in zip(a, b, strict=True):
                x, y = xy[:, 0], xy[:, 1]
                cross = (ay > y) != (by > y)
                with np.errstate(divide="ignore", invalid="ignore"):
                    xi = ax + (y - ay) * (bx - ax) / (by - ay)
                ins ^= cross & (x < xi)
                dx, dy = bx - ax, by - ay
                ll = dx * dx + dy * dy
                t = np.clip(((x - ax) * dx + (y - ay) * dy) / ll, 0.0, 1.0)
                dist = np.minimum(dist, np.hypot(x - ax - t * dx, y - ay - t * dy))
        return ins, dist


def flats(scene: Scene) -> list[Flat]:
    return [Flat(p.rings) for o in scene.objects for p in o.polygons]


def sample_on(fl: Flat, n: int, rng) -> np.ndarray:
    """About n uniform random points inside the polygon, (m, 3)."""
    lo = np.min(np.concatenate(fl.rings), axis=0)
    hi = np.max(np.concatenate(fl.rings), axis=0)
    out = []
    got = 0
    for _ in range(50):
        xy = lo + (hi - lo) * rng.random((max(4 * n, 16), 2))
        ins, _ = fl.inside(xy)
        out.append(xy[ins])
        got += int(ins.sum())
        if got >= n:
            break
    xy = np.concatenate(out)[:n]
    return fl.to3d(xy)


def blocked(fls: list[Flat], x, recv: int, *, point=None, direction=None, tol=0.0, near=None):
    """For points x (m, 3) on polygon ``recv``: (blocked (m,), ambiguous (m,)).

    point: segment x -> point; direction: ray x - t·direction. ``near = (f, p0)``: crossings
    with f·(y − p0) < 0 (in front of the near plane) are ignored, as the camera drops them.
    Polygons that the source grazes (:func:`source_side` is 0) block nothing.
    """
    m = x.shape[0]
    blk = np.zeros(m, bool)
    amb = np.zeros(m, bool)
    for j, fl in enumerate(fls):
        if j == recv:
            continue
        # a polygon the source grazes is no occluder for it (the clipper's documented rule)
        if source_side(fl, point=point, direction=direction) == 0:
            continue
        if point is not None:
            dvec = np.asarray(point) - x  # y = x + t dvec, t in (0, 1)
            tmax = 1.0
        else:
            dvec = np.broadcast_to(-np.asarray(direction, float), x.shape)
            tmax = np.inf
        den = dvec @ fl.n
        num = (fl.p0 - x) @ fl.n
        with np.errstate(divide="ignore", invalid="ignore"):
            t = num / den
        # coplanar polygons (the point in j's plane) never block
        onplane = np.abs(num) <= tol
        ok = (np.abs(den) > 0) & (t > 0) & (t < tmax) & ~onplane
        if not np.any(ok):
            continue
        idx = np.nonzero(ok)[0]
        y = x[idx] + t[idx, None] * dvec[idx]
        ins, dist = fl.inside(fl.to2d(y))
        if near is not None:
            f, p0 = near
            front = (y - p0) @ f >= 0
            amb[idx] |= np.abs((y - p0) @ f) <= tol
            ins &= front
        blk[idx] |= ins & (dist > tol)
        amb[idx] |= dist <= tol
        # a crossing right at the end of the segment (the light on an occluder) is ambiguous
        if point is not None:
            amb[idx] |= (np.abs(t[idx] - 1.0) * np.linalg.norm(dvec[idx], axis=1)) <= tol
    return blk, amb


# the clipper's documented grazing rule (docs/topology.md): a source whose rays meet a
# receiver's plane at |cos| <= GRAZING at every point of it lights (sees) nothing
GRAZING = 1e-7


def source_side(fl: Flat, *, point=None, direction=None) -> int:
    """+1 / -1: the side of the polygon's plane a source is on; 0 when it grazes the plane."""
    if point is not None:
        p = np.asarray(point, dtype=np.float64)
        h = float((p - fl.p0) @ fl.n)
        far = max(float(np.linalg.norm(p - fl.to3d(r))) for r in fl.rings[0])
        lim = GRAZING * far
    else:
        d = np.asarray(direction, dtype=np.float64)
        h = -float(d @ fl.n) / float(np.linalg.norm(d))
        lim = GRAZING
    return 0 if abs(h) <= lim else (1 if h > 0 else -1)


def in_rings(fl: Flat, rings_list, x, tol):
    """Is x (m, 3) inside the union of fragments (each a list of 3D rings)? (inside, near)."""
    ins = np.zeros(x.shape[0], bool)
    near = np.zeros(x.shape[0], bool)
    xy = fl.to2d(x)
    for rings in rings_list:
        g = Flat.__new__(Flat)
        g.rings = [fl.to2d(r) for r in rings]
        i, d = Flat.inside(g, xy)
        ins |= i
        near |= d <= tol
    return ins, near


def covered_by_lower_coplanar(fls: list[Flat], i: int, x, tol):
    """The camera's tie-break for coincident polygons: where polygons share a plane and
    overlap, the one with the lower index is seen. (covered, near) for points x (m, 3) on
    polygon i: covered by a lower-index polygon in the same plane (either facing), and within
    ``tol`` of such a polygon's boundary."""
    fi = fls[i]
    cov = np.zeros(x.shape[0], bool)
    near = np.zeros(x.shape[0], bool)
    for j in range(i):
        fj = fls[j]
        if abs(abs(fi.n @ fj.n) - 1.0) > 1e-12 or abs((fj.p0 - fi.p0) @ fi.n) > tol:
            continue
        ins, dist = fj.inside(fj.to2d(x))
        cov |= ins
        near |= dist <= tol
    return cov, near


# ----------------------------------------------------------------------------- the check


def oracle_check(
    scene: Scene, topo: Topology, n_points: int, seed: int = 0, camera: bool = True
) -> tuple[int, int]:
    """Compare LIT (and VISIBLE) fragments with ray casting at random points.

    About ``n_points`` points (at least 4 per polygon, spread by area) are drawn on the
    polygons with ``numpy.random.default_rng(seed)``; each is checked for every point and
    directional light and, with ``camera``, for the eye. An area light casts no hard shadow,
    so its LIT layer must be empty (its soft shadows are checked against ray casting by
    ``tests/test_area_lights.py``). Points the oracle calls ambiguous (within 1e-9 × the scene
    diagonal of a boundary) are skipped.

    Returns:
        (points checked, points skipped): checked counts the light and camera checks,
        skipped the ambiguous points of the light checks.

    Raises:
        AssertionError: naming the polygon, the light (or camera) and a disagreeing point.
    """
    rng = np.random.default_rng(seed)
    fls = flats(scene)
    tol = 1e-9 * scene.diagonal
    areas = np.array([abs(shapely.Polygon(f.rings[0], f.rings[1:]).area) for f in fls])
    per = np.maximum(1, np.round(n_points * areas / areas.sum()).astype(int))
    per = np.maximum(per, 4)
    checked = skipped = 0
    for i, fl in enumerate(fls):
        x = sample_on(fl, int(per[i]), rng)
        for k, lt in enumerate(scene.lights):
            frs = topo.select(LIT, k)
            rings = [fragment_polygons(topo, int(f)) for f in frs if topo.frag_polygon[f] == i]
            ins, near = in_rings(fl, rings, x, tol)
            if isinstance(lt, AreaLight):  # no hard shadow: its LIT layer must be empty
                assert not rings, f"polygon {i} light {k}: an area light has LIT fragments"
                continue
            if isinstance(lt, DirectionalLight):
                blk, amb = blocked(fls, x, i, direction=lt.direction, tol=tol)
                side = source_side(fl, direction=lt.direction)
            else:
                blk, amb = blocked(fls, x, i, point=lt.position, tol=tol)
                side = source_side(fl, point=lt.position)
            two = scene.flat_polygons()[i][2].two_sided
            facing = side != 0 if two else side > 0
            expect = facing & ~blk
            keep = ~(near | amb)
            bad = np.nonzero(keep & (ins != expect))[0]
            assert bad.size == 0, (
                f"polygon {i} light {k}: {bad.size} disagreements, e.g. x={x[bad[0]].tolist()} "
                f"lit-fragment={bool(ins[bad[0]])} oracle-lit={bool(expect[bad[0]])}"
            )
            checked += int(keep.sum())
            skipped += int((~keep).sum())
        if camera:
            cam = scene.camera
            f = (cam.target - cam.eye) / np.linalg.norm(cam.target - cam.eye)
            p0 = cam.eye + topo.near * f
            rings = [
                fragment_polygons(topo, int(q))
                for q in topo.select(VISIBLE)
                if topo.frag_polygon[q] == i
            ]
            ins, near = in_rings(fl, rings, x, tol)
            blk, amb = blocked(fls, x, i, point=cam.eye, tol=tol, near=(f, p0))
            z = (x - p0) @ f
            cov, cnear = covered_by_lower_coplanar(fls, i, x, tol)
            expect = ~blk & ~cov & (z >= 0) & (source_side(fl, point=cam.eye) != 0)
            keep = ~(near | amb | cnear | (np.abs(z) <= tol))
            bad = np.nonzero(keep & (ins != expect))[0]
            assert bad.size == 0, (
                f"polygon {i} camera: {bad.size} disagreements, e.g. x={x[bad[0]].tolist()} "
                f"visible-fragment={bool(ins[bad[0]])} oracle-seen={bool(expect[bad[0]])}"
            )
            checked += int(keep.sum())
    return checked, skipped
