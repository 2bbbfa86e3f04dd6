"""Scenes with periodic occluders: where a local light fit aliases by one period.

Each builder returns a validated :class:`~jaxshade.scene.Scene` (z is up, scene units) whose
shadow pattern repeats: a light moved so that every shadow shifts by one period reproduces
most of the image, which is a local minimum of the image loss that exact local gradients
cannot leave (issue 14). They are the test bed of :mod:`jaxshade.fitting.search`.

* :func:`pergola_scene` — parallel horizontal slats on a floor under a sun (directional).
* :func:`picket_fence_scene` — a row of vertical pickets under a point light.
* :func:`louvre_scene` — horizontal blades in front of a wall, under a sun or a point light.

Occluders are single flat quads (one polygon each: the clipper's cost grows with the polygon
count). Every builder takes the light, the number and spacing of the repeating parts and the
image size; the camera comes from :func:`~jaxshade.scene.generators.look_at_bounds` unless
``view_from`` is changed.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .generators import floor, make_scene, material, quad
from .model import DirectionalLight, PointLight, Scene, SceneObject

if TYPE_CHECKING:  # annotations only: strings, never evaluated (__future__)
    from .generators import Vec3


def _light(light: DirectionalLight | PointLight | None, default) -> DirectionalLight | PointLight:
    if light is None:
        return default
    if not isinstance(light, DirectionalLight | PointLight):
        raise TypeError(f"expected a DirectionalLight or PointLight, got {type(light).__name__}")
    return light


def _count(n: object, what: str) -> int:
    if isinstance(n, bool) or not isinstance(n, int) or n < 2:
        raise ValueError(f"{what} must be an int >= 2, got {n!r}")
    return n


def _positive(x: float, what: str) -> float:
    x = float(x)
    if not (np.isfinite(x) and x > 0):
        raise ValueError(f"{what} must be a positive number, got {x!r}")
    return x


def _row(builder: str, n: object, n_name: str, period: float, part: float, part_name: str):
    """(n, period, part width) of a row of ``n`` parts ``part`` wide, ``period`` apart,
    checked: n ≥ 2, both lengths positive, parts narrower than the period (else they touch)."""
    n = _count(n, f"{builder}({n_name}=...)")
    p, w = _positive(period, "period"), _positive(part, part_name)
    if not w < p:
        raise ValueError(f"{builder}: {part_name} {w} must be less than period {p}")
    return n, p, w


def _row_of_quads(n: int, period: float, part: float, yz: tuple[float, float], b: Vec3):
    """``n`` quads ``part`` wide along x, centred on x = 0 and ``period`` apart, each from
    (x0, y, z) spanned by (part, 0, 0) and ``b`` (their front follows the right-hand rule)."""
    quads = []
    for i in range(n):
        x0 = (i - (n - 1) / 2) * period - part / 2
        quads += quad((x0, *yz), (part, 0, 0), b)
    return tuple(quads)


def pergola_scene(
    n_slats: int = 7,
    *,
    period: float = 0.6,
    slat_width: float = 0.25,
    length: float = 3.0,
    height: float = 1.5,
    floor_size: float = 6.0,
    light: DirectionalLight | PointLight | None = None,
    width: int = 128,
    height_px: int | None = None,
    view_from: Vec3 = (0.25, -1.0, 1.4),
) -> Scene:
    """``n_slats`` horizontal slats (quads facing +z, ``slat_width`` × ``length``, along y)
    at height ``height``, their centres ``period`` apart along x, over a square floor of side
    ``floor_size``. Default light: a sun travelling along (0.35, 0.15, -1) (normalised by the
    renderer). Image ``width`` × ``height_px`` (default square)."""
    n, p, w = _row("pergola_scene", n_slats, "n_slats", period, slat_width, "slat_width")
    ln, h = _positive(length, "length"), _positive(height, "height")
    objects = [
        floor(floor_size, name="floor", material="floor"),
        SceneObject("slats", "wood", _row_of_quads(n, p, w, (-ln / 2, h), (0, ln, 0))),
    ]
    sun = _light(light, DirectionalLight(np.array([0.35, 0.15, -1.0]), 1.0))
    return _assemble("pergola", objects, sun, width, height_px, view_from)


def picket_fence_scene(
    n_pickets: int = 8,
    *,
    period: float = 0.45,
    picket_width: float = 0.2,
    picket_height: float = 1.2,
    gap_below: float = 0.1,
    floor_size: float = 6.0,
    light: DirectionalLight | PointLight | None = None,
    width: int = 128,
    height_px: int | None = None,
    view_from: Vec3 = (0.3, -1.0, 1.0),
) -> Scene:
    """A fence of ``n_pickets`` vertical quads (facing -y, toward the default camera) in the
    plane y = 0, ``picket_width`` wide, from z = ``gap_below`` to ``gap_below +
    picket_height``, their centres ``period`` apart along x, on a square floor. Default light:
    a point light behind and above the fence at (0.4, 1.6, 2.6), intensity 8."""
    n, p, w = _row("picket_fence_scene", n_pickets, "n_pickets", period, picket_width,
                   "picket_width")  # fmt: skip
    ph, g = _positive(picket_height, "picket_height"), float(gap_below)
    objects = [
        floor(floor_size, name="floor", material="floor"),
        SceneObject("pickets", "paint", _row_of_quads(n, p, w, (0.0, g), (0, 0, ph))),
    ]
    lamp = _light(light, PointLight(np.array([0.4, 1.6, 2.6]), 8.0))
    return _assemble("picket-fence", objects, lamp, width, height_px, view_from)


def louvre_scene(
    n_blades: int = 6,
    *,
    period: float = 0.4,
    blade_depth: float = 0.25,
    tilt_deg: float = 20.0,
    wall_width: float = 3.0,
    wall_height: float = 3.0,
    standoff: float = 0.45,
    light: DirectionalLight | PointLight | None = None,
    width: int = 128,
    height_px: int | None = None,
    view_from: Vec3 = (0.35, -1.0, 0.35),
) -> Scene:
    """A wall (the plane y = 0, facing -y, ``wall_width`` × ``wall_height``, from z = 0) with
    ``n_blades`` horizontal blades in front of it: quads ``blade_depth`` deep, reaching
    from ``standoff`` in front of the wall toward it, tilted ``tilt_deg`` down toward the
    wall, their fronts ``period`` apart in z. Default light: a sun travelling along
    (0.25, 0.8, -0.55)."""
    n = _count(n_blades, "louvre_scene(n_blades=...)")
    p, d = _positive(period, "period"), _positive(blade_depth, "blade_depth")
    ww, wh = _positive(wall_width, "wall_width"), _positive(wall_height, "wall_height")
    s = _positive(standoff, "standoff")
    if not d <= s:
        raise ValueError(f"louvre_scene: blade_depth {d} must not exceed standoff {s}")
    t = np.radians(float(tilt_deg))
    wall = quad((-ww / 2, 0.0, 0.0), (ww, 0, 0), (0, 0, wh))
    blades = []
    span = 0.8 * ww
    z0 = 0.5 * wh - (n - 1) / 2 * p
    for i in range(n):
        front = np.array([-span / 2, -s, z0 + i * p])
        # from the front edge toward the wall, dropping by tan(tilt) per unit of depth
        back = np.array([0.0, d * np.cos(t), -d * np.sin(t)])
        # a = along x, b = toward the wall: a × b points up (and outward a little)
        blades += quad(front, (span, 0, 0), back)
    objects = [
        SceneObject("wall", "plaster", tuple(wall)),
        SceneObject("blades", "metal", tuple(blades)),
    ]
    sun = _light(light, DirectionalLight(np.array([0.25, 0.8, -0.55]), 1.0))
    return _assemble("louvres", objects, sun, width, height_px, view_from)


def _assemble(name, objects, light, width, height_px, view_from) -> Scene:
    materials = {
        "floor": material((0.7, 0.68, 0.62)),
        "wood": material((0.55, 0.4, 0.25)),
        "paint": material((0.9, 0.9, 0.85)),
        "plaster": material((0.8, 0.78, 0.72)),
        "metal": material((0.5, 0.55, 0.6)),
    }
    used = {o.material for o in objects}
    return make_scene(
        name,
        objects,
        {k: v for k, v in materials.items() if k in used},
        [light],
        ambient=0.15,
        background=0.05,
        view_from=view_from,
        width=int(width),
        height=int(height_px if height_px is not None else width),
    )


__all__ = ["louvre_scene", "pergola_scene", "picket_fence_scene"]
