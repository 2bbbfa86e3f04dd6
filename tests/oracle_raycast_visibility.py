"""An independent ray-casting oracle for shadows and camera visibility (numpy only).

Shares no code with ``jaxshade.topology``: planes, frames, point-in-polygon and sampling are
written here from scratch. A point x on a receiver is *lit* by a point light at L when the open
segment x -> L meets no other polygon, by a directional light travelling along d when the ray
x - t d (t > 0) meets none; *seen* by the eye E when the segment x -> E meets none (and x is at
least the near distance in front of the eye). One rule is taken from the clipper's documentation
rather than geometry: a source grazing a polygon's plane (|cos| <= 1e-7) neither lights it nor is
blocked by it (:func:`source_side`). A crossing within ``tol`` of a polygon's boundary
makes the answer ambiguous (returned as such, so tests skip the point).

Also here: tiny scene builders for tests (quads, boxes), built on ``jaxshade.scene`` classes.
"""

from __future__ import annotations

import numpy as np

from jaxshade.scene import (
    Camera,
    DirectionalLight,
    Material,
    PointLight,
    Polygon,
    Scene,
    SceneObject,
)

# ----------------------------------------------------------------------------- scene builders


def quad(o, a, b, *, two_sided=False) -> Polygon:
    """Parallelogram o, o+a, o+a+b, o+b (front normal a × b)."""
    o, a, b = (np.asarray(x, dtype=np.float64) for x in (o, a, b))
    return Polygon(vertices=np.array([o, o + a, o + a + b, o + b]), two_sided=two_sided)


def poly(verts, holes=(), *, two_sided=False) -> Polygon:
    return Polygon(
        vertices=np.asarray(verts, dtype=np.float64),
        holes=tuple(np.asarray(h, dtype=np.float64) for h in holes),
        two_sided=two_sided,
    )


def box(lo, hi, *, inward=False) -> list[Polygon]:
    """The six faces of an axis-aligned box, normals outward (or inward)."""
    x0, y0, z0 = lo
    x1, y1, z1 = hi
    dx, dy, dz = x1 - x0, y1 - y0, z1 - z0
    faces = [
        quad((x0, y0, z0), (0, dy, 0), (dx, 0, 0)),  # bottom, -z
        quad((x0, y0, z1), (dx, 0, 0), (0, dy, 0)),  # top, +z
        quad((x0, y0, z0), (dx, 0, 0), (0, 0, dz)),  # -y
        quad((x0, y1, z0), (0, 0, dz), (dx, 0, 0)),  # +y
        quad((x0, y0, z0), (0, 0, dz), (0, dy, 0)),  # -x
        quad((x1, y0, z0), (0, dy, 0), (0, 0, dz)),  # +x
    ]
    if inward:
        faces = [Polygon(vertices=f.vertices[::-1].copy()) for f in faces]
    return faces


def make_scene(groups, lights, *, eye=(0.0, -8.0, 5.0), target=(0.0, 0.0, 0.0)) -> Scene:
    """groups: list of lists of polygons (one object each); lights: ("point", xyz, I) or
    ("dir", d, E) tuples."""
    objs = tuple(
        SceneObject(name=f"o{k}", material="m", polygons=tuple(g)) for k, g in enumerate(groups)
    )
    ls = []
    for kind, v, s in lights:
        v = np.asarray(v, dtype=np.float64)
        ls.append(PointLight(v, s) if kind == "point" else DirectionalLight(v, s))
    cam = Camera(
        eye=np.asarray(eye, float),
        target=np.asarray(target, float),
        up=np.array([0.0, 0.0, 1.0]),
        fov_y_deg=40.0,
        width=64,
        height=64,
    )
    return Scene(
        name="t",
        ambient=0.1,
        background=0.0,
        materials={"m": Material(albedo=np.array([0.8, 0.8, 0.8]))},
        objects=objs,
        lights=tuple(ls),
        camera=cam,
    )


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
