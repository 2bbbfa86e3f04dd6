"""Bump-fit test scenes: a uv-mapped square plane seen frontally or in perspective.

The plane is the square [-1, 1]² in z = 0 with uv = (x + 1, y + 1) / 2, one material ``"bumps"``
whose table (h rows, w columns) is mapped ``repeat = (ru, rv)`` times over it (so the plane
shows ru·w × rv·h texels). The camera looks at the plane's centre from ``elevation_deg`` above
the plane (90 = frontal) at distance ``distance``, from the −y side; the pinhole's vertical
field of view is chosen so that the whole plane is in view. Three point lights at 45°
elevation, 120° apart in azimuth, make one-light targets for photometric-stereo fits
(``jaxshade fit-bump`` with one TARGET per light).

:func:`perspective_bump_scene` with its defaults is the case of issue 14: a 24 × 40 table,
repeat (2, 3), 96 × 80 images, seen 35° above the plane — far texels are smaller than a
pixel, so some texels are seen by no pixel centre and the images determine only part of the
table (``jaxshade.fitting.identifiability``).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .model import Bump, Camera, Material, PointLight, Polygon, Scene, SceneObject


def _lights(n: int = 3, elevation_deg: float = 45.0, dist: float = 4.0) -> tuple:
    e = np.radians(elevation_deg)
    out = []
    for k in range(n):
        a = np.radians(90.0 + 360.0 * k / n)
        p = dist * np.array([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)])
        out.append(PointLight(p, 0.7 * dist**2))
    return tuple(out)


def bump_plane_scene(
    table_shape: tuple[int, int] = (24, 40),
    *,
    repeat: tuple[float, float] = (2.0, 3.0),
    size: tuple[int, int] = (96, 80),
    elevation_deg: float = 35.0,
    distance: float = 4.0,
    scale: float = 0.05,
    n_lights: int = 3,
    fov_y_deg: float | None = None,
    half_size: float = 1.0,
) -> Scene:
    """The bump plane (see the module docstring) with a zero table of ``table_shape`` (h, w).

    ``size`` is (width, height) in pixels; ``elevation_deg`` in (0, 90] the camera's angle
    above the plane; ``scale`` the bump height per table unit; ``half_size`` the plane's
    half-width; ``fov_y_deg`` the vertical field of view (``None``: the whole plane in view).
    """
    h, w = table_shape
    if not (0 < elevation_deg <= 90):
        raise ValueError(f"bump_plane_scene: elevation_deg must be in (0, 90], got {elevation_deg}")
    zero = np.zeros((h, w))
    bump = Bump(zero, repeat=(float(repeat[0]), float(repeat[1])), scale=scale, mode="blinn",
                source=zero.tolist())
    mat = Material(np.array([0.7, 0.6, 0.5]), bump=bump)
    unit = np.array([[-1.0, -1.0, 0.0], [1.0, -1.0, 0.0], [1.0, 1.0, 0.0], [-1.0, 1.0, 0.0]])
    verts = half_size * unit
    uv = (unit[:, :2] + 1.0) / 2.0
    plane = SceneObject("plane", "bumps", (Polygon(verts, uv=uv),))
    e = np.radians(elevation_deg)
    eye = distance * np.array([0.0, -np.cos(e), np.sin(e)])
    up = np.array([0.0, 1.0, 0.0]) if elevation_deg == 90 else np.array([0.0, 0.0, 1.0])
    width, height = size
    # vertical field of view: every corner of the plane inside the frame, with a 5 % margin
    fwd = -eye / np.linalg.norm(eye)
    right = np.cross(fwd, up)
    right /= np.linalg.norm(right)
    cam_up = np.cross(right, fwd)
    aspect = width / height
    half = 0.0
    for v in verts:
        d = v - eye
        z = d @ fwd
        half = max(half, abs(d @ cam_up) / z, abs(d @ right) / z / aspect)
    fov = float(2 * np.degrees(np.arctan(1.05 * half))) if fov_y_deg is None else fov_y_deg
    cam = Camera(eye, np.zeros(3), up, fov, int(width), int(height))
    return Scene(name=f"bump-plane-{elevation_deg:g}deg", ambient=0.1, background=0.0,
                 materials={"bumps": mat}, objects=(plane,), lights=_lights(n_lights),
                 camera=cam)


def perspective_bump_scene(**kw) -> Scene:
    """Issue 14's perspective case: :func:`bump_plane_scene` with its defaults (24 × 40
    table, repeat (2, 3), 96 × 80 pixels, 35° above the plane); ``kw`` overrides them."""
    return bump_plane_scene(**kw)


def frontal_bump_scene(
    table_shape: tuple[int, int] = (8, 8), *, size: tuple[int, int] = (32, 32), **kw
) -> Scene:
    """A well-posed frontal case: the plane seen straight on, repeat (1, 1), several pixels
    per texel (so every texel is seen and only the null modes are undetermined)."""
    kw.setdefault("repeat", (1.0, 1.0))
    return bump_plane_scene(table_shape, size=size, elevation_deg=90.0, **kw)


def with_table(scene: Scene, table: np.ndarray, material: str = "bumps") -> Scene:
    """``scene`` with the bump table of ``material`` replaced by ``table`` (h, w)."""
    mats = dict(scene.materials)
    b = mats[material].bump
    t = np.asarray(table, dtype=np.float64)
    mats[material] = dataclasses.replace(
        mats[material], bump=dataclasses.replace(b, table=t, source=t.tolist())
    )
    return dataclasses.replace(scene, materials=mats)


def smooth_table(shape: tuple[int, int], seed: int = 0, modes: int = 3) -> np.ndarray:
    """A random smooth periodic table (Fourier modes below ``modes`` per axis), mean and
    alternating patterns absent, range (max − min) 1. Shape (h, w)."""
    h, w = shape
    rng = np.random.default_rng(seed)
    r, c = np.mgrid[0:h, 0:w]
    t = np.zeros(shape)
    for ky in range(modes):
        for kx in range(modes):
            if kx == ky == 0:
                continue
            ph = 2 * np.pi * (kx * c / w + ky * r / h)
            a, b = rng.normal(size=2)
            t += a * np.cos(ph) + b * np.sin(ph)
    return t / np.ptp(t)
