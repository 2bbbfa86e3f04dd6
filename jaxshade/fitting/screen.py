"""Screening: cheap approximate low-resolution images of many candidate lights at once.

The global search (:mod:`jaxshade.fitting.search`) scores hundreds of candidate lights before it
refines a few with the exact renderer. Running the exact clipper for every candidate costs
~0.1–1 s each; a screening image costs microseconds per sample. It is a *point-sampled ray
cast*, written in JAX and mapped over the candidates in one compiled program:

* sample points: ``n × n`` stratified points in every pixel of the coarsest pyramid level
  (``n = factor``: the full-resolution pixel centres), primary rays from the eye, the first
  polygon hit (computed once: the camera does not move);
* per candidate and light: a shadow ray from each hit point toward the light (any polygon
  hit in between, other than the point's own, blocks it), then the image model's Lambert and
  ambient terms (``docs/image-model.md``) with the polygon's flat normal;
* the samples of each pixel of a pyramid level are averaged: a Monte-Carlo estimate of that
  level's exact area average, which is what the block-averaged target holds.

Named approximations (screening only; every refined answer comes from the exact renderer):
point sampling instead of exact coverage, flat normals (no smooth normals, no bump), no
specular term. The strengths that the search treats as linear (ambient, intensities,
irradiances) are solved per candidate by least squares on the screening image.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..rendering.camera import pixel_rays
from ..rendering.params import AreaLightParams, DirectionalLightParams, RenderParams
from ..scene.model import Scene, polygon_plane

if TYPE_CHECKING:  # annotations only: strings, never evaluated (__future__)
    from jaxtyping import Array, Bool, Float, Int


class PolygonSet(eqx.Module):
    """The scene's polygons as padded arrays for ray casting (``P`` polygons, ``E`` edges).

    ``normal``, ``offset``: the front plane ``normal · x = offset``; ``origin``, ``e1``,
    ``e2``: a 2D frame in the plane; ``edges``: ring edges (outer and holes) in that frame,
    shape ``(P, E, 2, 2)``, padded with zero-length edges (never crossed); ``albedo`` (P, 3);
    ``two_sided`` (P,).
    """

    normal: Float[Array, "P 3"]
    offset: Float[Array, " P"]
    origin: Float[Array, "P 3"]
    e1: Float[Array, "P 3"]
    e2: Float[Array, "P 3"]
    edges: Float[Array, "P E 2 2"]
    albedo: Float[Array, "P 3"]
    two_sided: Bool[Array, " P"]

    @classmethod
    def from_scene(cls, scene: Scene, dtype=jnp.float64) -> PolygonSet:
        rows = []
        for _, _, poly, mat in scene.flat_polygons():
            n, o = polygon_plane(poly)
            c = poly.vertices.mean(axis=0)
            axis = np.eye(3)[int(np.argmin(np.abs(n)))]
            e1 = np.cross(axis, n)
            e1 /= np.linalg.norm(e1)
            e2 = np.cross(n, e1)
            segs = []
            for ring in poly.rings:
                uv = np.stack([(ring - c) @ e1, (ring - c) @ e2], axis=1)
                segs.append(np.stack([uv, np.roll(uv, -1, axis=0)], axis=1))
            rows.append((n, o, c, e1, e2, np.concatenate(segs), mat.albedo, poly.two_sided))
        n_e = max(len(r[5]) for r in rows)
        edges = np.zeros((len(rows), n_e, 2, 2))
        for i, r in enumerate(rows):
            edges[i, : len(r[5])] = r[5]
        arr = [np.stack([r[j] for r in rows]) for j in (0, 1, 2, 3, 4, 6)]
        return cls(*(jnp.asarray(a, dtype) for a in arr[:5]), jnp.asarray(edges, dtype),
                   jnp.asarray(arr[5], dtype), jnp.asarray([r[7] for r in rows]))


def ray_hits(
    polys: PolygonSet, x: Float[Array, "S 3"], d: Float[Array, "S 3"]
) -> tuple[Bool[Array, "S P"], Float[Array, "S P"]]:
    """Where the rays ``x + t d`` (t > 0) meet each polygon: ``(inside, t)``.

    ``inside[s, p]``: the ray's point on p's plane lies inside p (crossing-number test, holes
    included); ``t[s, p]``: the ray parameter there (``inf`` for a ray parallel to the plane).
    """
    nd = d @ polys.normal.T  # (S, P)
    ok = jnp.abs(nd) > 1e-300
    t = jnp.where(ok, (polys.offset[None, :] - x @ polys.normal.T) / jnp.where(ok, nd, 1.0),
                  jnp.inf)
    y = x[:, None, :] + jnp.where(ok, t, 0.0)[..., None] * d[:, None, :]  # (S, P, 3)
    rel = y - polys.origin[None]
    u = jnp.einsum("spk,pk->sp", rel, polys.e1)[..., None]  # (S, P, 1)
    v = jnp.einsum("spk,pk->sp", rel, polys.e2)[..., None]
    a, b = polys.edges[None, :, :, 0, :], polys.edges[None, :, :, 1, :]  # (1, P, E, 2)
    straddle = (a[..., 1] > v) != (b[..., 1] > v)
    dv = jnp.where(straddle, b[..., 1] - a[..., 1], 1.0)
    u_cross = a[..., 0] + (v - a[..., 1]) * (b[..., 0] - a[..., 0]) / dv
    crossings = jnp.sum(straddle & (u < u_cross), axis=-1)
    return ok & (crossings % 2 == 1) & (t > 0), t


class Samples(eqx.Module):
    """Primary-ray hits of the sample points, fixed for a search (the camera does not move).

    ``point`` (S, 3): the hit point (the eye where nothing is hit); ``poly`` (S,): the polygon
    index, or -1 for background; ``normal`` (S, 3): its normal turned toward the eye, zero
    for a one-sided polygon seen from its back (it shows ambient only); ``albedo`` (S, 3).
    Samples are in row-major order of a ``(rows * n, cols * n)`` grid.
    """

    point: Float[Array, "S 3"]
    poly: Int[Array, " S"]
    normal: Float[Array, "S 3"]
    albedo: Float[Array, "S 3"]


@eqx.filter_jit
def primary_samples(
    polys: PolygonSet, params: RenderParams, width: int, height: int, n: int
) -> Samples:
    """Cast the primary rays of ``n × n`` stratified points per pixel of a ``width`` ×
    ``height`` image of the camera in ``params`` (pixel units: ``docs/conventions.md``); compiled
    (the sizes are static)."""
    g = (np.arange(height * n) + 0.5) / n
    cols, rows = np.meshgrid((np.arange(width * n) + 0.5) / n, g)
    cam = params.camera
    d = pixel_rays(cam, jnp.asarray(cols.ravel()), jnp.asarray(rows.ravel()), width, height)
    eye = jnp.broadcast_to(cam.eye, d.shape)
    inside, t = ray_hits(polys, eye, d)
    t = jnp.where(inside, t, jnp.inf)
    poly = jnp.argmin(t, axis=1)
    hit = jnp.isfinite(jnp.min(t, axis=1))
    point = eye + jnp.where(hit, jnp.min(t, axis=1), 0.0)[:, None] * d
    nrm = polys.normal[poly]
    toward = jnp.sum(nrm * (eye - point), axis=1) >= 0
    nrm = jnp.where(toward[:, None], nrm,
                    jnp.where(polys.two_sided[poly][:, None], -nrm, 0.0))
    return Samples(point, jnp.where(hit, poly, -1), jnp.where(hit[:, None], nrm, 0.0),
                   jnp.where(hit[:, None], polys.albedo[poly], 0.0))


def light_term(
    polys: PolygonSet, s: Samples, light, scale: float
) -> Float[Array, "S 3"]:
    """``albedo · V · E · max(0, n · ω)`` at unit strength for one light (a
    :class:`~jaxshade.rendering.params.PointLightParams` or ``DirectionalLightParams`` with traced
    arrays); ``scale``: the scene's length scale (the shadow rays' offsets). An area light
    (``AreaLightParams``) is screened as a point at its centre whose intensity toward x is
    A cos θ_e (its far field at unit radiance: exact shading is the refinement's)."""
    if isinstance(light, AreaLightParams):
        return _area_term(polys, s, light, scale)
    if isinstance(light, DirectionalLightParams):
        to = jnp.broadcast_to(-light.direction / jnp.linalg.norm(light.direction),
                              s.point.shape)
        w = to
        energy = jnp.ones(s.point.shape[0], s.point.dtype)
        t_max = jnp.inf
    else:
        to = light.position[None, :] - s.point
        dist2 = jnp.sum(to**2, axis=1)
        energy = 1.0 / dist2
        w = to / jnp.sqrt(dist2)[:, None]
        t_max = 1.0 - 1e-9
    cos = jnp.maximum(jnp.sum(s.normal * w, axis=1), 0.0)
    x = s.point + 1e-9 * scale * s.normal
    inside, t = ray_hits(polys, x, to)
    own = jnp.arange(polys.normal.shape[0])[None, :] == s.poly[:, None]
    blocked = jnp.any(inside & ~own & (t > 1e-9) & (t < t_max), axis=1)
    lit = jnp.where(blocked | (s.poly < 0), 0.0, energy * cos)
    return s.albedo * lit[:, None]


def _area_term(polys: PolygonSet, s: Samples, light, scale: float) -> Float[Array, "S 3"]:
    from ..rendering.area import emitter_vertices

    ring = emitter_vertices(light)[: light.ring_sizes[0]]
    centre = ring.mean(axis=0)
    rel = ring - centre[None, :]
    n2 = 0.5 * jnp.sum(jnp.cross(rel, jnp.roll(rel, -1, axis=0)), axis=0)  # area × normal
    to = centre[None, :] - s.point
    dist2 = jnp.sum(to**2, axis=1)
    w = to / jnp.sqrt(dist2)[:, None]
    facing = jnp.maximum(-(w @ n2), 0.0)  # A cos θ_e (front face only; a rough screen)
    cos = jnp.maximum(jnp.sum(s.normal * w, axis=1), 0.0)
    x = s.point + 1e-9 * scale * s.normal
    inside, t = ray_hits(polys, x, to)
    own = jnp.arange(polys.normal.shape[0])[None, :] == s.poly[:, None]
    blocked = jnp.any(inside & ~own & (t > 1e-9) & (t < 1.0 - 1e-9), axis=1)
    lit = jnp.where(blocked | (s.poly < 0), 0.0, facing * cos / dist2)
    return s.albedo * lit[:, None]


def block_mean(x: Float[Array, "S ..."], rows: int, cols: int, block: int) -> Array:
    """Average a row-major ``(rows, cols)`` grid of samples (first axis of ``x``) over
    ``block × block`` tiles: shape ``(rows // block, cols // block, ...)``."""
    rest = x.shape[1:]
    g = x.reshape(rows // block, block, cols // block, block, *rest)
    return g.mean(axis=(1, 3))


def strengths(params: RenderParams) -> Float[Array, " m"]:
    """The linear coefficients of the image model: ``[ambient, background, s_0, ...]`` with
    ``s_k`` light k's intensity or irradiance."""
    s = [lt.irradiance if isinstance(lt, DirectionalLightParams) else
         lt.radiance if isinstance(lt, AreaLightParams) else lt.intensity
         for lt in params.lights]  # fmt: skip
    return jnp.stack([params.ambient, params.background, *s])


def screen_one(
    polys: PolygonSet,
    samples: Samples,
    targets: tuple[Float[Array, "h w 3"], ...],
    params: RenderParams,
    *,
    grid: tuple[int, int],
    blocks: tuple[int, ...],
    free: tuple[bool, ...],
    scale: float,
) -> tuple[Float[Array, " L"], Float[Array, "L m"]]:
    """Screening losses of one candidate at each pyramid level, and its linear coefficients.

    ``targets[l]``: the target block-averaged to level l, whose pixels are ``blocks[l]`` ×
    ``blocks[l]`` tiles of the ``grid`` = (rows, cols) of samples. ``free[j]``: coefficient j
    of :func:`strengths` is solved by least squares (clamped at 0) instead of taken from
    ``params``. Loss: mean squared difference per value, so levels are comparable.
    """
    hit = (samples.poly >= 0)[:, None]
    cols = [samples.albedo, jnp.broadcast_to(jnp.where(hit, 0.0, 1.0), samples.albedo.shape)]
    cols += [light_term(polys, samples, lt, scale) for lt in params.lights]
    basis = jnp.stack(cols, axis=-1)  # (S, 3, m)
    c0 = strengths(params)
    free_idx = np.flatnonzero(free)
    losses, coefs = [], []
    for t, b in zip(targets, blocks, strict=True):
        img = block_mean(basis, grid[0], grid[1], b).reshape(-1, len(free))  # (N, m)
        y = t.reshape(-1)
        c = c0
        if len(free_idx):
            fixed = jnp.where(jnp.asarray(free), 0.0, c0)
            m = img[:, free_idx]
            a = m.T @ m
            a = a + 1e-12 * (jnp.trace(a) + 1e-300) * jnp.eye(len(free_idx), dtype=a.dtype)
            sol = jnp.linalg.solve(a, m.T @ (y - img @ fixed))
            c = fixed.at[free_idx].set(jnp.maximum(sol, 0.0))
        losses.append(jnp.mean((img @ c - y) ** 2))
        coefs.append(c)
    return jnp.stack(losses), jnp.stack(coefs)


@eqx.filter_jit
def screen_batch(polys, samples, targets, batch: RenderParams, *, grid, blocks, free, scale):
    """:func:`screen_one` over a batch of candidates (every leaf of ``batch`` has a leading
    candidate axis), one after another in one compiled program (``lax.map``: the memory of
    one candidate's rays at a time)."""

    def one(p):
        return screen_one(polys, samples, targets, p, grid=grid, blocks=blocks, free=free,
                          scale=scale)

    return jax.lax.map(one, batch)
