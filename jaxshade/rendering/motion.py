"""Object motions in JAX: rotation matrices, moved planes, moved edge points, moved shading data.

A motion (:class:`~jaxshade.rendering.params.ObjectMotion`) maps x to x' = c + t + s R (x − c).
Planes move exactly: n·x = o becomes n'·x = o' with n' = R n, o' = n'·(c + t) + s (o − n·c); edge
endpoints of SHADOW/SIGHT planes move as points, so the planes built from them (through a light or
the eye) are the planes of the moved edge. Each plane row moves with the object its provenance names
(``Planes.obj``; negative: no object, unmoved). All of this works in coordinates relative to an
``origin`` (the solve's reference point): c becomes c − origin.

NaN-free: R(w) uses sin θ/θ and (1 − cos θ)/θ² with a Taylor branch at small θ (double
``where``), so value and gradient are finite at w = 0.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

import equinox as eqx
import jax.numpy as jnp

from ..topology.types import FIXED
from .params import ObjectMotion
from .shading import Surface

if TYPE_CHECKING:  # annotations only: strings, never evaluated (__future__)
    from jaxtyping import Array, Float, Int

if TYPE_CHECKING:
    from .geometry import PlaneArrays

_SMALL = 1e-4  # θ below which the series (error ~θ⁴/120) replaces sin θ/θ etc.


def rotation_matrix(w: Float[Array, "... 3"]) -> Float[Array, "... 3 3"]:
    """Rodrigues: R = I + (sin θ/θ) K + ((1 − cos θ)/θ²) K², K = [w]×, θ = |w| (radians)."""
    t2 = jnp.sum(w * w, axis=-1)
    small = t2 < _SMALL * _SMALL
    theta = jnp.sqrt(jnp.where(small, 1.0, t2))
    a = jnp.where(small, 1.0 - t2 / 6.0, jnp.sin(theta) / theta)
    b = jnp.where(small, 0.5 - t2 / 24.0, (1.0 - jnp.cos(theta)) / jnp.where(small, 1.0, t2))
    x, y, z = w[..., 0], w[..., 1], w[..., 2]
    zero = jnp.zeros_like(x)
    k = jnp.stack([jnp.stack([zero, -z, y], -1), jnp.stack([z, zero, -x], -1),
                   jnp.stack([-y, x, zero], -1)], -2)  # fmt: skip
    eye = jnp.broadcast_to(jnp.eye(3, dtype=w.dtype), k.shape)
    return eye + a[..., None, None] * k + b[..., None, None] * (k @ k)


class Stacked(eqx.Module):
    """The motions of M objects as arrays: R (M, 3, 3), t (M, 3), s (M,), centres c (M, 3)
    (relative to the origin they were stacked about)."""

    rot: Float[Array, "M 3 3"]
    t: Float[Array, "M 3"]
    s: Float[Array, " M"]
    c: Float[Array, "M 3"]

    @staticmethod
    def of(motions: tuple[ObjectMotion, ...], origin: Float[Array, "3"] | None = None) -> Stacked:
        """Stack ``motions``; centres relative to ``origin`` when given."""
        c = jnp.stack([m.centre for m in motions])
        return Stacked(rotation_matrix(jnp.stack([m.rotation for m in motions])),
                       jnp.stack([m.translation for m in motions]),
                       jnp.exp(jnp.stack([m.log_scale for m in motions])),
                       c if origin is None else c - origin[None, :])  # fmt: skip

    def gather(self, obj: Int[Array, " P"]):
        """(R, t, s, c, moves) per row: the motion of each row's object, and whether it has
        one (rows with obj < 0 get object 0's, masked by ``moves``)."""
        i = jnp.clip(obj, 0, self.t.shape[0] - 1)
        return self.rot[i], self.t[i], self.s[i], self.c[i], obj >= 0

    def points(self, obj: Int[Array, " P"], x: Float[Array, "P 3"]) -> Float[Array, "P 3"]:
        """Points x moved by their rows' motions (unmoved where obj < 0)."""
        rot, t, s, c, moves = self.gather(obj)
        moved = c + t + s[:, None] * jnp.einsum("pij,pj->pi", rot, x - c)
        return jnp.where(moves[:, None], moved, x)

    def planes(
        self, obj: Int[Array, " P"], n: Float[Array, "P 3"], o: Float[Array, " P"]
    ) -> tuple[Float[Array, "P 3"], Float[Array, " P"]]:
        """Planes n·x = o moved: n' = R n, o' = n'·(c + t) + s (o − n·c) (unmoved, obj < 0)."""
        rot, t, s, c, moves = self.gather(obj)
        n2 = jnp.einsum("pij,pj->pi", rot, n)
        o2 = jnp.sum(n2 * (c + t), -1) + s * (o - jnp.sum(n * c, -1))
        return jnp.where(moves[:, None], n2, n), jnp.where(moves, o2, o)


def move_plane_table(planes: PlaneArrays, motions: tuple[ObjectMotion, ...]) -> PlaneArrays:
    """The plane table (relative to ``planes.origin``) with every row moved by its object's
    motion (``planes.obj``): FIXED rows' (n, o), other rows' edge endpoints a, b."""
    origin = jnp.asarray(planes.origin, dtype=planes.a.dtype)
    st = Stacked.of(motions, origin)
    is_fixed = planes.kind == FIXED
    n, o = st.planes(jnp.where(is_fixed, planes.obj, -1), planes.fixed[:, :3],
                     planes.fixed[:, 3])  # fmt: skip
    edge_obj = jnp.where(is_fixed, -1, planes.obj)
    return dataclasses.replace(
        planes,
        fixed=jnp.concatenate([n, o[:, None]], axis=-1),
        a=st.points(edge_obj, planes.a),
        b=st.points(edge_obj, planes.b),
    )


def moved_surface(surf: Surface, motions: tuple[ObjectMotion, ...]) -> Surface:
    """The per-polygon shading constants (world coordinates) after every polygon's object
    moved: normals and frames rotate, points move, in-plane gradients (barycentric, uv) rotate
    and scale by 1/s, in-plane lengths (``ring2``, ∂P/∂u, ∂P/∂v) by s; uv values stay."""
    st = Stacked.of(motions)
    rot, t, s, c, _ = st.gather(surf.obj)

    def rotate(v):  # (N, ..., 3)
        return jnp.einsum("nij,n...j->n...i", rot, v)

    normal, offset = st.planes(surf.obj, surf.normal, surf.offset)
    inv_s = (1.0 / s)[:, None, None]
    return dataclasses.replace(
        surf,
        normal=normal,
        offset=offset,
        p0=st.points(surf.obj, surf.p0),
        bary=rotate(surf.bary) * inv_s,
        vnormals=rotate(surf.vnormals),
        frame=rotate(surf.frame),
        ring2=surf.ring2 * s[:, None, None],
        uv_grad=rotate(surf.uv_grad) * inv_s,
        pu=rotate(surf.pu) * s[:, None],
        pv=rotate(surf.pv) * s[:, None],
    )
