"""Image residuals: what a fit drives to zero.

The residual of a render against a target is the flattened, weighted difference

    r = sqrt(weights) * (image - target),   restricted to ``mask``,

and the loss that every solver in :mod:`jaxshade.fitting` reports is the optimistix convention
``loss = 0.5 * sum(r**2)``. ``weights`` multiply the *squared* residual, so inverse
variances ``1 / sigma**2`` give the usual chi-squared (and ``loss = 0.5 * chi2``).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from ..rendering.params import RenderParams
from .model import RenderModel, check_render_model
from .parameterisations import AbstractParameterisation, Unknowns, default_parameterisation

if TYPE_CHECKING:  # annotations only: strings, never evaluated (__future__)
    from jaxtyping import Array, ArrayLike, Float, Int, PyTree


class ResidualData(eqx.Module):
    """The target side of a residual, pre-flattened: a pytree of arrays only.

    ``target``, ``sqrt_weights``: shape ``(n,)``, the selected entries of the target image and
    of ``sqrt(weights)`` (``None`` for unit weights). ``index``: shape ``(n,)``, positions in
    the flattened ``(rows, cols, 3)`` image (``None`` when nothing is masked out).
    """

    target: Float[Array, " n"]
    sqrt_weights: Float[Array, " n"] | None
    index: Int[Array, " n"] | None

    def __call__(self, image: Float[Array, "rows cols 3"]) -> Float[Array, " n"]:
        flat = jnp.ravel(image)
        if self.index is not None:
            flat = flat[self.index]
        r = flat - self.target
        if self.sqrt_weights is not None:
            r = r * self.sqrt_weights
        return r

    @property
    def size(self) -> int:
        return int(self.target.shape[0])


def residual_data(
    target: ArrayLike,
    *,
    image_shape: tuple[int, ...] | None = None,
    mask: ArrayLike | None = None,
    weights: ArrayLike | None = None,
    where: str = "image_residuals",
) -> ResidualData:
    """Validate ``target`` / ``mask`` / ``weights`` and flatten them into :class:`ResidualData`.

    ``target``: shape ``(rows, cols, 3)``, finite. ``mask``: boolean, shape ``(rows, cols)`` or
    ``(rows, cols, 3)``; ``True`` keeps a pixel (channel). ``weights``: non-negative, finite,
    broadcastable to the target's shape. ``image_shape``, when given, is the model's image
    shape, which the target must match.
    """
    t = np.asarray(target)
    if t.ndim != 3 or t.shape[-1] != 3:
        raise ValueError(f"{where}: target must have shape (rows, cols, 3), got {t.shape}")
    if image_shape is not None and tuple(image_shape) != t.shape:
        raise ValueError(
            f"{where}: target shape {t.shape} does not match the model's image shape "
            f"{tuple(image_shape)}"
        )
    if not np.issubdtype(t.dtype, np.floating):
        t = t.astype(jnp.zeros(()).dtype)
    if not np.all(np.isfinite(t)):
        raise ValueError(f"{where}: target has {int(np.sum(~np.isfinite(t)))} non-finite entries")

    index = None
    if mask is not None:
        m = np.asarray(mask)
        if m.dtype != np.bool_:
            raise TypeError(f"{where}: mask must be boolean, got dtype {m.dtype}")
        if m.shape == t.shape[:2]:
            m = np.broadcast_to(m[..., None], t.shape)
        elif m.shape != t.shape:
            raise ValueError(
                f"{where}: mask must have shape {t.shape[:2]} or {t.shape}, got {m.shape}"
            )
        if not m.any():
            raise ValueError(f"{where}: mask selects no pixels")
        if not m.all():  # a full mask is the same as none, and cheaper
            index = np.flatnonzero(m.reshape(-1))

    sqrt_w = None
    if weights is not None:
        w = np.asarray(weights, dtype=t.dtype)
        try:
            w = np.broadcast_to(w, t.shape)
        except ValueError:
            raise ValueError(
                f"{where}: weights of shape {w.shape} do not broadcast to the target's "
                f"shape {t.shape}"
            ) from None
        if not np.all(np.isfinite(w)) or np.any(w < 0):
            raise ValueError(f"{where}: weights must be finite and non-negative")
        sqrt_w = np.sqrt(w).reshape(-1)

    flat = t.reshape(-1)
    if index is not None:
        flat = flat[index]
        sqrt_w = None if sqrt_w is None else sqrt_w[index]
    return ResidualData(
        target=jnp.asarray(flat),
        sqrt_weights=None if sqrt_w is None else jnp.asarray(sqrt_w),
        index=None if index is None else jnp.asarray(index),
    )


def image_residuals(
    model: RenderModel,
    target: ArrayLike,
    *,
    mask: ArrayLike | None = None,
    weights: ArrayLike | None = None,
) -> Callable[[RenderParams], Float[Array, " n"]]:
    """The residual function ``params -> sqrt(weights) * (model.image(params) - target)``.

    **Arguments:** ``model``, a :class:`~jaxshade.fitting.model.RenderModel`; ``target``, shape
    ``(rows, cols, 3)``; ``mask`` and ``weights`` as in :func:`residual_data`.

    **Returns:** a jit-able function of a :class:`RenderParams` giving the flattened residual,
    shape ``(n,)`` with ``n`` the number of unmasked entries. Its loss is
    ``0.5 * sum(r**2)``. :func:`jaxshade.fit` composes it with the selection and the
    parameterisation to get a function of the fitted variables.
    """
    check_render_model(model, "image_residuals")
    data = residual_data(target, mask=mask, weights=weights)

    def residuals(params: RenderParams) -> Float[Array, " n"]:
        return data(model.image(params))

    return residuals


def fitted_residuals(
    model: RenderModel,
    params0: RenderParams,
    target: ArrayLike,
    *,
    select: Callable[[RenderParams], PyTree[Array]],
    parameterisation: PyTree[AbstractParameterisation] | None = None,
    mask: ArrayLike | None = None,
    weights: ArrayLike | None = None,
) -> tuple[Callable[[PyTree[Array]], Float[Array, " n"]], PyTree[Array]]:
    """The residual as a function of the fitted variables, and their start value.

    Returns ``(residuals, z0)``: ``residuals(z)`` is :func:`image_residuals` at ``params0``
    with the selection set to the user value of the internal variables ``z`` (the chart is
    anchored at ``params0``); ``z0`` gives back ``params0``. This is the function
    :func:`jaxshade.fit` hands to optimistix (for one outer step).
    """
    check_render_model(model, "fitted_residuals")
    if parameterisation is None:
        parameterisation = default_parameterisation(select)
    unknowns = Unknowns(select, parameterisation, "fitted_residuals")
    anchor = unknowns.anchor(params0)
    data = residual_data(target, mask=mask, weights=weights, where="fitted_residuals")

    def residuals(z: PyTree[Array]) -> Float[Array, " n"]:
        return data(model.image(unknowns.params(z, params0, anchor)))

    return residuals, unknowns.to_internal(anchor, anchor)

