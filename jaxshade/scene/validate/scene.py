"""Pass 2: :func:`validate_scene`, every rule of the scene format on a built scene."""

from __future__ import annotations

import numpy as np

from ..model import AreaLight, Polygon, Scene, newell_normal
from . import limits
from .geometry import check_geometry
from .messages import fail
from .polygons import check_polygon_arrays
from .values import check_scene_values


def validate_scene(scene: Scene, source: str | None = None) -> None:
    """Check every rule of the scene format on a built scene; raise SceneError at the first flaw.

    Order: values (:mod:`~jaxshade.scene.validate.values`), then per object its name, material and
    polygon arrays (:mod:`~jaxshade.scene.validate.polygons`) against the vertex cap, then the
    geometric polygon rules (:mod:`~jaxshade.scene.validate.geometry`).

    Args:
        scene: the scene (from :func:`jaxshade.scene.document.load_scene` or built in code).
        source: the file name for messages (default: ``scene.source_path`` or ``"<scene>"``).
    """
    src = source or scene.source_path or "<scene>"
    check_scene_values(scene, src)
    polys = _objects(scene, src)
    if not polys:
        raise fail(src, "", "the scene has no polygons")
    emitters = [(k, Polygon(vertices=np.asarray(lt.vertices), holes=tuple(lt.holes)))
                for k, lt in enumerate(scene.lights) if isinstance(lt, AreaLight)]  # fmt: skip
    check_geometry(polys, src, emitters)


def _objects(scene: Scene, src: str) -> list[tuple[str, int, Polygon]]:
    """Unique names, known materials, polygon arrays, the vertex cap, uv where bumped."""
    names: dict[str, int] = {}
    polys: list[tuple[str, int, Polygon]] = []
    n_vert = 0
    for oi, obj in enumerate(scene.objects):
        ow = f"object {obj.name!r}"
        if obj.name in names:
            raise fail(src, ow, f"duplicate object name (objects {names[obj.name]} and {oi})")
        names[obj.name] = oi
        if obj.material not in scene.materials:
            known = ", ".join(repr(m) for m in scene.materials) or "none: materials is empty"
            raise fail(src, ow, f"unknown material {obj.material!r} (known: {known})")
        bump = scene.materials[obj.material].bump is not None
        for pi, p in enumerate(obj.polygons):
            w = f"{ow} polygon {pi}"
            n_vert += check_polygon_arrays(p, src, w, len(scene.lights))
            if n_vert > limits.MAX_VERTICES:
                cap = limits.MAX_VERTICES
                raise fail(src, w, f"too many vertices: more than {cap} in the scene (cap)")
            if bump and p.uv is None:
                raise fail(
                    src, w, f"material {obj.material!r} has a bump table but the polygon has no uv"
                )
            polys.append((obj.name, pi, p))
    return polys


def scene_warnings(scene: Scene) -> list[str]:
    """What is valid but likely a mistake, one line each, naming the light: a one-sided area
    light whose front faces away from every polygon (every vertex of the scene on or behind
    its plane) lights nothing."""
    out = []
    pts = np.concatenate([r for o in scene.objects for p in o.polygons for r in p.rings])
    for k, lt in enumerate(scene.lights):
        if not isinstance(lt, AreaLight) or lt.two_sided:
            continue
        ring = np.asarray(lt.vertices, dtype=np.float64)
        n = newell_normal(ring)
        if not np.any((pts - ring.mean(axis=0)) @ n > 0):
            out.append(f"light {k}: the area light's front faces away from every polygon "
                       "(it lights nothing; its vertices run clockwise seen from the scene?)")
    return out
