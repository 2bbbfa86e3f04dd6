"""The Cramér–Rao bound for a fit: the covariance an unbiased estimator cannot beat.

For i.i.d. Gaussian pixel noise of standard deviation ``sigma`` (on the weighted
residual), the Fisher information of the fitted variables z is ``JᵀJ / sigma²`` with J the
Jacobian of the residual; a least-squares fit attains its inverse to first order in
``sigma``, which is what the noise study compares against.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal

import jax
import jax.numpy as jnp
import numpy as np
from jax.flatten_util import ravel_pytree

from ..rendering.params import RenderParams
from .model import RenderModel, check_render_model
from .parameterisations import AbstractParameterisation, Unknowns, default_parameterisation
from .residuals import residual_data

if TYPE_CHECKING:  # annotations only: strings, never evaluated (__future__)
    from jaxtyping import Array, ArrayLike, Float, PyTree


@dataclass(frozen=True)
class CramerRaoBound:
    """The bound of :func:`cramer_rao_bound`, in both spaces, from one image Jacobian.

    ``internal``: the ``(k, k)`` covariance of the solver's variables z (angles in radians for
    :class:`UnitDirection`, log-values for :class:`Positive`). :attr:`jacobian`: the chart's
    ``G = d user / d z`` at the estimate, shape ``(m, k)``, formed on first use. :attr:`user`:
    the delta-method covariance ``G Σ_z Gᵀ`` of the user values, ``(m, m)`` (rank 2 and 3×3
    for a unit direction). Rows follow ``jax.flatten_util.ravel_pytree`` of the selection.
    """

    internal: Float[Array, "k k"]
    chart_jacobian: Callable[[], Float[Array, "m k"]] = field(repr=False)

    @functools.cached_property
    def jacobian(self) -> Float[Array, "m k"]:
        return self.chart_jacobian()

    @property
    def user(self) -> Float[Array, "m m"]:
        return self.jacobian @ self.internal @ self.jacobian.T


def cramer_rao_bound(
    model: RenderModel,
    params: RenderParams,
    select: Callable[[RenderParams], PyTree[Array]],
    sigma: float,
    parameterisation: PyTree[AbstractParameterisation] | None = None,
    *,
    mask: ArrayLike | None = None,
    weights: ArrayLike | None = None,
    where: str = "cramer_rao_bound",
) -> CramerRaoBound:
    """Covariance bound ``sigma² (JᵀJ)⁻¹`` of the selection at ``params``, in both spaces.

    **Arguments:** ``model``, ``params``, ``select``, ``parameterisation`` (``None``: the
    selection's default), ``mask`` and ``weights`` as in :func:`jaxshade.fit`; ``sigma``,
    the noise standard deviation of each image entry (of each weighted residual, when
    ``weights`` are given: with ``weights = 1 / var`` use ``sigma=1``); ``where`` names the
    caller in error messages.

    **Returns:** a :class:`CramerRaoBound` (``.internal`` and ``.user``): for reporting a
    direction's bound both as angles and as unit-vector components from one Jacobian.

    The Jacobian is formed densely (``n_residuals × k``): this is for a handful of unknowns.
    Raises ``ValueError`` if the information matrix is singular (an unidentifiable selection).
    """
    cov, unknowns, anchor, z0, unravel = _internal(
        model, params, select, sigma, parameterisation, mask, weights, where
    )
    return CramerRaoBound(cov, functools.partial(_chart_jacobian, unknowns, anchor, z0, unravel))


def cramer_rao(
    model: RenderModel,
    params: RenderParams,
    select: Callable[[RenderParams], PyTree[Array]],
    sigma: float,
    *args: Any,
    space: Literal["user", "internal"] = "user",
    **kwargs: Any,
) -> Float[Array, "k k"]:
    """The covariance bound of :func:`cramer_rao_bound` (same arguments) in one ``space``:
    ``"user"`` (default) for :attr:`CramerRaoBound.user`, ``"internal"`` for ``.internal``."""
    if space not in ("user", "internal"):
        raise ValueError(f"cramer_rao: space must be 'user' or 'internal', got {space!r}")
    bound = cramer_rao_bound(model, params, select, sigma, *args, where="cramer_rao", **kwargs)
    return bound.internal if space == "internal" else bound.user


def _internal(model, params, select, sigma, parameterisation, mask, weights, where):
    """``(Σ_z, unknowns, anchor, z0, unravel)``: the covariance of the flat solver variables."""
    check_render_model(model, where)
    if not (isinstance(sigma, int | float | np.floating) and np.isfinite(sigma) and sigma > 0):
        raise ValueError(f"{where}: sigma must be a positive finite number, got {sigma!r}")
    if parameterisation is None:
        parameterisation = default_parameterisation(select)
    unknowns = Unknowns(select, parameterisation, where)
    anchor = unknowns.anchor(params)
    image = jax.eval_shape(model.image, params)
    # The Jacobian does not depend on the target: a zero target of the right shape will do.
    data = residual_data(
        np.zeros(image.shape, image.dtype), mask=mask, weights=weights, where=where
    )
    z0, unravel = ravel_pytree(unknowns.to_internal(anchor, anchor))

    def residual(zflat):
        return data(model.image(unknowns.params(unravel(zflat), params, anchor)))

    jac = jax.jit(jax.jacfwd(residual))(z0)  # one compile, not an op-by-op jacfwd
    info = jac.T @ jac
    evals, evecs = jnp.linalg.eigh(info)
    if not bool(evals[0] > evals[-1] * jnp.finfo(info.dtype).eps * info.shape[0]):
        raise ValueError(
            f"{where}: the information matrix JᵀJ of {select!r} is singular "
            f"(eigenvalues {np.asarray(evals)}): the selection is not identifiable here"
        )
    cov = sigma**2 * (evecs / evals[None, :]) @ evecs.T
    return cov, unknowns, anchor, z0, unravel


def _chart_jacobian(unknowns, anchor, z0, unravel) -> Float[Array, "m k"]:
    """``G = d user / d z`` at ``z0`` (the flat solver variables at the anchor)."""
    return jax.jit(
        jax.jacfwd(lambda zf: ravel_pytree(unknowns.to_user(unravel(zf), anchor))[0])
    )(z0)
