"""Pass 2, values: numbers and ranges of a built scene (materials, bump, lights, camera).

Each check raises the one-line :class:`~jaxshade.errors.SceneError` at the first flaw. The
array reader :func:`check_array` (shape and finiteness) serves the polygon checks too.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..model import AreaLight, Bump, DirectionalLight, Material, PointLight, Scene
from . import limits
from .messages import fail, vec


def is_int(v: Any) -> bool:
    """A Python or numpy integer (not a bool)."""
    return isinstance(v, int | np.integer) and not isinstance(v, bool | np.bool_)


def finite_num(v: Any) -> bool:
    """A finite Python or numpy number (not a bool)."""
    return isinstance(v, int | float | np.number) and not isinstance(v, bool) and math.isfinite(v)


def check_array(a: Any, shape: tuple, src: str, where: str, name: str) -> np.ndarray:
    """``a`` as a float64 array of ``shape`` (None = any length) with finite entries."""
    arr = np.asarray(a)
    if (
        arr.dtype.kind not in "fiu"
        or arr.ndim != len(shape)
        or any(s is not None and s != t for s, t in zip(shape, arr.shape, strict=True))
    ):
        want = "(" + ", ".join("n" if s is None else str(s) for s in shape) + ")"
        raise fail(src, where, f"{name} must be a float array of shape {want}, got {arr.shape}")
    arr = arr.astype(np.float64)
    bad = ~np.isfinite(arr)
    if bad.any():
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        raise fail(src, where, f"{name}{list(idx)} is {arr[idx]!r}, not finite")
    return arr


def check_scene_values(scene: Scene, src: str) -> None:
    """Ambient, background, every material, every light and the camera, in that order."""
    if not finite_num(scene.ambient) or scene.ambient < 0:
        raise fail(src, "", f"ambient must be a finite number >= 0, got {scene.ambient!r}")
    if not finite_num(scene.background) or scene.background < 0:
        raise fail(src, "", f"background must be a finite number >= 0, got {scene.background!r}")
    for name, m in scene.materials.items():
        check_material(m, src, f"material {name!r}")
    for k, light in enumerate(scene.lights):
        check_light(light, src, f"light {k}")
    check_camera(scene, src)


def check_material(m: Material, src: str, w: str) -> None:
    """Albedo in [0, 1]³, specular >= 0, shininess > 0, then the bump parameters."""
    alb = check_array(m.albedo, (3,), src, w, "albedo")
    if (alb < 0).any() or (alb > 1).any():
        raise fail(src, w, f"albedo {vec(alb)} outside [0, 1]")
    if not finite_num(m.specular) or m.specular < 0:
        raise fail(src, w, f"specular must be >= 0, got {m.specular!r}")
    if not finite_num(m.shininess) or m.shininess <= 0:
        raise fail(src, w, f"shininess must be > 0, got {m.shininess!r}")
    if m.bump is not None:
        check_bump(m.bump, src, f"{w} bump")


def check_bump(b: Bump, src: str, w: str) -> None:
    """A finite 2-D table of at least 2 × 2 entries, positive repeat, finite scale, a known
    mode, filter >= 0."""
    t = np.asarray(b.table)
    if t.ndim != 2 or t.size == 0:
        raise fail(src, w, f"table must be a non-empty 2-D array, got shape {t.shape}")
    if min(t.shape) < 2:  # a row or a column alone has no neighbour to difference along it
        raise fail(src, w, f"table must be at least 2 x 2 (rows x columns), got {t.shape[0]} x "
                           f"{t.shape[1]}")  # fmt: skip
    check_array(t, (None, None), src, w, "table")
    rep = np.asarray(b.repeat, dtype=object)
    if rep.shape != (2,) or not all(finite_num(r) and r > 0 for r in rep):
        raise fail(src, w, f"repeat must be two positive numbers, got {b.repeat!r}")
    if not finite_num(b.scale):
        raise fail(src, w, f"scale must be finite, got {b.scale!r}")
    if b.mode not in limits.BUMP_MODES:
        raise fail(src, w, f"mode {b.mode!r} is not one of {', '.join(limits.BUMP_MODES)}")
    if not finite_num(b.filter) or b.filter < 0:
        raise fail(src, w, f"filter must be >= 0, got {b.filter!r}")


def check_light(light: Any, src: str, w: str) -> None:
    """A point light (finite position, intensity > 0), a directional one (non-zero
    direction, irradiance > 0) or an area light (radiance >= 0; its ring is checked with the
    polygons' geometric rules, :func:`jaxshade.scene.validate.geometry.check_geometry`)."""
    if isinstance(light, PointLight):
        check_array(light.position, (3,), src, w, "position")
        if not finite_num(light.intensity) or light.intensity <= 0:
            raise fail(src, w, f"intensity must be > 0, got {light.intensity!r}")
    elif isinstance(light, DirectionalLight):
        d = check_array(light.direction, (3,), src, w, "direction")
        if not np.any(d):
            raise fail(src, w, f"direction {vec(d)} has zero length")
        if not finite_num(light.irradiance) or light.irradiance <= 0:
            raise fail(src, w, f"irradiance must be > 0, got {light.irradiance!r}")
    elif isinstance(light, AreaLight):
        if not finite_num(light.radiance) or light.radiance < 0:
            raise fail(src, w, f"radiance must be >= 0, got {light.radiance!r}")
    else:
        raise fail(src, w, f"unknown light type {type(light).__name__}")


def check_camera(scene: Scene, src: str) -> None:
    """Eye != target, up not parallel to the view, fov in (0, 180), a positive image size
    no larger than ``limits.MAX_IMAGE_SIDE`` on either side."""
    c = scene.camera
    w = "camera"
    eye = check_array(c.eye, (3,), src, w, "eye")
    target = check_array(c.target, (3,), src, w, "target")
    up = check_array(c.up, (3,), src, w, "up")
    f = target - eye
    if np.linalg.norm(f) <= 1e-12 * max(1.0, float(np.linalg.norm(eye))):
        raise fail(src, w, f"eye {vec(eye)} equals target {vec(target)}")
    nu = float(np.linalg.norm(up))
    if nu == 0:
        raise fail(src, w, "up has zero length")
    s = float(np.linalg.norm(np.cross(f / np.linalg.norm(f), up / nu)))
    if s <= 1e-9:
        raise fail(src, w, f"up {vec(up)} is parallel to the view direction {vec(f)}")
    if not finite_num(c.fov_y_deg) or not 0 < c.fov_y_deg < 180:
        raise fail(src, w, f"fov_y_deg {c.fov_y_deg!r} is not in (0, 180)")
    side = limits.MAX_IMAGE_SIDE
    for k in ("width", "height"):
        v = getattr(c, k)
        if not is_int(v) or v <= 0:
            raise fail(src, w, f"{k} must be a positive integer, got {v!r}")
        if v > side:
            raise fail(src, w, f"image {c.width}x{c.height} is larger than {side}x{side}")
