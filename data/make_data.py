"""Regenerate the bundled scenes and bump tables in ``data/`` (deterministic; safe to rerun).

    .venv/bin/python data/make_data.py

Every scene is built with :mod:`jaxshade.scene.generators`, validated, written with
:func:`jaxshade.scene.document.save_scene` (canonical form), then read back to check that it loads
and round-trips. ``data/README.md`` says what each file shows. """

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

from jaxshade.io.atomic import atomic_output, atomic_write_text
from jaxshade.scene import generators as g
from jaxshade.scene import penumbra
from jaxshade.scene.document import dumps, load_scene, read_table, save_scene, scene_to_dict
from jaxshade.scene.model import Bump, DirectionalLight, PointLight, Polygon, Scene, SceneObject

DATA = Path(__file__).resolve().parent


def _p(x: float, y: float, z: float) -> list[float]:
    return [x, y, z]


# ---- bump tables ------------------------------------------------------------------------------


def bricks_table(h: int = 64, w: int = 64, mortar: float = 3.0) -> np.ndarray:
    """One period of running-bond bricks: two courses of h/2 rows, one brick w long per course
    (the second course offset by half a brick). F = 1 on a brick, ramping to 0 in the joints."""
    r = np.arange(h)[:, None] + 0.5
    c = np.arange(w)[None, :] + 0.5
    course = h / 2
    dh = np.abs(((r + course / 2) % course) - course / 2)  # distance to the bed joint
    shift = np.where((r // course) % 2 == 1, w / 2, 0.0)
    dv = np.abs(((c + shift + w / 2) % w) - w / 2)  # distance to the head joint
    d = np.minimum(dh, dv)
    return np.clip((d - 0.5) / mortar, 0.0, 1.0)


def dimples_table(n: int = 16) -> list[list[float]]:
    """A round dimple in the middle of one n × n period (F = 1 outside, 0 at the centre)."""
    x = (np.arange(n) + 0.5) / n - 0.5
    r = np.hypot(x[None, :], x[:, None])
    t = np.clip(r / 0.35, 0.0, 1.0)
    f = 0.5 - 0.5 * np.cos(np.pi * t)
    return [[round(float(v), 4) for v in row] for row in f]


def write_png16(path: Path, table: np.ndarray) -> None:
    from skimage import io as skio

    img = np.round(np.clip(table, 0.0, 1.0) * 65535).astype(np.uint16)
    with atomic_output(path) as tmp:
        skio.imsave(tmp, img, check_contrast=False)


# ---- scenes ---------------------------------------------------------------------------------

M = g.material


def cube_on_floor() -> Scene:
    return g.make_scene(
        "cube-on-floor",
        [g.floor(6.0), g.box((0, 0, 0.5), 1.0, name="cube", material="box")],
        {"floor": M((0.8, 0.8, 0.8)), "box": M((0.9, 0.35, 0.2), specular=0.3, shininess=40.0)},
        [PointLight(position=np.array([-1.5, 1.0, 3.5]), intensity=10.0)],
    )


def _boxes() -> list[SceneObject]:
    return [
        g.floor(8.0),
        g.box((-1.4, 0.8, 0.5), (1.0, 1.0, 1.0), name="box-a", material="red"),
        g.box((1.2, 1.2, 0.9), (0.8, 0.8, 1.8), name="tower", material="blue"),
        g.box((0.3, -1.2, 0.35), (1.4, 0.6, 0.7), name="slab", material="green"),
    ]


_BOX_MATERIALS = {
    "floor": M((0.8, 0.8, 0.8)),
    "red": M((0.85, 0.3, 0.2), specular=0.2, shininess=30.0),
    "blue": M((0.25, 0.4, 0.85)),
    "green": M((0.3, 0.7, 0.35)),
}

_LIGHTS = [
    PointLight(position=np.array([-2.5, -2.0, 4.5]), intensity=22.0),
    DirectionalLight(direction=np.array([0.7, 0.5, -1.0]), irradiance=0.8),
    PointLight(position=np.array([2.8, -1.5, 3.0]), intensity=14.0),
    DirectionalLight(direction=np.array([-0.6, 0.9, -0.8]), irradiance=0.8),
]


def n_lights(k: int) -> Scene:
    name = {2: "two-lights", 3: "three-lights", 4: "four-lights"}[k]
    # each light alone gives roughly 0.8 on the floor; scaled so that together they give ~1
    scale = 1.2 / k
    lights = [
        PointLight(position=lt.position, intensity=lt.intensity * scale)
        if isinstance(lt, PointLight)
        else DirectionalLight(direction=lt.direction, irradiance=lt.irradiance * scale)
        for lt in _LIGHTS[:k]
    ]
    return g.make_scene(name, _boxes(), dict(_BOX_MATERIALS), lights, ambient=0.1)


def site() -> Scene:
    s = g.site_scene(36, seed=0, subdivide=2)  # 1 + 5 * 4 * 36 = 721 polygons
    return Scene(**{**s.__dict__, "name": "site"})


def _plank(a: np.ndarray, b: np.ndarray, za: float, zb: float, width: float) -> Polygon:
    """A flat rectangle over the segment a -> b (2D), rising from za to zb, facing up."""
    d = (b - a) / np.linalg.norm(b - a)
    perp = np.array([-d[1], d[0]]) * width / 2
    pts = [(a - perp, za), (b - perp, zb), (b + perp, zb), (a + perp, za)]
    return Polygon(vertices=np.array([[p[0], p[1], z] for p, z in pts]))


def cyclic() -> Scene:
    # three planks along the sides of a triangle, extended past its corners; each is low at its
    # start and high at its end, so at every corner plank k passes over plank k+1: a cycle
    tri = [np.array([math.cos(t), math.sin(t)]) for t in np.radians([90.0, 210.0, 330.0])]
    objs = [g.floor(6.0)]
    for k in range(3):
        a, b = tri[k], tri[(k + 1) % 3]
        d = (b - a) / np.linalg.norm(b - a)
        plank = _plank(a - 0.6 * d, b + 0.6 * d, 1.0, 1.6, 0.3)
        objs.append(SceneObject(name=f"plank-{k}", material=f"plank-{k}", polygons=(plank,)))
    mats = {
        "floor": M((0.8, 0.8, 0.8)),
        "plank-0": M((0.9, 0.3, 0.25)),
        "plank-1": M((0.3, 0.8, 0.3)),
        "plank-2": M((0.3, 0.4, 0.9)),
    }
    light = PointLight(position=np.array([0.2, -0.3, 6.0]), intensity=22.0)
    return g.make_scene("cyclic", objs, mats, [light], view_from=(0.3, -1.0, 1.2))


def interpenetrating() -> Scene:
    # A: x in [-1, 1], y in [-0.6, 0.6] on z = 1 + 0.3 x;  B: x in [-0.5, 0.5], y in [-1, 1] on
    # z = 1 - 0.5 y. They cross along 0.3 x = -0.5 y, a segment inside both.
    def on_plane(xy: list[tuple[float, float]], f) -> Polygon:
        return Polygon(vertices=np.array([[x, y, f(x, y)] for x, y in xy]), two_sided=True)

    a = on_plane([(-1, -0.6), (1, -0.6), (1, 0.6), (-1, 0.6)], lambda x, y: 1 + 0.3 * x)
    b = on_plane([(-0.5, -1), (0.5, -1), (0.5, 1), (-0.5, 1)], lambda x, y: 1 - 0.5 * y)
    objs = [
        g.floor(6.0),
        SceneObject(name="sheet-a", material="orange", polygons=(a,)),
        SceneObject(name="sheet-b", material="teal", polygons=(b,)),
    ]
    mats = {
        "floor": M((0.8, 0.8, 0.8)),
        "orange": M((0.9, 0.55, 0.2)),
        "teal": M((0.2, 0.65, 0.7)),
    }
    light = PointLight(position=np.array([1.2, -1.0, 5.0]), intensity=14.0)
    return g.make_scene("interpenetrating", objs, mats, [light])


def holes() -> Scene:
    z = 1.5
    outer = [(-1.5, -1.5), (1.5, -1.5), (1.5, 0.0), (0.0, 0.0), (0.0, 1.5), (-1.5, 1.5)]
    # holes written clockwise seen from the front (+z), as the loader would normalise them
    h0 = [(-1.0, -1.0), (-1.0, -0.3), (-0.3, -0.3), (-0.3, -1.0)]
    h1 = [(-1.0, 0.5), (-1.0, 1.0), (-0.5, 1.0), (-0.5, 0.5)]

    def ring(xy: list[tuple[float, float]]) -> np.ndarray:
        return np.array([[x, y, z] for x, y in xy])

    plate = Polygon(vertices=ring(outer), holes=(ring(h0), ring(h1)))
    objs = [g.floor(6.0), SceneObject(name="plate", material="plate", polygons=(plate,))]
    mats = {"floor": M((0.8, 0.8, 0.8)), "plate": M((0.7, 0.6, 0.9))}
    light = PointLight(position=np.array([0.4, -0.3, 6.0]), intensity=20.0)
    return g.make_scene("holes", objs, mats, [light], view_from=(0.4, -1.0, 1.3))


def bump_plane() -> Scene:
    rel = "bumps/bricks.png"
    bump = Bump(
        table=read_table(rel, base_dir=str(DATA)), repeat=(4.0, 8.0), scale=0.03, source=rel
    )
    objs = [
        g.floor(4.0, name="wall", material="bricks"),
        g.box((0.6, 0.4, 0.25), 0.5, name="block", material="block"),
    ]
    mats = {"bricks": M((0.75, 0.45, 0.35), bump=bump), "block": M((0.6, 0.6, 0.65))}
    light = PointLight(position=np.array([-3.0, -1.5, 2.5]), intensity=8.0)
    return g.make_scene("bump-plane", objs, mats, [light], view_from=(0.2, -1.0, 1.0))


def bump_sphere() -> Scene:
    rows = dimples_table(16)
    bump = Bump(table=np.array(rows), repeat=(12.0, 6.0), scale=0.02, source=rows)
    objs = [g.floor(5.0), g.uv_sphere((0, 0, 1.0), 1.0, 24, 12, material="golf")]
    mats = {
        "floor": M((0.8, 0.8, 0.8)),
        "golf": M((0.92, 0.92, 0.9), specular=0.3, shininess=25.0, bump=bump),
    }
    light = PointLight(position=np.array([-2.0, -2.5, 4.0]), intensity=11.0)
    return g.make_scene("bump-sphere", objs, mats, [light], view_from=(0.2, -1.0, 0.6))


SCENES = {
    "cube-on-floor.json": cube_on_floor,
    "two-lights.json": lambda: n_lights(2),
    "three-lights.json": lambda: n_lights(3),
    "four-lights.json": lambda: n_lights(4),
    "site.json": site,
    "cyclic.json": cyclic,
    "interpenetrating.json": interpenetrating,
    "holes.json": holes,
    "bump-plane.json": bump_plane,
    "bump-sphere.json": bump_sphere,
    "penumbra.json": lambda: penumbra.slab_scene(128),
}


def main() -> int:
    (DATA / "bumps").mkdir(exist_ok=True)
    write_png16(DATA / "bumps" / "bricks.png", bricks_table())
    for fname, build in SCENES.items():
        path = DATA / fname
        scene = build()
        save_scene(scene, path)
        back = load_scene(path)
        if scene_to_dict(back) != scene_to_dict(scene):
            raise SystemExit(f"{fname}: does not round-trip")
        print(f"{fname}: {sum(len(o.polygons) for o in scene.objects)} polygons", file=sys.stderr)
    # the demo keeps its bump as a pattern spec; loading it needs jaxshade.scene.patterns
    atomic_write_text(DATA / "demo.json", dumps(g.demo_document()))
    print("demo.json: written from generators.demo_document()", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
