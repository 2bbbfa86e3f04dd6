"""An area light moved in numpy, as :class:`~jaxshade.rendering.params.AreaLightParams` moves
it: the independent side of the area-light derivative checks (``tests/test_area_lights.py``,
``experiments/area_light_accuracy.py``), whose finite differences render these scenes with
the reference path."""

from __future__ import annotations

import numpy as np

from ..scene.model import Scene
from ..scene.rigid import rotation_matrix


def moved_area_light(scene: Scene, k: int, t=(0.0, 0.0, 0.0), w=(0.0, 0.0, 0.0),
                     log_s: float = 0.0, radiance: float | None = None) -> Scene:
    """The scene with area light ``k`` translated by ``t`` (3,), rotated by the rotation
    vector ``w`` (3,, radians) and scaled by exp(``log_s``), both about its outer ring's
    vertex mean, and given ``radiance`` (default: unchanged) -- the parameters of
    ``AreaLightParams``, applied to the light's vertices and holes."""
    lt = scene.lights[k]
    c = np.asarray(lt.vertices, dtype=np.float64).mean(axis=0)
    rot = rotation_matrix(np.asarray(w, dtype=np.float64))

    def move(v):
        return c + np.asarray(t, dtype=np.float64) + np.exp(log_s) * (np.asarray(v) - c) @ rot.T

    return scene.with_light(k, vertices=move(lt.vertices), holes=tuple(move(h) for h in lt.holes),
                            radiance=lt.radiance if radiance is None else radiance)
