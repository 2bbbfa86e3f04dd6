"""An area light's irradiance in plain numpy and shapely (reference path).

``docs/image-model.md``: at a point x with unit shading normal n' (flat, smooth or bumped),
area light k of radiance L delivers

    E_k(x) = L · ∫_{A_k(x)} max(0, n'·ω) dω,

the integral over the directions ω in which x sees the emitter: its visible part
(:func:`jaxshade.topology.emitter.visible_parts`, the clipper's exact polygons: its rings at
the vertices recomputed from their lines, not the snapped ones) less the part behind x's
tangent plane (n'·(y − x) < 0), cut with shapely ring by ring. For a polygon the integral is
Lambert's formula,

    ∫_P n'·ω dω = ½ Σ_edges Θ_i n'·Γ_i,

Θ_i the angle the edge (y_i, y_{i+1}) subtends at x and Γ_i the unit normal of the plane
through x and the edge, (r_i × r_{i+1}) / |r_i × r_{i+1}| with r = y − x: for a ring that runs
counter-clockwise seen from the emitter's front, the sum is −E/L when x is in front of it
(the side its normal points to) and +E/L behind it (a two-sided emitter seen from its back).
Holes run the other way and subtract. Written from the formula, independently of the JAX
path (``rendering``), which evaluates the same integral from the clipper's labels.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import shapely

from ..scene.model import AreaLight, Scene
from ..topology.emitter import EMPTY, visible_parts

if TYPE_CHECKING:  # annotations only: strings, never evaluated (__future__)
    from jaxtyping import Float, Int


def area_irradiance(
    scene: Scene,
    k: int,
    x: Float[np.ndarray, "m 3"],
    on_polygon: Int[np.ndarray, " m"],
    n_shade: Float[np.ndarray, "m 3"],
) -> Float[np.ndarray, " m"]:
    """E_k at points ``x`` (m, 3) of polygons ``on_polygon`` (m,), unit shading normals
    ``n_shade`` (m, 3), for area light ``k`` of ``scene``: a float64 array (m,), ≥ 0."""
    light = scene.lights[k]
    if not isinstance(light, AreaLight):
        raise TypeError(f"area_irradiance: light {k} is a {type(light).__name__}, not an AreaLight")
    x = np.asarray(x, dtype=np.float64).reshape(-1, 3)
    n_shade = np.asarray(n_shade, dtype=np.float64).reshape(-1, 3)
    if x.shape[0] == 0:
        return np.zeros(0)
    parts = visible_parts(scene, k, x, on_polygon)
    fr = parts.frame
    horizon = _horizon(fr, x, n_shade)
    out = np.zeros(x.shape[0])
    side = np.sign((x - fr.c) @ fr.n)
    for s in np.flatnonzero(parts.status != EMPTY).tolist():
        # ∫ over (outer rings − holes) ∩ H = Σ ± ∫ over (ring's polygon ∩ H): additive
        total = 0.0
        for ring, hole in parts.exact_rings(s):
            cut = shapely.intersection(shapely.Polygon(ring), horizon[s])
            part = sum(_lambert(fr, x[s], n_shade[s], r) for r in _rings(cut))
            total += -part if hole else part
        out[s] = -side[s] * 0.5 * float(light.radiance) * total
    return np.maximum(out, 0.0)


def _horizon(fr, x, n):
    """Per point, the part of a box around the emitter (in its 2D frame) where n'·(y − x) ≥ 0:
    the half-plane (n'·u) s + (n'·v) t ≥ n'·(x − c), cut from the box corner by corner."""
    lo, hi = fr.edges2.reshape(-1, 2).min(axis=0), fr.edges2.reshape(-1, 2).max(axis=0)
    pad = 1.0 + float(np.max(hi - lo))
    box = np.array([[lo[0] - pad, lo[1] - pad], [hi[0] + pad, lo[1] - pad],
                    [hi[0] + pad, hi[1] + pad], [lo[0] - pad, hi[1] + pad]])  # fmt: skip
    a, b = n @ fr.u, n @ fr.v
    c = np.einsum("md,md->m", n, x - fr.c)
    out = np.empty(x.shape[0], dtype=object)
    for s in range(x.shape[0]):
        f = c[s] - (box[:, 0] * a[s] + box[:, 1] * b[s])  # ≤ 0: kept
        pts = []
        for i in range(4):
            j = (i + 1) % 4
            if f[i] <= 0:
                pts.append(box[i])
            if (f[i] < 0 < f[j]) or (f[j] < 0 < f[i]):
                pts.append(box[i] + f[i] / (f[i] - f[j]) * (box[j] - box[i]))
        out[s] = shapely.Polygon(pts) if len(pts) >= 3 else shapely.Polygon()
    return out


def _rings(geom) -> list[np.ndarray]:
    """Every ring of a polygonal geometry, outer rings counter-clockwise and holes clockwise
    (in the emitter's 2D frame), without the closing repeat; lines and points have no area."""
    out = []
    for part in shapely.get_parts(geom):
        if not isinstance(part, shapely.Polygon) or part.is_empty:
            continue
        part = shapely.orient_polygons(part, exterior_cw=False)
        out.append(np.asarray(part.exterior.coords)[:-1])
        out.extend(np.asarray(r.coords)[:-1] for r in part.interiors)
    return out


def _lambert(fr, x, n, ring2):
    """Σ Θ_i n'·Γ_i over one ring (2D, in the emitter's frame): twice its Lambert integral."""
    y = fr.c + ring2[:, :1] * fr.u + ring2[:, 1:] * fr.v
    r = y - x
    r1 = np.roll(r, -1, axis=0)
    c = np.cross(r, r1)
    s = np.linalg.norm(c, axis=1)
    theta = np.arctan2(s, np.einsum("ij,ij->i", r, r1))
    ok = s > 0
    gamma = np.where(ok[:, None], c / np.where(ok, s, 1.0)[:, None], 0.0)
    return float(np.sum(theta * (gamma @ n)))
