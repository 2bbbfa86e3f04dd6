"""The pinhole camera in JAX: its frame, the projection of points, the rays through pixels.

Conventions (``docs/conventions.md``): image coordinates in pixels, x to the right, y down,
pixel (col, row) covering [col, col + 1] × [row, row + 1], its centre at (col + 0.5, row + 0.5); the
vertical field of view ``fov_y_deg`` spans the image height."""

from __future__ import annotations

from typing import TYPE_CHECKING

import jax.numpy as jnp
import numpy as np

from .numerics import lift, safe_divide, safe_normalize

if TYPE_CHECKING:  # annotations only: strings, never evaluated (__future__)
    from jaxtyping import Array, Float

    from .params import CameraParams


def camera_frame(
    camera: CameraParams,
) -> tuple[Float[Array, "3"], Float[Array, "3"], Float[Array, "3"]]:
    """(forward, right, true up) unit vectors of the pinhole (docs/conventions.md)."""
    f = safe_normalize(camera.target - camera.eye)
    r = safe_normalize(jnp.cross(f, camera.up))
    u = jnp.cross(r, f)
    return f, r, u


def focal_length(camera: CameraParams, height: int) -> Float[Array, ""]:
    """Focal length in pixels: (height / 2) / tan(fov_y / 2)."""
    return (height / 2.0) / jnp.tan(jnp.deg2rad(camera.fov_y_deg) / 2.0)


def project(
    points: Float[Array, "N 3"], camera: CameraParams, width: int, height: int
) -> tuple[Float[Array, "N 2"], Float[Array, " N"]]:
    """Image coordinates (px, py) in pixels and depth zc of world points.

    Points with zc ≤ 0 (behind the eye; only padding rows here, since camera fragments are
    clipped to the near plane) are mapped with a guarded division and should be masked.
    """
    f, r, u = camera_frame(camera)
    d = points - lift(camera.eye, points.ndim)
    xc, yc, zc = d @ r, d @ u, d @ f
    F = focal_length(camera, height)
    px = width / 2.0 + F * safe_divide(xc, zc)
    py = height / 2.0 - F * safe_divide(yc, zc)
    return jnp.stack([px, py], axis=-1), zc


def pixel_rays(
    camera: CameraParams,
    cols: Float[Array, "..."],
    rows: Float[Array, "..."],
    width: int,
    height: int,
) -> Float[Array, "... 3"]:
    """Unnormalised direction of the ray from the eye through image point (cols, rows)."""
    f, r, u = camera_frame(camera)
    F = focal_length(camera, height)
    nd = jnp.ndim(cols) + 1
    return (
        lift(F * f, nd)
        + (cols - width / 2.0)[..., None] * lift(r, nd)
        - (rows - height / 2.0)[..., None] * lift(u, nd)
    )


def frame_numpy(camera, height: int):
    """The camera's frame in numpy float64: ``(eye, forward, right, up, focal)``, unit
    vectors and the focal length in pixels, (height / 2) / tan(fov_y / 2) (``docs/conventions.md``).
    ``camera``: a :class:`CameraParams` or a scene's camera (the same field names)."""
    eye, target, up = (np.asarray(v, dtype=np.float64) for v in (camera.eye, camera.target,
                                                                   camera.up))  # fmt: skip
    f = target - eye
    f = f / np.linalg.norm(f)
    r = np.cross(f, up)
    r = r / np.linalg.norm(r)
    u = np.cross(r, f)
    focal = (height / 2.0) / np.tan(np.deg2rad(float(camera.fov_y_deg)) / 2.0)
    return eye, f, r, u, focal


def project_numpy(
    points: Float[np.ndarray, "N 3"], camera: CameraParams, width: int, height: int
) -> Float[np.ndarray, "N 2"]:
    """:func:`project` in numpy float64, outside any trace: image positions of concrete points
    (the renderer's static preparation sizes its rasterizer buckets with it, compiling
    nothing). Points at or behind the eye (zc ≤ 0) map to the image centre."""
    eye, f, r, u, focal = frame_numpy(camera, height)
    d = np.asarray(points, dtype=np.float64) - eye
    xc, yc, zc = d @ r, d @ u, d @ f
    safe = np.where(zc != 0, zc, 1.0)
    px = width / 2.0 + focal * np.where(zc != 0, xc / safe, 0.0)
    py = height / 2.0 - focal * np.where(zc != 0, yc / safe, 0.0)
    return np.stack([px, py], axis=-1)
