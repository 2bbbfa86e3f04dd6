"""Scenes lit by area lights: soft shadows to test, measure and show.

Each builder returns a validated :class:`~jaxshade.scene.model.Scene` (z is up, scene units)
with one area light (and, where said, other lights), a floor and a few occluders, seen by a
camera that frames them. They are the named cases of the area-light tests and experiments
(``docs/area-lights.md``):

* :func:`slab_scene` — a square emitter above a slab: the plain penumbra;
* :func:`frame_scene` — a plate with a square hole (the occluder has a hole) under an emitter
  that itself has a hole;
* :func:`tilted_scene` — a tilted emitter beside the floor that reaches below the floor's
  plane, so the floor's horizon cuts it;
* :func:`bumped_scene` — a bump-mapped floor under a low emitter: the bumped normals' tangent
  planes cut the emitter (self-shadowing of the bumps);
* :func:`grazing_scene` — an emitter seen at grazing angles from the floor, far and low;
* :func:`mixed_scene` — the slab under an area light, a point light and a sun at once.
"""

from __future__ import annotations

import numpy as np

from . import generators as g
from .model import AreaLight, Bump, DirectionalLight, PointLight, Scene
from .patterns import bricks


def square_emitter(centre=(0.0, 0.0, 2.2), half: float = 0.7, radiance: float = 6.0, *,
                   normal=(0.0, 0.0, -1.0), two_sided: bool = False,
                   hole: float = 0.0) -> AreaLight:
    """A square emitter of half-width ``half`` centred at ``centre``, its front facing
    ``normal`` (default: down), with a centred square hole of half-width ``hole`` (0: none)."""
    n = np.asarray(normal, dtype=np.float64)
    n = n / np.linalg.norm(n)
    a = np.cross(n, [0.0, 1.0, 0.0] if abs(n[1]) < 0.9 else [1.0, 0.0, 0.0])
    a /= np.linalg.norm(a)
    b = np.cross(n, a)  # (a, b, n) right-handed: a ring a → b → −a → −b is CCW about n

    def ring(h):
        return np.asarray(centre, np.float64) + h * np.array([a + b, -a + b, -a - b, a - b])

    holes = (ring(hole)[::-1],) if hole > 0 else ()
    return AreaLight(vertices=ring(half), radiance=float(radiance), holes=holes,
                     two_sided=two_sided)  # fmt: skip


def _materials() -> dict:
    return {"floor": g.material((0.8, 0.8, 0.8)), "wood": g.material((0.6, 0.45, 0.3))}


def slab_scene(width: int = 96, *, lights: tuple | None = None) -> Scene:
    """A 1.2 × 0.8 × 0.2 slab at height 1 over a 6 × 6 floor, under a 1.4 × 1.4 emitter at
    height 2.2 facing down (radiance 6)."""
    objects = [g.floor(6.0, name="floor", material="floor"),
               g.box((0.0, 0.0, 1.1), (1.2, 0.8, 0.2), name="slab", material="wood")]
    return g.make_scene("slab", objects, _materials(),
                        list(lights) if lights else [square_emitter()],
                        width=width, height=width)  # fmt: skip


def frame_scene(width: int = 96) -> Scene:
    """A square plate (1.6 × 1.6) with a 0.6 × 0.6 hole at height 1.2 over the floor, under
    an emitter with a hole of its own (half-widths 0.8 and 0.3) at height 2.6."""
    from .model import Polygon, SceneObject

    z = 1.2
    outer = np.array([[-0.8, -0.8, z], [0.8, -0.8, z], [0.8, 0.8, z], [-0.8, 0.8, z]])
    hole = np.array([[-0.3, -0.3, z], [-0.3, 0.3, z], [0.3, 0.3, z], [0.3, -0.3, z]])
    plate = SceneObject("frame", "wood", (Polygon(vertices=outer, holes=(hole,),
                                                  two_sided=True),))  # fmt: skip
    objects = [g.floor(6.0, name="floor", material="floor"), plate]
    light = square_emitter((0.1, 0.05, 2.6), 0.8, 5.0, hole=0.3)
    return g.make_scene("frame", objects, _materials(), [light], width=width, height=width)


def tilted_scene(width: int = 96) -> Scene:
    """A 2 × 1.2 emitter beside a 4 × 4 floor, tilted 50° from vertical to face it and
    reaching 0.4 below the floor's plane (the floor's horizon cuts it), with a cube on the
    floor casting a soft shadow away from it."""
    e_dir = np.array([-np.sin(np.radians(50)), 0.0, -np.cos(np.radians(50))])  # the front
    centre = np.array([2.6, 0.0, 0.5])
    up = np.cross(e_dir, [0.0, 1.0, 0.0])
    up /= np.linalg.norm(up)
    side = np.array([0.0, 1.0, 0.0])
    ring = centre + np.array([1.0 * side + 0.6 * up, -1.0 * side + 0.6 * up,
                              -1.0 * side - 0.6 * up, 1.0 * side - 0.6 * up])  # fmt: skip
    if np.cross(ring[1] - ring[0], ring[2] - ring[1]) @ e_dir < 0:
        ring = ring[::-1]
    lowest = float(ring[:, 2].min())
    ring = ring + np.array([0.0, 0.0, -0.4 - lowest])  # its lowest edge 0.4 below z = 0
    light = AreaLight(vertices=ring, radiance=4.0)
    objects = [g.floor(4.0, name="floor", material="floor"),
               g.box((0.6, 0.2, 0.35), 0.7, name="cube", material="wood")]
    return g.make_scene("tilted", objects, _materials(), [light], width=width, height=width,
                        view_from=(-0.9, -1.0, 0.9))  # fmt: skip


def bumped_scene(width: int = 96, table_size: int = 16) -> Scene:
    """A bricks-bump-mapped 4 × 4 floor (scale 0.08, repeat 4 × 4) under an emitter low on
    one side (its centre 0.6 above the floor, tilted toward it), a small box beside it."""
    table = bricks(table_size)
    bump = Bump(table, repeat=(4.0, 4.0), scale=0.08, mode="blinn",
                source={"pattern": "bricks", "size": table_size})  # fmt: skip
    mats = _materials()
    mats["floor"] = g.material((0.75, 0.7, 0.65), bump=bump)
    floor = g.floor(4.0, name="floor", material="floor", uv=True)
    objects = [floor, g.box((-0.3, 0.4, 0.25), 0.5, name="box", material="wood")]
    light = square_emitter((1.2, -0.2, 0.6), 0.5, 8.0, normal=(-0.8, 0.2, -0.55))
    return g.make_scene("bumped", objects, mats, [light], width=width, height=width)


def grazing_scene(width: int = 96) -> Scene:
    """A 3 × 0.6 emitter 8 units away, 0.5 above the floor's plane and facing it at 86° from
    its normal: every floor point sees it at grazing angles; a wall segment shades part."""
    light = square_emitter((8.0, 0.0, 0.5), 0.3, 40.0,
                           normal=(-np.cos(np.radians(4)), 0.0, -np.sin(np.radians(4))))
    v = light.vertices
    stretch = np.array([1.0, 5.0, 1.0])  # 0.6 wide across, 3 along y
    light = AreaLight(vertices=(v - v.mean(axis=0)) * stretch + v.mean(axis=0),
                      radiance=light.radiance)  # fmt: skip
    wall = g.box((0.5, -0.6, 0.3), (0.1, 1.0, 0.6), name="wall", material="wood")
    objects = [g.floor(4.0, name="floor", material="floor"), wall]
    return g.make_scene("grazing", objects, _materials(), [light], width=width, height=width)


def mixed_scene(width: int = 96) -> Scene:
    """:func:`slab_scene` lit by its area light, a point light and a sun."""
    lights = (square_emitter(radiance=4.0), PointLight(np.array([-1.5, 1.2, 3.0]), 6.0),
              DirectionalLight(np.array([0.3, 0.5, -1.0]), 0.4))  # fmt: skip
    return slab_scene(width, lights=lights)
