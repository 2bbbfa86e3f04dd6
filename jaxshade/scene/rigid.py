"""Rigid motions with uniform scale of scene objects, in numpy (the JAX twin: ``motion.py``).

A motion of an object is (t, w, s): translation t (3,), rotation as an axis-angle vector w (3,)
in radians, uniform scale s > 0, all about the object's vertex centroid c (the mean of its
distinct ring vertices, :func:`object_centroid`)::

    x' = c + t + s R(w) (x − c)

This module moves the *scene* (a new :class:`~jaxshade.scene.Scene`, every vertex recomputed),
so the reference path and the exact clipper see the moved polygons from scratch; it shares no
code with the JAX geometry, which moves the topology's planes instead.
"""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # annotations only: strings, never evaluated (__future__); the scene's own
    # Scene.with_motion calls this module, so it imports the model for annotations only
    from jaxtyping import Float

    from .model import Polygon, Scene, SceneObject


def object_centroid(obj: SceneObject) -> Float[np.ndarray, "3"]:
    """The mean of the object's distinct ring vertices (outer rings and holes), scene units.

    A vertex shared by several polygons (a box corner) counts once."""
    pts = np.concatenate([r for p in obj.polygons for r in p.rings]).astype(np.float64)
    return np.unique(pts, axis=0).mean(axis=0)


def rotation_matrix(w: Float[np.ndarray, "3"]) -> Float[np.ndarray, "3 3"]:
    """R(w) = exp([w]×) by Rodrigues' formula: rotation by |w| radians about w / |w|."""
    w = np.asarray(w, dtype=np.float64).reshape(3)
    theta = float(np.linalg.norm(w))
    if theta == 0.0:
        return np.eye(3)
    k = w / theta
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + np.sin(theta) * kx + (1.0 - np.cos(theta)) * (kx @ kx)


def object_index(scene: Scene, name: str | int) -> int:
    """The index of object ``name`` (a name, or an index) in ``scene.objects``.

    Raises ``ValueError`` naming the known objects when there is no such object."""
    if isinstance(name, (int, np.integer)) and not isinstance(name, bool):
        if -len(scene.objects) <= int(name) < len(scene.objects):
            return int(name) % len(scene.objects)
    else:
        for i, obj in enumerate(scene.objects):
            if obj.name == name:
                return i
    known = ", ".join(o.name for o in scene.objects)
    raise ValueError(f"no object {name!r} in the scene (objects: {known})")


def _moved_polygon(poly: Polygon, c, t, s, rot) -> Polygon:
    def pt(x):
        return c + t + s * ((np.asarray(x, dtype=np.float64) - c) @ rot.T)

    normals = None if poly.normals is None else np.asarray(poly.normals, np.float64) @ rot.T
    return replace(poly, vertices=pt(poly.vertices), holes=tuple(pt(h) for h in poly.holes),
                   normals=normals, lit=None)  # fmt: skip


def moved_scene(
    scene: Scene,
    name: str | int,
    *,
    translation=(0.0, 0.0, 0.0),
    rotation=(0.0, 0.0, 0.0),
    scale: float = 1.0,
) -> Scene:
    """``scene`` with object ``name`` moved by x' = c + t + s R(w)(x − c) (module docstring).

    Vertices, holes and vertex normals move (normals rotate); uv coordinates stay. Shadowed
    detail (``lit``) of the moved object is dropped (it no longer holds). The identity motion
    returns ``scene`` itself. Raises ``ValueError`` for an unknown object, a vector that is not
    3 finite numbers or a scale that is not a finite number > 0.
    """
    i = object_index(scene, name)
    t = np.asarray(translation, dtype=np.float64).reshape(-1)
    w = np.asarray(rotation, dtype=np.float64).reshape(-1)
    for what, v in (("translation", t), ("rotation", w)):
        if v.shape != (3,) or not np.all(np.isfinite(v)):
            raise ValueError(f"moved_scene: {what} must be 3 finite numbers, got {v.tolist()}")
    s = float(scale)
    if not (np.isfinite(s) and s > 0):
        raise ValueError(f"moved_scene: scale must be a finite number > 0, got {scale!r}")
    if not np.any(t) and not np.any(w) and s == 1.0:
        return scene
    obj = scene.objects[i]
    c = object_centroid(obj)
    rot = rotation_matrix(w)
    polys = tuple(_moved_polygon(p, c, t, s, rot) for p in obj.polygons)
    objects = list(scene.objects)
    objects[i] = replace(obj, polygons=polys)
    return replace(scene, objects=tuple(objects))
