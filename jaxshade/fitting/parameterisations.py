"""Parameterisations: how a fitted quantity is written in unconstrained solver variables.

A parameterisation maps each selected array (its *user* value, as it sits in the
:class:`~jaxshade.rendering.params.RenderParams`) to the *internal* variables the solver moves, and
back. Both maps take an ``anchor``: the user value at the start of the current outer step, which a
chart may use to centre itself (:class:`UnitDirection` does; the others ignore it).

=================  =====================================================================
``Identity()``     internal = user.
``Positive()``     user = exp(internal): a log parameterisation, so intensities stay > 0.
``UnitDirection()`` a 3-vector as two angles (theta, phi), in radians, in a chart centred
                   on the anchor's direction; user value is the unit vector (see below).
=================  =====================================================================
"""

from __future__ import annotations

import abc
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import equinox as eqx
import jax
import jax.numpy as jnp
import jax.tree_util as jtu
import numpy as np

from ..rendering.params import RenderParams

if TYPE_CHECKING:  # annotations only: strings, never evaluated (__future__)
    from jaxtyping import Array, Float, PyTree


class AbstractParameterisation(eqx.Module):
    """Maps one selected array between user space and the solver's internal variables."""

    @abc.abstractmethod
    def to_internal(self, value: Array, anchor: Array) -> Array:
        """Internal variables for the user ``value`` (``anchor``: shape of ``value``)."""

    @abc.abstractmethod
    def to_user(self, z: Array, anchor: Array) -> Array:
        """User value for internal variables ``z``; differentiable in ``z``."""

    def validate(self, value: np.ndarray, where: str) -> None:
        """Raise ``ValueError`` naming ``where`` if ``value`` (concrete) is outside the domain."""


class Identity(AbstractParameterisation):
    """Fit the value itself (positions, ambient, bump tables)."""

    def to_internal(self, value, anchor):
        return value

    def to_user(self, z, anchor):
        return z


class Positive(AbstractParameterisation):
    """Fit ``log(value)``: the value stays strictly positive (intensity, irradiance).

    Log rather than softplus: scale-free (a relative change is the same step at every
    intensity), so the solver's tolerances mean relative precision. The start must be > 0.
    """

    def to_internal(self, value, anchor):
        return jnp.log(value)

    def to_user(self, z, anchor):
        return jnp.exp(z)

    def validate(self, value, where):
        if not np.all(np.asarray(value) > 0):
            raise ValueError(f"{where}: Positive() needs a start value > 0, got {value}")


def _frame(anchor: Float[Array, "3"]) -> tuple[Array, Array, Array]:
    """An orthonormal frame (e1, e2, e3) with e1 along ``anchor``."""
    e1 = anchor / jnp.linalg.norm(anchor)
    # Cross with the coordinate axis least aligned with e1, so e2 is never degenerate.
    axis = jnp.eye(3, dtype=e1.dtype)[jnp.argmin(jnp.abs(e1))]
    e2 = jnp.cross(e1, axis)
    e2 = e2 / jnp.linalg.norm(e2)
    return e1, e2, jnp.cross(e1, e2)


class UnitDirection(AbstractParameterisation):
    """A direction (a 3-vector of any non-zero length) as two angles, in radians.

    Chart: with (e1, e2, e3) an orthonormal frame whose e1 is the anchor's direction,
    ``u(theta, phi) = cos(theta) (cos(phi) e1 + sin(phi) e2) + sin(theta) e3``. So
    ``(0, 0)`` is the anchor, the map is an isometry to first order there (one radian of
    either angle is one radian of arc), and its only singularity (theta = ±pi/2) is 90°
    away from the start of each outer step. Two unknowns for two degrees of freedom: no
    gauge direction, so JᵀJ is regular and :func:`~jaxshade.fitting.cramer_rao` is defined.

    The user value is the *unit* vector ``u``; a fitted direction comes back unit length
    (the length of a directional light's ``direction`` does not affect the image).
    """

    def to_internal(self, value, anchor):
        e1, e2, e3 = _frame(anchor)
        u = value / jnp.linalg.norm(value)
        a, b, c = u @ e1, u @ e2, u @ e3
        return jnp.stack([jnp.arctan2(c, jnp.hypot(a, b)), jnp.arctan2(b, a)])

    def to_user(self, z, anchor):
        e1, e2, e3 = _frame(anchor)
        theta, phi = z[0], z[1]
        return jnp.cos(theta) * (jnp.cos(phi) * e1 + jnp.sin(phi) * e2) + jnp.sin(theta) * e3

    def validate(self, value, where):
        v = np.asarray(value)
        if v.shape != (3,):
            raise ValueError(f"{where}: UnitDirection() needs a 3-vector, got shape {v.shape}")
        if not np.all(np.isfinite(v)) or np.linalg.norm(v) == 0:
            raise ValueError(f"{where}: UnitDirection() needs a finite non-zero vector, got {v}")


def default_parameterisation(select: Callable) -> AbstractParameterisation:
    """``select.default_parameterisation`` (the helpers in :mod:`jaxshade.fitting.select` have
    one), else ``Identity()``."""
    return getattr(select, "default_parameterisation", Identity())


def _is_param(x: Any) -> bool:
    return isinstance(x, AbstractParameterisation)


class Unknowns:
    """The fitted variables: ``select`` + a parameterisation, as maps to and from params.

    ``parameterisation`` is one :class:`AbstractParameterisation`, applied to every array the
    selection returns, or a pytree of them that is a prefix of the selection's structure
    (e.g. ``(Identity(), Positive())`` for ``lambda p: (p.lights[0].position,
    p.lights[0].intensity)``).
    """

    def __init__(
        self,
        select: Callable[[RenderParams], PyTree[Array]],
        parameterisation: PyTree[AbstractParameterisation],
        where: str,
    ):
        if not callable(select):
            raise TypeError(f"{where}: select must be a function of RenderParams, got {select!r}")
        leaves = jtu.tree_leaves(parameterisation, is_leaf=_is_param)
        if not leaves or not all(_is_param(p) for p in leaves):
            raise TypeError(
                f"{where}: parameterisation must be an AbstractParameterisation (Identity(), "
                f"Positive(), UnitDirection()) or a pytree of them, got {parameterisation!r}"
            )
        self.select = select
        self.parameterisation = parameterisation
        self.where = where

    def _map(self, fn, *trees):
        try:
            return jtu.tree_map(fn, self.parameterisation, *trees, is_leaf=_is_param)
        except ValueError as e:
            raise ValueError(
                f"{self.where}: parameterisation {self.parameterisation!r} does not match the "
                f"structure of the selection: {e}"
            ) from None

    def anchor(self, params: RenderParams) -> PyTree[Array]:
        """The selected user values of ``params``, validated (concrete params only)."""
        try:
            sel = self.select(params)
        except TypeError as e:  # e.g. a direction selected on a point light
            raise TypeError(f"{self.where}: select failed on the parameters: {e}") from e
        except (AttributeError, IndexError, KeyError) as e:
            raise ValueError(
                f"{self.where}: select failed on the parameters: {e} ({_sizes(params)})"
            ) from e
        for leaf in jtu.tree_leaves(sel):
            if not isinstance(leaf, jax.Array | np.ndarray) or not jnp.issubdtype(
                leaf.dtype, jnp.floating
            ):
                raise TypeError(
                    f"{self.where}: select must return floating arrays, got {leaf!r}"
                )

        def check(p, sub):
            for leaf in jtu.tree_leaves(sub):
                p.validate(np.asarray(leaf), self.where)
            return sub

        self._map(check, sel)
        return sel

    def to_internal(self, value: PyTree[Array], anchor: PyTree[Array]) -> PyTree[Array]:
        return self._map(
            lambda p, v, a: jtu.tree_map(p.to_internal, v, a), value, anchor
        )

    def to_user(self, z: PyTree[Array], anchor: PyTree[Array]) -> PyTree[Array]:
        return self._map(lambda p, zz, a: jtu.tree_map(p.to_user, zz, a), z, anchor)

    def params(self, z: PyTree[Array], base: RenderParams, anchor: PyTree[Array]) -> RenderParams:
        """``base`` with the selection replaced by the user value of ``z``."""
        return eqx.tree_at(self.select, base, self.to_user(z, anchor))

    def n_unknowns(self, anchor: PyTree[Array]) -> int:
        z = self.to_internal(anchor, anchor)
        return int(sum(np.size(leaf) for leaf in jtu.tree_leaves(z)))


def _sizes(params: RenderParams) -> str:
    """What a selection can index in ``params``, with the way to get object motions (a
    selection of ``p.motions[i]`` on parameters made without them is the usual slip)."""
    motions = len(params.motions)
    text = (f"the parameters have {len(params.lights)} light(s), {motions} object motion(s) "
            f"and {len(params.bump_tables)} bump table(s)")  # fmt: skip
    if motions == 0:
        text += "; params_from_scene(scene, motions=True) adds one motion per object"
    return text
