"""Scene building blocks and generated scenes: boxes, floors, uv spheres, sites, the demo.

Every polygon is built counter-clockwise seen from its front (outward for closed solids). Scenes
returned here are validated (:func:`jaxshade.scene.validate.validate_scene`) before they are
returned. Units are arbitrary scene units; z is up.

Polygon counts
--------------
* ``box(..., subdivide=s)``: 6 s² quads (5 s² with ``bottom=False``).
* ``uv_sphere(n_lon, n_lat)``: n_lon × (2 n_lat − 2) triangles (pole cells are single triangles).
* ``site_scene(n_buildings, subdivide=s)``: exactly ``1 + 5 s² n_buildings`` polygons: one ground
  quad, and per building a box without its bottom (it rests on the ground), each face split
  into s × s quads.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from .model import (
    Bump,
    Camera,
    DirectionalLight,
    Light,
    Material,
    PointLight,
    Polygon,
    Scene,
    SceneObject,
)
from .validate import validate_scene

if TYPE_CHECKING:  # annotations only: strings, never evaluated (__future__)
    from jaxtyping import Float

    Vec3 = Sequence[float] | Float[np.ndarray, "3"]


def _v(x: Vec3) -> np.ndarray:
    return np.asarray(x, dtype=np.float64).reshape(3)


def quad(origin: Vec3, a: Vec3, b: Vec3, *, subdivide: int = 1, uv: bool = False) -> list[Polygon]:
    """The parallelogram ``origin + s a + t b`` (s, t in [0, 1]), front normal along a × b.

    Split into ``subdivide`` × ``subdivide`` quads; with ``uv``, (u, v) = (s, t).
    """
    o, a, b = _v(origin), _v(a), _v(b)
    n = int(subdivide)
    if n < 1:
        raise ValueError(f"quad(subdivide=...) must be >= 1, got {subdivide!r}")
    out = []
    for i in range(n):
        for j in range(n):
            st = np.array([[i, j], [i + 1, j], [i + 1, j + 1], [i, j + 1]], dtype=np.float64) / n
            verts = o + st[:, :1] * a + st[:, 1:] * b
            out.append(Polygon(vertices=verts, uv=st.copy() if uv else None))
    return out


def box(
    center: Vec3,
    size: float | Vec3,
    *,
    name: str = "box",
    material: str = "box",
    subdivide: int = 1,
    bottom: bool = True,
) -> SceneObject:
    """An axis-aligned closed box with outward-facing faces.

    Args:
        center: the box centre (3,).
        size: edge lengths (sx, sy, sz), or one number for a cube.
        subdivide: each face is split into subdivide × subdivide quads.
        bottom: include the face at the lowest z (leave it out for a box resting on a ground
            whose underside nobody sees).
    """
    c = _v(center)
    s = np.broadcast_to(np.asarray(size, dtype=np.float64), (3,))
    if not (np.isfinite(s).all() and (s > 0).all()):
        raise ValueError(f"box(size=...) must be positive, got {size!r}")
    sx, sy, sz = s
    h = s / 2
    X, Y, Z = np.array([sx, 0, 0]), np.array([0, sy, 0]), np.array([0, 0, sz])
    lo = c - h
    # (origin, a, b) with a × b pointing outward: counter-clockwise seen from outside
    faces = [
        (lo + Z, X, Y),  # top (+z)
        (lo + X, Y, Z),  # +x
        (lo, Z, Y),  # -x
        (lo + Y, Z, X),  # +y
        (lo, X, Z),  # -y
    ]
    if bottom:
        faces.append((lo, Y, X))  # -z
    polys: list[Polygon] = []
    for o, a, b in faces:
        polys += quad(o, a, b, subdivide=subdivide)
    return SceneObject(name=name, material=material, polygons=tuple(polys))


def floor(
    size: float | tuple[float, float] = 6.0,
    *,
    center: tuple[float, float] = (0.0, 0.0),
    z: float = 0.0,
    name: str = "floor",
    material: str = "floor",
    uv: bool = True,
    subdivide: int = 1,
) -> SceneObject:
    """A horizontal rectangle facing +z, ``size`` wide (x) and deep (y), uv in [0, 1]²."""
    sx, sy = np.broadcast_to(np.asarray(size, dtype=np.float64), (2,))
    o = (center[0] - sx / 2, center[1] - sy / 2, z)
    polys = quad(o, (sx, 0, 0), (0, sy, 0), subdivide=subdivide, uv=uv)
    return SceneObject(name=name, material=material, polygons=tuple(polys))


def uv_sphere(
    center: Vec3 = (0.0, 0.0, 1.0),
    radius: float = 1.0,
    n_lon: int = 24,
    n_lat: int = 12,
    *,
    name: str = "sphere",
    material: str = "sphere",
) -> SceneObject:
    """A tessellated sphere of triangles with uv and smooth per-vertex normals.

    Vertex (i, j) sits at polar angle π i / n_lat (from +z) and azimuth 2π j / n_lon, with
    (u, v) = (j / n_lon, 1 − i / n_lat). Each cell is two triangles (one at the poles, where the
    pole's u is the cell's middle). Triangles keep the uv map exactly affine, which the trapezoid
    quads of a uv sphere would not. ``normals`` are the exact sphere normals at the vertices.
    """
    if n_lon < 3 or n_lat < 2:
        raise ValueError(f"uv_sphere needs n_lon >= 3 and n_lat >= 2, got {n_lon}, {n_lat}")
    if not radius > 0:
        raise ValueError(f"uv_sphere(radius=...) must be > 0, got {radius!r}")
    c = _v(center)

    def vert(i: int, j: int, u: float | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        th, ph = math.pi * i / n_lat, 2 * math.pi * j / n_lon
        nrm = np.array([math.sin(th) * math.cos(ph), math.sin(th) * math.sin(ph), math.cos(th)])
        if i in (0, n_lat):  # exact poles
            nrm = np.array([0.0, 0.0, 1.0 if i == 0 else -1.0])
        uv = np.array([j / n_lon if u is None else u, 1.0 - i / n_lat])
        return c + radius * nrm, uv, nrm

    polys = []
    for i in range(n_lat):
        for j in range(n_lon):
            mid = (j + 0.5) / n_lon
            A = vert(i, j, mid if i == 0 else None)
            B = vert(i + 1, j, mid if i + 1 == n_lat else None)
            C = vert(i + 1, j + 1, mid if i + 1 == n_lat else None)
            D = vert(i, j + 1, mid if i == 0 else None)
            # A -> B runs down (polar angle grows), B -> C east: counter-clockwise from outside
            tris = [(A, B, C), (A, C, D)]
            if i == 0:
                tris = [(A, B, C)]
            elif i == n_lat - 1:
                tris = [(A, B, D)]
            for t in tris:
                polys.append(
                    Polygon(
                        vertices=np.stack([p[0] for p in t]),
                        uv=np.stack([p[1] for p in t]),
                        normals=np.stack([p[2] for p in t]),
                    )
                )
    return SceneObject(name=name, material=material, polygons=tuple(polys))


def look_at_bounds(
    lo: Vec3,
    hi: Vec3,
    *,
    view_from: Vec3 = (0.6, -1.0, 0.8),
    fov_y_deg: float = 40.0,
    width: int = 256,
    height: int = 256,
    margin: float = 0.06,
) -> Camera:
    """A camera that sees the whole box [lo, hi], looking at its centre from direction
    ``view_from`` (``up`` = +z), as close as it can be while every corner of the box projects
    inside the picture with ``margin`` × the image size to spare on each side, in front of the
    eye. (The box's bounding sphere gives a distance that always works; a bisection then moves
    the eye closer.)
    """
    lo, hi = _v(lo), _v(hi)
    centre = (lo + hi) / 2
    d = _v(view_from) / np.linalg.norm(_v(view_from))
    up = np.array([0.0, 0.0, 1.0])
    corners = np.array(
        [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
    )
    F = (height / 2) / math.tan(math.radians(fov_y_deg) / 2)
    f = -d
    r = np.cross(f, up)
    r /= np.linalg.norm(r)
    u = np.cross(r, f)

    def fits(dist: float) -> bool:
        q = corners - (centre + d * dist)
        zc = q @ f
        if (zc <= 0).any():
            return False
        px = width / 2 + F * (q @ r) / zc
        py = height / 2 - F * (q @ u) / zc
        mx, my = margin * width, margin * height
        return bool(
            (px >= mx).all()
            and (px <= width - mx).all()
            and (py >= my).all()
            and (py <= height - my).all()
        )

    radius = float(np.linalg.norm(hi - lo)) / 2
    half = min(
        math.radians(fov_y_deg) / 2,
        math.atan(math.tan(math.radians(fov_y_deg) / 2) * width / height),
    )
    far = radius / math.sin(half * (1 - 2 * margin)) + 1e-9
    near = 0.0
    for _ in range(60):
        mid = (near + far) / 2
        near, far = (near, mid) if fits(mid) else (mid, far)
    return Camera(
        eye=centre + d * far, target=centre, up=up, fov_y_deg=float(fov_y_deg),
        width=int(width), height=int(height),
    )  # fmt: skip


def material(
    albedo: Vec3, *, specular: float = 0.0, shininess: float = 1.0, bump: Bump | None = None
) -> Material:
    return Material(albedo=_v(albedo), specular=specular, shininess=shininess, bump=bump)


def make_scene(
    name: str,
    objects: Sequence[SceneObject],
    materials: dict[str, Material],
    lights: Sequence[Light],
    camera: Camera | None = None,
    *,
    ambient: float = 0.15,
    background: float = 0.0,
    view_from: Vec3 = (0.6, -1.0, 0.8),
    fov_y_deg: float = 40.0,
    width: int = 256,
    height: int = 256,
) -> Scene:
    """Assemble and validate a scene; without ``camera``, one from :func:`look_at_bounds`."""
    pts = np.concatenate([r for o in objects for p in o.polygons for r in p.rings])
    if camera is None:
        camera = look_at_bounds(
            pts.min(axis=0),
            pts.max(axis=0),
            view_from=view_from,
            fov_y_deg=fov_y_deg,
            width=width,
            height=height,
        )
    scene = Scene(
        name=name,
        ambient=float(ambient),
        background=float(background),
        materials=materials,
        objects=tuple(objects),
        lights=tuple(lights),
        camera=camera,
    )
    validate_scene(scene, source=f"<generated {name}>")
    return scene


def site_scene(n_buildings: int, *, seed: int = 0, subdivide: int = 1) -> Scene:
    """A simulated site (the paper's Figure 8): box buildings on a ground plane under a sun.

    Buildings stand on a square grid of 10-unit lots, ``ceil(sqrt(n_buildings))`` per side,
    with random footprints (4–8 units), offsets and heights (3–25 units), drawn from
    ``numpy.random.default_rng(seed)``: the same arguments give the same scene.

    Polygon count: exactly ``1 + 5 * subdivide**2 * n_buildings`` (ground + 5 faces per
    building, each split into subdivide × subdivide quads).
    """
    if int(n_buildings) != n_buildings or n_buildings < 1:
        raise ValueError(
            f"site_scene(n_buildings=...) must be a positive integer, got {n_buildings!r}"
        )
    n = int(n_buildings)
    rng = np.random.default_rng(seed)
    lot = 10.0
    g = math.ceil(math.sqrt(n))
    kinds = ("concrete", "brick", "glass")
    objects = []
    for k in range(n):
        i, j = divmod(k, g)
        fx, fy = rng.uniform(4.0, 8.0, size=2)
        h = rng.uniform(3.0, 25.0)
        ox, oy = rng.uniform(0.05, 0.95, size=2) * (lot - np.array([fx, fy]))
        cx = (i - g / 2) * lot + ox + fx / 2
        cy = (j - g / 2) * lot + oy + fy / 2
        objects.append(
            box(
                (cx, cy, h / 2),
                (fx, fy, h),
                name=f"building-{k}",
                material=kinds[int(rng.integers(len(kinds)))],
                subdivide=subdivide,
                bottom=False,
            )
        )
    side = g * lot + 2 * lot
    ground = floor(side, name="ground", material="ground")
    materials = {
        "ground": material((0.55, 0.55, 0.5)),
        "concrete": material((0.75, 0.73, 0.7)),
        "brick": material((0.7, 0.4, 0.3)),
        "glass": material((0.45, 0.55, 0.65), specular=0.4, shininess=30.0),
    }
    sun = DirectionalLight(direction=np.array([0.8, 0.35, -0.6]), irradiance=1.0)
    return make_scene(
        f"site-{n}x{subdivide}-seed{seed}",
        [ground, *objects],
        materials,
        [sun],
        ambient=0.2,
        background=0.05,
        view_from=(0.5, -1.0, 1.1),
        fov_y_deg=40.0,
    )


def site_parameters(n_polygons: int) -> tuple[int, int]:
    """(n_buildings, subdivide) for :func:`site_scene` giving about ``n_polygons`` polygons.

    Rule: the smallest ``subdivide`` s that keeps the building count at or below 100, then
    ``n_buildings = round((n_polygons - 1) / (5 s²))`` (at least 1). E.g. 100 -> (20, 1) = 101
    polygons, 1,000 -> (50, 2) = 1,001, 10,000 -> (80, 5) = 10,001.
    """
    if int(n_polygons) != n_polygons or n_polygons < 6:
        raise ValueError(
            f"site_parameters(n_polygons=...) must be an integer >= 6, got {n_polygons!r}"
        )
    s = 1
    while (n_polygons - 1) / (5 * s * s) > 100:
        s += 1
    return max(1, round((n_polygons - 1) / (5 * s * s))), s


def site_scene_with_polygons(n_polygons: int, seed: int = 0) -> Scene:
    """A :func:`site_scene` with about ``n_polygons`` polygons (see :func:`site_parameters`)."""
    nb, s = site_parameters(n_polygons)
    return site_scene(nb, seed=seed, subdivide=s)


DEMO_BUMP = {"pattern": "bricks"}


def _demo(bump_material: Material) -> Scene:
    objects = [
        floor(8.0, name="floor", material="bricks"),
        box((-1.2, 0.6, 0.6), (1.2, 1.2, 1.2), name="box-a", material="red"),
        box((1.3, 1.0, 0.9), (0.8, 0.8, 1.8), name="tower", material="blue"),
        box((0.4, -1.4, 0.3), (1.0, 0.6, 0.6), name="box-b", material="green"),
    ]
    materials = {
        "bricks": bump_material,
        "red": material((0.85, 0.3, 0.2), specular=0.3, shininess=40.0),
        "blue": material((0.25, 0.4, 0.85)),
        "green": material((0.3, 0.7, 0.35)),
    }
    lights = [
        PointLight(position=np.array([-2.5, -2.0, 5.0]), intensity=22.0),
        DirectionalLight(direction=np.array([0.6, 0.8, -0.9]), irradiance=0.4),
    ]
    return make_scene("demo", objects, materials, lights, ambient=0.12, view_from=(0.3, -1.0, 0.9))


def demo_document(*, bump: bool = True) -> dict:
    """The JSON document of :func:`demo_scene` (needs no bump-pattern code to build)."""
    from .document import scene_to_dict

    # a specular brick floor: the highlight shows the bumps (Blinn: highlights interact with them)
    doc = scene_to_dict(_demo(material((0.75, 0.7, 0.65), specular=0.25, shininess=20.0)))
    if bump:
        # added to the document, not the Scene: the table itself is only made when loading
        doc["materials"]["bricks"]["bump"] = {
            "table": dict(DEMO_BUMP),
            "repeat": [4.0, 4.0],
            "scale": 0.05,
            "mode": "blinn",
        }
    return doc


def demo_scene(*, bump: bool = True) -> Scene:
    """The embedded scene of ``jaxshade demo``: a bricks-bumped floor, three boxes, a point and a
    directional light, a 256 × 256 camera that sees it all. ``bump=False`` leaves the bump out
    (and so does not need :mod:`jaxshade.scene.patterns`).
    """
    from .document import scene_from_dict

    return scene_from_dict(demo_document(bump=bump), source="<demo>")
