"""The Cramér–Rao bound for a fit: the covariance an unbiased estimator cannot beat.

For i.i.d. Gaussian pixel noise of standard deviation ``sigma`` (on the weighted
residual), the Fisher information of the fitted variables z is ``JᵀJ / sigma²`` with J the
Jacobian of the residual; a least-squares fit attains its inverse to first order in
``sigma``, which is what the noise study compares against.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Literal

import jax
import jax.numpy as jnp
import numpy as np
from jax.flatten_util import ravel_pytree
from jaxtyping import Array, ArrayLike, Float, PyTree

from ..params import RenderParams
from .model import RenderModel, check_render_model
from .parameterisations import AbstractParameterisation, Unknowns, default_parameterisation
from .residuals import residual_data


def cramer_rao(
    model: RenderModel,
    params: RenderParams,
    select: Callable[[RenderParams], PyTree[Array]],
    sigma: float,
    parameterisation: PyTree[AbstractParameterisation] | None = None,
    *,
    mask: ArrayLike | None = None,
    weights: ArrayLike | None = None,
    space: Literal["user", "internal"] = "user",
) -> Float[Array, "k k"]:
    """Covariance bound ``sigma² (JᵀJ)⁻¹`` of the selection at ``params``.

    **Arguments:** ``model``, ``params``, ``select``, ``parameterisation`` (``None``: the
    selection's default), ``mask`` and ``weights`` as in :func:`jaxshade.fit`; ``sigma``,
    the noise standard deviation of each image entry (of each weighted residual, when
    ``weights`` are given: with ``weights = 1 / var`` use ``sigma=1``).

    **Returns:** with ``space="internal"``, the ``(k, k)`` covariance of the solver's
    variables z (angles in radians for :class:`UnitDirection`, log-values for
    :class:`Positive`); with ``space="user"`` (default), the delta-method covariance
    ``G Σ_z Gᵀ`` of the user values, ``G = d user / d z`` (rank 2 and 3×3 for a unit
    direction). Rows follow ``jax.flatten_util.ravel_pytree`` of the selection.

    The Jacobian is formed densely (``n_residuals × k``): this is for a handful of unknowns.
    Raises ``ValueError`` if the information matrix is singular (an unidentifiable selection).
    """
    check_render_model(model, "cramer_rao")
    if not (isinstance(sigma, int | float | np.floating) and np.isfinite(sigma) and sigma > 0):
        raise ValueError(f"cramer_rao: sigma must be a positive finite number, got {sigma!r}")
    if space not in ("user", "internal"):
        raise ValueError(f"cramer_rao: space must be 'user' or 'internal', got {space!r}")
    if parameterisation is None:
        parameterisation = default_parameterisation(select)
    unknowns = Unknowns(select, parameterisation, "cramer_rao")
    anchor = unknowns.anchor(params)
    image = jax.eval_shape(model.image, params)
    # The Jacobian does not depend on the target: a zero target of the right shape will do.
    data = residual_data(
        np.zeros(image.shape, image.dtype), mask=mask, weights=weights, where="cramer_rao"
    )
    z0, unravel = ravel_pytree(unknowns.to_internal(anchor, anchor))

    def residual(zflat):
        return data(model.image(unknowns.params(unravel(zflat), params, anchor)))

    jac = jax.jit(jax.jacfwd(residual))(z0)  # one compile, not an op-by-op jacfwd
    info = jac.T @ jac
    evals, evecs = jnp.linalg.eigh(info)
    if not bool(evals[0] > evals[-1] * jnp.finfo(info.dtype).eps * info.shape[0]):
        raise ValueError(
            f"cramer_rao: the information matrix JᵀJ of {select!r} is singular "
            f"(eigenvalues {np.asarray(evals)}): the selection is not identifiable here"
        )
    cov = sigma**2 * (evecs / evals[None, :]) @ evecs.T
    if space == "internal":
        return cov
    g = jax.jit(jax.jacfwd(lambda zf: ravel_pytree(unknowns.to_user(unravel(zf), anchor))[0]))(z0)
    return g @ cov @ g.T
