"""Tiny scene builders shared by the tests: quads, polygons, boxes and a one-material scene.

Import as ``from builders import ...``: ``tests/`` is on pytest's ``pythonpath``
(``pyproject.toml``). For a data scene at another size use ``scene.with_size(n)``; for a
moved light ``scene.with_light(k, position=...)`` (:class:`jaxshade.scene.Scene`).
"""

from __future__ import annotations

import numpy as np

from jaxshade.scene.model import (
    Camera,
    DirectionalLight,
    Material,
    PointLight,
    Polygon,
    Scene,
    SceneObject,
)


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


def rect(x0, y0, x1, y1, z=0.0) -> np.ndarray:
    """(4, 3) vertices of an axis-aligned rectangle at height z, counter-clockwise seen from
    above (+z front)."""
    return np.array([[x0, y0, z], [x1, y0, z], [x1, y1, z], [x0, y1, z]], dtype=float)


def make_scene(
    groups,
    lights,
    *,
    eye=(0.0, -8.0, 5.0),
    target=(0.0, 0.0, 0.0),
    size: int = 64,
    fov: float = 40.0,
    ambient: float = 0.1,
    background: float = 0.0,
    materials: dict[str, Material] | None = None,
    object_materials=None,
    name: str = "t",
) -> Scene:
    """groups: list of lists of polygons (one object each); lights: ("point", xyz, I) or
    ("dir", d, E) tuples, or :class:`PointLight` / :class:`DirectionalLight` objects.

    ``materials`` defaults to one grey material "m"; ``object_materials`` (one name per group)
    defaults to "m" for every object. The camera looks from ``eye`` at ``target`` (+z up) with a
    ``fov`` degree vertical field of view, ``size`` x ``size`` pixels.
    """
    mats = materials or {"m": Material(albedo=np.array([0.8, 0.8, 0.8]))}
    names = ["m"] * len(groups) if object_materials is None else list(object_materials)
    objs = tuple(
        SceneObject(name=f"o{k}", material=m, polygons=tuple(g))
        for k, (g, m) in enumerate(zip(groups, names, strict=True))
    )
    ls = []
    for light in lights:
        if isinstance(light, (PointLight, DirectionalLight)):
            ls.append(light)
            continue
        kind, v, s = light
        v = np.asarray(v, dtype=np.float64)
        ls.append(PointLight(v, s) if kind == "point" else DirectionalLight(v, s))
    cam = Camera(
        eye=np.asarray(eye, float),
        target=np.asarray(target, float),
        up=np.array([0.0, 0.0, 1.0]),
        fov_y_deg=fov,
        width=size,
        height=size,
    )
    return Scene(
        name=name,
        ambient=ambient,
        background=background,
        materials=mats,
        objects=objs,
        lights=tuple(ls),
        camera=cam,
    )
