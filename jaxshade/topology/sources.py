"""Sources of rays: the lights, and the eye for the camera's hidden-surface removal.

The camera is handled as one more source: what the eye cannot see on a receiver is the
"shadow" that the eye (a point source with SIGHT planes and a near plane) casts there.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..scene.model import AreaLight, DirectionalLight, Scene
from .polygon_data import PolyData
from .types import SHADOW, SIGHT

# a source whose rays meet a receiver's plane at |cos| <= GRAZING everywhere lights nothing
GRAZING = 1e-7
NEAR_FRACTION = 1e-4  # camera near distance, × scene diagonal (docs/conventions.md)


@dataclass(frozen=True, eq=False)
class Source:
    """A light or the eye, seen as a source of rays.

    point: a point source at ``p``; otherwise ``p`` is the unit travel direction.
    kind: the plane kind of its edges' planes (SHADOW for lights, SIGHT for the eye).
    near_f, near_p0: for the eye, the near plane f·(x − p0) = 0 (keep f·(x − p0) ≥ 0).
    area: an area light, which casts no hard shadow: it lights no receiver here (its soft
    shadows are seen point by point, :mod:`.emitter`), so its index keeps its place.
    """

    point: bool
    p: np.ndarray
    kind: int
    light: int
    near_f: np.ndarray | None = None
    near_p0: np.ndarray | None = None
    area: bool = False


def light_sources(scene: Scene) -> list[Source]:
    """One :class:`Source` per light of the scene, in order."""
    out = []
    for k, lt in enumerate(scene.lights):
        if isinstance(lt, AreaLight):
            centre = np.asarray(lt.vertices, dtype=np.float64).mean(axis=0)
            out.append(Source(True, centre, SHADOW, k, area=True))
        elif isinstance(lt, DirectionalLight):
            d = np.asarray(lt.direction, dtype=np.float64)
            out.append(Source(False, d / np.linalg.norm(d), SHADOW, k))
        else:
            out.append(Source(True, np.asarray(lt.position, dtype=np.float64), SHADOW, k))
    return out


def eye_source(scene: Scene, pd: PolyData) -> tuple[Source, float]:
    """The scene's eye as a point source with its near plane, and the near distance used
    (:data:`NEAR_FRACTION` × the scene diagonal)."""
    cam = scene.camera
    eye = np.asarray(cam.eye, dtype=np.float64)
    f = np.asarray(cam.target, dtype=np.float64) - eye
    f /= np.linalg.norm(f)
    near = NEAR_FRACTION * pd.diag
    return Source(True, eye, SIGHT, -1, near_f=f, near_p0=eye + near * f), near


def sides(pd: PolyData, src: Source) -> np.ndarray:
    """Per polygon, +1 / −1: the side of its plane the source is on; 0 when it grazes the plane.

    Grazing means that the source's rays meet the plane at |cos| ≤ :data:`GRAZING` at every point
    of the polygon: for a point source, its height over the plane is at most GRAZING × its
    distance to the polygon's farthest vertex. A grazed polygon is, for that source, neither lit
    (seen) nor an occluder: its Lambert factor (its projected area) is below GRAZING anyway, while
    every shadow vertex on it, or cast by it, would be ill-conditioned by ~1/cos (float64 could
    not place it on the snap grid). Returns an int array of shape (N,); all zeros for an area
    light (:attr:`Source.area`).
    """
    if src.area:
        return np.zeros(pd.n.shape[0], dtype=np.int64)
    if not src.point:
        return directional_sides(pd, src.p[None, :])[:, 0]  # src.p: the unit travel direction
    h = np.einsum("ij,ij->i", pd.n, src.p - pd.c)
    d2 = np.sum((pd.vert - src.p) ** 2, axis=1)
    lim = GRAZING * np.sqrt(np.maximum.reduceat(d2, pd.poly_vstart[:-1]))
    return np.where(np.abs(h) <= lim, 0, np.where(h > 0, 1, -1))


def directional_sides(pd: PolyData, d: np.ndarray) -> np.ndarray:
    """:func:`sides` of directional lights of unit travel directions ``d`` (S, 3), all at
    once: per polygon and light (N, S), +1 / −1 the side of its plane the light comes from, 0
    where |cos| ≤ :data:`GRAZING`."""
    h = -(pd.n @ np.asarray(d, dtype=np.float64).T)
    return np.where(np.abs(h) <= GRAZING, 0, np.where(h > 0, 1, -1))
