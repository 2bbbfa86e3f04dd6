"""JAX geometry: fragment vertices from plane labels.

Given a :class:`~jaxshade.topology.types.Topology` (static structure) and the continuous
parameters (:class:`~jaxshade.rendering.params.RenderParams`), every fragment vertex is the
intersection of its receiver's plane with two labelled planes (``topology/types.py`` lists the plane
kinds). The 3×3 systems are solved in closed form (Cramer's rule with cross products) on unit
normals, in coordinates relative to a fixed ``origin`` (the scene centre) so that scenes far from
the world origin keep their precision. Conventions: ``docs/conventions.md``.

Every division and square root is guarded with the double-``where`` pattern
(:mod:`jaxshade.rendering.numerics`), so padded or degenerate rows give finite values *and*
finite gradients. The pinhole projection is :mod:`jaxshade.rendering.camera`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from ..topology.types import FIXED, NEAR, SHADOW, SIGHT, Topology
from .numerics import safe_divide, safe_norm, safe_normalize
from .params import (
    AreaLightParams,
    CameraParams,
    DirectionalLightParams,
    LightParams,
    ObjectMotion,
    RenderParams,
)

if TYPE_CHECKING:  # annotations only: strings, never evaluated (__future__)
    from jaxtyping import Array, Bool, Float, Int

# ----------------------------------------------------------------------------------------------
# Static plane table (numpy, from the topology) -- the part of the topology the geometry needs.


class PlaneArrays(eqx.Module):
    """The topology's plane table and vertex labels, ready for JAX, fixed planes made relative.

    Plane kind and light (P,); ``obj``, each plane's provenance (``Planes.obj``: the object
    moving it, -1 where none); fixed planes as ``(n, o − n·origin)`` (P, 4) and edge endpoints
    ``a``, ``b`` relative to ``origin`` (P, 3), so that the solve happens near the origin; the
    near distance; each vertex's three planes (V, 3). The renderer pads the rows
    (``rendering.prepare.plane_arrays``); the leaves are traced arguments, not constants.
    """

    kind: Int[Array, " P"]
    light: Int[Array, " P"]
    obj: Int[Array, " P"]
    fixed: Float[Array, "P 4"]
    a: Float[Array, "P 3"]
    b: Float[Array, "P 3"]
    origin: Float[Array, "3"]
    near: Float[Array, ""]
    vertex_planes: Int[Array, "V 3"]

    @staticmethod
    def from_topology(topo: Topology, origin: Float[np.ndarray, "3"]) -> PlaneArrays:
        """The unpadded table of ``topo`` relative to ``origin`` (numpy leaves)."""
        p = topo.planes
        origin = np.asarray(origin, dtype=np.float64)
        fixed = np.array(p.fixed, dtype=np.float64, copy=True)
        is_fixed = p.kind == FIXED
        fixed[is_fixed, 3] = fixed[is_fixed, 3] - fixed[is_fixed, :3] @ origin
        return PlaneArrays(
            kind=np.asarray(p.kind, dtype=np.int32),
            light=np.asarray(p.light, dtype=np.int32),
            obj=(np.full(len(p), -1, np.int32) if p.obj is None
                 else np.asarray(p.obj, dtype=np.int32)),
            fixed=fixed,
            a=np.asarray(p.a, dtype=np.float64) - origin,
            b=np.asarray(p.b, dtype=np.float64) - origin,
            origin=origin,
            near=np.asarray(topo.near, dtype=np.float64),
            vertex_planes=np.asarray(topo.vertex_planes, dtype=np.int32),
        )


def light_sources(
    lights: tuple[LightParams, ...],
) -> tuple[Float[Array, "K 3"], Bool[np.ndarray, " K"]]:
    """Stack the lights: (positions or travel directions (K, 3), is-point flags (K,), static).
    An area light makes no shadow plane (its soft shadows are the area term's): its row is a
    placeholder, its centre."""
    if not lights:
        return jnp.zeros((1, 3)), np.zeros(1, dtype=bool)
    src = jnp.stack([
        lt.direction if isinstance(lt, DirectionalLightParams)
        else lt.centre if isinstance(lt, AreaLightParams) else lt.position for lt in lights
    ])  # fmt: skip
    is_point = np.array([not isinstance(lt, DirectionalLightParams) for lt in lights])
    return src, is_point


def plane_equations(
    planes: PlaneArrays,
    lights: tuple[LightParams, ...],
    camera: CameraParams,
    motions: tuple[ObjectMotion, ...] = (),
) -> tuple[Float[Array, "P 3"], Float[Array, " P"]]:
    """Unit normals and offsets (relative to ``planes.origin``) of every plane of the table.

    With ``motions`` (one per object), every plane first moves with its object
    (:func:`jaxshade.rendering.motion.move_plane_table`, by the table's provenance ``obj``);
    without, the table is used as it is. """
    if motions:
        from .motion import move_plane_table

        planes = move_plane_table(planes, motions)
    kind, light, fixed_rel = planes.kind, planes.light, planes.fixed
    a_rel, b_rel = planes.a, planes.b
    origin = jnp.asarray(planes.origin, dtype=a_rel.dtype)
    src, is_point_np = light_sources(lights)
    is_point = jnp.asarray(is_point_np)
    li = jnp.clip(light, 0, src.shape[0] - 1)
    s = src[li]  # (P, 3)
    pt = is_point[li]
    s_rel = jnp.where(pt[:, None], s - origin[None, :], s)
    # SHADOW: point light: (a − L) × (b − L); directional: (b − a) × d
    n_point = jnp.cross(a_rel - s_rel, b_rel - s_rel)
    n_dir = jnp.cross(b_rel - a_rel, s_rel)
    n_shadow = jnp.where(pt[:, None], n_point, n_dir)
    eye_rel = camera.eye - origin
    n_sight = jnp.cross(a_rel - eye_rel[None, :], b_rel - eye_rel[None, :])
    fwd = safe_normalize(camera.target - camera.eye)
    n_near = jnp.broadcast_to(fwd, a_rel.shape)

    k = kind[:, None]
    n = jnp.where(
        k == FIXED,
        fixed_rel[:, :3],
        jnp.where(k == SHADOW, n_shadow, jnp.where(k == SIGHT, n_sight, n_near)),
    )
    unit = safe_normalize(n)
    o_edge = jnp.sum(unit * a_rel, axis=-1)
    o_fixed = safe_divide(fixed_rel[:, 3], safe_norm(fixed_rel[:, :3]))
    o_near = jnp.sum(fwd * eye_rel) + jnp.asarray(planes.near, dtype=a_rel.dtype)
    o = jnp.where(kind == FIXED, o_fixed, jnp.where(kind == NEAR, o_near, o_edge))
    return unit, o


def solve_vertices(
    n: Float[Array, "P 3"],
    o: Float[Array, " P"],
    vertex_planes: Int[Array, "V 3"],
    origin: Float[Array, "3"],
) -> Float[Array, "V 3"]:
    """Intersection point of each vertex's three planes, in world coordinates.

    x = (o0 (n1 × n2) + o1 (n2 × n0) + o2 (n0 × n1)) / (n0 · (n1 × n2)); rows whose system is
    singular (padding) give ``origin``.
    """
    n0, n1, n2 = (n[vertex_planes[:, i]] for i in range(3))
    o0, o1, o2 = (o[vertex_planes[:, i]][:, None] for i in range(3))
    c12, c20, c01 = jnp.cross(n1, n2), jnp.cross(n2, n0), jnp.cross(n0, n1)
    det = jnp.sum(n0 * c12, axis=-1)[:, None]
    num = o0 * c12 + o1 * c20 + o2 * c01
    return safe_divide(num, det) + origin[None, :]


def vertices(planes: PlaneArrays, params: RenderParams) -> Float[Array, "V 3"]:
    """World positions of every vertex of the table (``planes.vertex_planes``) at ``params``
    (its lights, camera and object motions)."""
    n, o = plane_equations(planes, params.lights, params.camera, params.motions)
    return solve_vertices(n, o, planes.vertex_planes, jnp.asarray(planes.origin, n.dtype))
