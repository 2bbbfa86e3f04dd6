"""A ray-cast, supersampled renderer of ``docs/image-model.md`` (test-only oracle).

Independent of both the topology (no clipping, no fragments) and ``jaxshade.reference`` (no
shared camera, coverage or shading code): it reads only the scene model. Each pixel is split into
n x n equal cells and a camera ray goes through each cell's centre (stratified sampling on a
regular grid). A sample shows the nearest polygon that its ray hits (plane intersection and an
even-odd point-in-polygon test, holes included); its value is that polygon's shading evaluated at
the *pixel centre's* point on the polygon's plane (the image model shades at x_fp), with each
light counted when a shadow ray from the *sample's* hit point reaches it. The pixel value is the
mean over its samples; samples that hit nothing show the background.

So the oracle and the exact renderer agree to rounding on every pixel that no fragment edge
crosses, and on a pixel that edges cross they differ by about (#edges)·(1/n)·(contrast), the
midpoint-grid area error. Vectorised over samples with numpy; meant for small images (24²–48²).
"""

from __future__ import annotations

import numpy as np

from jaxshade.scene.model import DirectionalLight, PointLight, Scene

_EPS = 1e-9  # relative parameter margin: the open segment to the light excludes its ends


def _newell(ring: np.ndarray) -> np.ndarray:
    r = ring - ring.mean(axis=0)
    nxt = np.roll(r, -1, axis=0)
    return np.array(
        [
            np.sum((r[:, 1] - nxt[:, 1]) * (r[:, 2] + nxt[:, 2])),
            np.sum((r[:, 2] - nxt[:, 2]) * (r[:, 0] + nxt[:, 0])),
            np.sum((r[:, 0] - nxt[:, 0]) * (r[:, 1] + nxt[:, 1])),
        ]
    )


class _Plane:
    """A polygon as the oracle sees it: plane, 2D rings for point-in-polygon, material."""

    def __init__(self, poly, material):
        n = _newell(poly.vertices)
        self.n = n / np.linalg.norm(n)
        self.o = float(self.n @ poly.vertices.mean(axis=0))
        self.drop = int(np.argmax(np.abs(self.n)))  # project on the other two axes
        keep = [a for a in range(3) if a != self.drop]
        self.keep = keep
        self.rings2 = [np.asarray(r)[:, keep] for r in poly.rings]
        self.poly = poly
        self.material = material

    def inside(self, pts: np.ndarray) -> np.ndarray:
        """Even-odd rule over all rings (so holes are outside)."""
        q = pts[:, self.keep]
        odd = np.zeros(q.shape[0], dtype=bool)
        for ring in self.rings2:
            a = ring
            b = np.roll(ring, -1, axis=0)
            for (ax, ay), (bx, by) in zip(a, b, strict=True):
                crosses = (ay > q[:, 1]) != (by > q[:, 1])
                with np.errstate(divide="ignore", invalid="ignore"):
                    xint = ax + (q[:, 1] - ay) * (bx - ax) / (by - ay)
                odd ^= crosses & (q[:, 0] < xint)
        return odd


def _frame(camera, eye):
    e = np.asarray(camera.eye if eye is None else eye, dtype=np.float64)
    f = np.asarray(camera.target, dtype=np.float64) - e
    f /= np.linalg.norm(f)
    r = np.cross(f, camera.up)
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    focal = 0.5 * camera.height / np.tan(np.deg2rad(camera.fov_y_deg) * 0.5)
    return e, f, r, u, focal


def _directions(camera, frame, px, py):
    """Ray directions scaled so that their depth component is 1 (t along them is depth zc)."""
    _, f, r, u, focal = frame
    a = (px - camera.width * 0.5) / focal
    b = (py - camera.height * 0.5) / focal
    return f[None, :] + a[:, None] * r[None, :] - b[:, None] * u[None, :]


def _light_dir_and_irradiance(light, x):
    if isinstance(light, PointLight):
        d = light.position[None, :] - x
        dist2 = np.sum(d * d, axis=1)
        return d / np.sqrt(dist2)[:, None], light.intensity / dist2
    if not isinstance(light, DirectionalLight):
        raise TypeError(f"oracle: unknown light {light!r}")
    d = -np.asarray(light.direction, dtype=np.float64)
    d = d / np.linalg.norm(d)
    return np.tile(d, (x.shape[0], 1)), np.full(x.shape[0], float(light.irradiance))


def _barycentric_normals(pl: _Plane, x: np.ndarray) -> np.ndarray:
    verts = pl.poly.vertices
    if verts.shape[0] != 3:
        raise NotImplementedError("oracle: smooth normals only on triangles")
    a, b, c = verts[:, pl.keep]
    m = np.array([[b[0] - a[0], c[0] - a[0]], [b[1] - a[1], c[1] - a[1]]])
    st = np.linalg.solve(m, (x[:, pl.keep] - a).T).T
    w = np.stack([1 - st[:, 0] - st[:, 1], st[:, 0], st[:, 1]], axis=1)
    vn = np.asarray(pl.poly.normals, dtype=np.float64)
    nn = w @ (vn / np.linalg.norm(vn, axis=1, keepdims=True))  # vertex normals are directions
    return nn / np.linalg.norm(nn, axis=1, keepdims=True)


def _surface_terms(scene, pl: _Plane, lights, eye, xc: np.ndarray):
    """Ambient (3,) and per-light terms (L, k, 3) of polygon ``pl`` at pixel-centre points xc."""
    mat = pl.material
    if mat.bump is not None:
        raise NotImplementedError("oracle: bump mapping")
    albedo = np.asarray(mat.albedo, dtype=np.float64)
    ambient = albedo * scene.ambient
    terms = np.zeros((len(lights), xc.shape[0], 3))
    eye_side = float(pl.n @ eye - pl.o)
    if eye_side < 0 and not pl.poly.two_sided:
        return ambient, terms  # the back of a one-sided polygon: ambient only
    sign = 1.0 if eye_side >= 0 else -1.0
    n_seen = sign * pl.n
    if pl.poly.normals is not None:
        ns = sign * _barycentric_normals(pl, xc)
    else:
        ns = np.tile(n_seen, (xc.shape[0], 1))
    for k, light in enumerate(lights):
        if isinstance(light, PointLight):
            same_side = float(n_seen @ light.position) - sign * pl.o > 0
        else:
            same_side = float(n_seen @ light.direction) < 0
        if not same_side:
            continue
        w, e = _light_dir_and_irradiance(light, xc)
        cos = np.sum(ns * w, axis=1)
        terms[k] = albedo[None, :] * (e * np.clip(cos, 0, None))[:, None]
        if mat.specular > 0:
            refl = 2 * cos[:, None] * ns - w
            v = eye[None, :] - xc
            v /= np.linalg.norm(v, axis=1, keepdims=True)
            rv = np.clip(np.sum(refl * v, axis=1), 0, None)
            terms[k] += (mat.specular * e * rv**mat.shininess)[:, None]
    return ambient, terms


def _reaches(planes, light, x: np.ndarray) -> np.ndarray:
    """Whether the open segment from each point of x toward ``light`` meets no polygon."""
    if isinstance(light, PointLight):
        seg = light.position[None, :] - x  # parameter s in (0, 1)
        s_max = 1.0 - _EPS
    else:
        seg = np.tile(-np.asarray(light.direction, dtype=np.float64), (x.shape[0], 1))
        s_max = np.inf
    free = np.ones(x.shape[0], dtype=bool)
    for pl in planes:
        den = seg @ pl.n
        with np.errstate(divide="ignore", invalid="ignore"):
            s = (pl.o - x @ pl.n) / den
        # the margin is relative to the segment so that a coplanar start (s ≈ 0) never blocks
        cand = (den != 0) & (s > _EPS) & (s < s_max) & free
        if not cand.any():
            continue
        idx = np.nonzero(cand)[0]
        hit = pl.inside(x[idx] + s[idx, None] * seg[idx])
        free[idx[hit]] = False
    return free


def raycast_image(
    scene: Scene, *, samples: int = 16, eye=None, lights=None, near: float | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Render ``scene`` by ray casting with ``samples`` x ``samples`` rays per pixel.

    Returns ``(image, sample_min, sample_max)``: the (H, W, 3) image and, per channel, the
    smallest and largest sample value anywhere (the image's contrast, for error bounds).
    """
    cam = scene.camera
    lights = tuple(scene.lights if lights is None else lights)
    frame = _frame(cam, eye)
    eye_pt = frame[0]
    if near is None:
        lo, hi = scene.bounding_box()
        near = 1e-4 * float(np.linalg.norm(hi - lo))
    planes = [_Plane(p, m) for _, _, p, m in scene.flat_polygons()]
    h, w, n = cam.height, cam.width, samples

    # pixel centres, flattened in row-major (row j, column i) order
    jj, ii = np.meshgrid(np.arange(h), np.arange(w), indexing="ij")
    cx, cy = ii.ravel() + 0.5, jj.ravel() + 0.5
    dc = _directions(cam, frame, cx, cy)

    # shading of every polygon at every pixel centre (computed once, used by all samples)
    amb, terms = [], []
    for pl in planes:
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (pl.o - pl.n @ eye_pt) / (dc @ pl.n)
        xc = eye_pt[None, :] + t[:, None] * dc
        a, tk = _surface_terms(scene, pl, lights, eye_pt, xc)
        amb.append(a)
        terms.append(tk)

    # samples: n x n cell centres in each pixel; sample s of pixel p is row p*n*n + s
    offs = (np.arange(n) + 0.5) / n
    oy, ox = np.meshgrid(offs, offs, indexing="ij")
    sx = (ii.ravel()[:, None] + ox.ravel()[None, :]).ravel()
    sy = (jj.ravel()[:, None] + oy.ravel()[None, :]).ravel()
    pix = np.repeat(np.arange(h * w), n * n)
    d = _directions(cam, frame, sx, sy)

    best_t = np.full(d.shape[0], np.inf)
    best = np.full(d.shape[0], -1)
    for q, pl in enumerate(planes):
        den = d @ pl.n
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (pl.o - pl.n @ eye_pt) / den
        cand = (den != 0) & (t >= near) & (t < best_t)
        idx = np.nonzero(cand)[0]
        ins = pl.inside(eye_pt[None, :] + t[idx, None] * d[idx])
        best_t[idx[ins]] = t[idx[ins]]
        best[idx[ins]] = q

    values = np.full((d.shape[0], 3), float(scene.background))
    for q, _pl in enumerate(planes):
        sel = np.nonzero(best == q)[0]
        if sel.size == 0:
            continue
        xs = eye_pt[None, :] + best_t[sel, None] * d[sel]
        v = np.tile(amb[q], (sel.size, 1))
        for k, light in enumerate(lights):
            tk = terms[q][k][pix[sel]]
            nz = np.any(tk != 0, axis=1)
            if not nz.any():
                continue
            lit = np.zeros(sel.size, dtype=bool)
            lit[nz] = _reaches(planes, light, xs[nz])
            v += lit[:, None] * tk
        values[sel] = v

    per_pixel = values.reshape(h * w, n * n, 3)
    image = per_pixel.mean(axis=1).reshape(h, w, 3)
    return image, values.min(axis=0), values.max(axis=0)


def project_points(scene: Scene, points: np.ndarray, eye=None) -> np.ndarray:
    """Image coordinates (px, py) of world points (the oracle's own pinhole; for test bounds)."""
    e, f, r, u, focal = _frame(scene.camera, eye)
    d = np.asarray(points, dtype=np.float64) - e
    zc = d @ f
    return np.stack(
        [
            scene.camera.width * 0.5 + focal * (d @ r) / zc,
            scene.camera.height * 0.5 - focal * (d @ u) / zc,
        ],
        axis=1,
    )
