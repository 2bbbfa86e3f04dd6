"""The pinhole camera of ``docs/conventions.md``, in plain numpy (reference path).

Written independently of the JAX camera on purpose: the reference path must share no geometry
code with the differentiable renderer, or the cross-check would prove nothing.

Image coordinates: ``px`` grows to the right, ``py`` downward; pixel (i, j) (column i, row j)
covers ``[i, i+1] x [j, j+1]`` and its centre is ``(i + 0.5, j + 0.5)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..scene.model import Camera

if TYPE_CHECKING:  # annotations only: strings, never evaluated (__future__)
    from jaxtyping import Float


@dataclass(frozen=True, eq=False)
class PinholeFrame:
    """The orthonormal frame and focal length of ``camera``, seen from ``eye``.

    ``eye`` is the camera's eye or the point it was moved to (world units); ``forward``,
    ``right``, ``up`` are unit vectors; ``focal`` is the focal length in pixels,
    ``F = (height / 2) / tan(fov_y / 2)``. The image size is the camera's (``width``,
    ``height``, pixels).
    """

    camera: Camera
    eye: Float[np.ndarray, " 3"]
    forward: Float[np.ndarray, " 3"]
    right: Float[np.ndarray, " 3"]
    up: Float[np.ndarray, " 3"]
    focal: float

    @property
    def width(self) -> int:
        return int(self.camera.width)

    @property
    def height(self) -> int:
        return int(self.camera.height)


def pinhole_frame(camera: Camera, eye: Float[np.ndarray, " 3"] | None = None) -> PinholeFrame:
    """Build the frame of ``camera``, optionally with its eye moved to ``eye`` (same target, up).

    Raises ``ValueError`` when the eye sits on the target or ``up`` is parallel to the view.
    """
    e = np.asarray(camera.eye if eye is None else eye, dtype=np.float64)
    if e.shape != (3,) or not np.all(np.isfinite(e)):
        raise ValueError(f"pinhole_frame(eye=...) must be a finite point of shape (3,), got {e!r}")
    f = np.asarray(camera.target, dtype=np.float64) - e
    nf = np.linalg.norm(f)
    if nf == 0.0:
        raise ValueError(f"pinhole_frame: the eye {e.tolist()} coincides with the target")
    f = f / nf
    r = np.cross(f, np.asarray(camera.up, dtype=np.float64))
    nr = np.linalg.norm(r)
    if nr == 0.0:
        raise ValueError(f"pinhole_frame: up {camera.up!r} is parallel to the view direction")
    r = r / nr
    u = np.cross(r, f)
    focal = (camera.height / 2.0) / np.tan(np.radians(camera.fov_y_deg) / 2.0)
    return PinholeFrame(camera, e, f, r, u, float(focal))


def camera_coords(
    frame: PinholeFrame, points: Float[np.ndarray, "n 3"]
) -> Float[np.ndarray, "n 3"]:
    """Camera coordinates (xc, yc, zc) of world points; zc is the depth along ``forward``."""
    d = np.asarray(points, dtype=np.float64) - frame.eye
    return np.stack([d @ frame.right, d @ frame.up, d @ frame.forward], axis=-1)


def project(frame: PinholeFrame, points: Float[np.ndarray, "n 3"]) -> Float[np.ndarray, "n 2"]:
    """Image coordinates (px, py) of world points that lie in front of the eye (zc > 0).

    Raises ``ValueError`` for a point with zc <= 0: its perspective image is not on the picture
    (fragments are clipped to the near plane by the topology before they get here).
    """
    c = camera_coords(frame, points)
    if np.any(c[:, 2] <= 0.0):
        bad = np.asarray(points)[c[:, 2] <= 0.0][0]
        raise ValueError(f"project: point {bad.tolist()} is not in front of the eye (zc <= 0)")
    px = frame.width / 2.0 + frame.focal * c[:, 0] / c[:, 2]
    py = frame.height / 2.0 - frame.focal * c[:, 1] / c[:, 2]
    return np.stack([px, py], axis=-1)


def ray_directions(
    frame: PinholeFrame, px: Float[np.ndarray, " ..."], py: Float[np.ndarray, " ..."]
) -> Float[np.ndarray, "... 3"]:
    """Unnormalised world direction of the ray from the eye through image point (px, py).

    ``F·forward + (px − width/2)·right − (py − height/2)·up`` (conventions.md).
    """
    px = np.asarray(px, dtype=np.float64)[..., None]
    py = np.asarray(py, dtype=np.float64)[..., None]
    return (
        frame.focal * frame.forward
        + (px - frame.width / 2.0) * frame.right
        - (py - frame.height / 2.0) * frame.up
    )


def pixel_centre_directions(
    frame: PinholeFrame, cols: Float[np.ndarray, " k"], rows: Float[np.ndarray, " k"]
) -> Float[np.ndarray, "k 3"]:
    """Ray directions through the centres of pixels (column ``cols[i]``, row ``rows[i]``)."""
    return ray_directions(frame, np.asarray(cols) + 0.5, np.asarray(rows) + 0.5)


def ray_plane(
    origin: Float[np.ndarray, " 3"],
    directions: Float[np.ndarray, "k 3"],
    normal: Float[np.ndarray, " 3"],
    offset: float,
) -> Float[np.ndarray, "k 3"]:
    """Points where the lines ``origin + t·directions`` meet the plane {x : normal·x = offset}.

    The parameter t may be negative (the plane behind the eye): the image model defines x_fp as
    the pixel-centre line's meeting point with the fragment's plane, and a pixel that a fragment
    only partly covers can have its centre's line meet that plane anywhere. Directions parallel
    to the plane give non-finite points (only possible for a fragment seen edge-on, whose
    coverage is zero).
    """
    origin = np.asarray(origin, dtype=np.float64)
    denom = directions @ normal
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (offset - normal @ origin) / denom
    return origin + t[:, None] * directions
