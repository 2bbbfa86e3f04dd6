"""A bump-table fit that converges when the images determine only part of the table.

``fit_bump_table`` fits table ``m`` of a scene to one target (all lights) or one target per
light with :func:`~jaxshade.fitting.min_norm.min_norm_least_squares` (minimum-norm
Levenberg–Marquardt on JᵀJ; no inner iterative solve, so no inner limit ends the fit), and
reports what the images determine (:mod:`~jaxshade.fitting.identifiability`) at the solution:
the numerical rank of the *image* Jacobian at relative tolerance τ, and the per-texel
determination map. The table returned is the start (zeros) plus the minimum-norm change:
the components the images do not determine stay at zero, the null modes of the bilinear
lookup (the constant and the alternating patterns, :func:`null_modes`) among them.

JᵀJ comes from a colour-compressed sparse Jacobian (:class:`~jaxshade.fitting.coloured.
ColouredGram`, 2 · C + 1 JVPs, C = 16 colours for sides divisible by 4), whose locality
(a pixel reads a 4 × 4 block of texels) is verified at every point; where it does not hold
(the bicubic interpolant, a smoothing filter) the fit falls back to JᵀJ from blocks of JVPs
and VJPs (:class:`~jaxshade.fitting.identifiability.BlockGram`). Neither forms the dense
m × n Jacobian: a 64 × 64 table's JᵀJ is 134 MB. ``smoothness W > 0`` adds the residuals
``sqrt(W) (F[r, c+1] − F[r, c])`` and ``sqrt(W) (F[r+1, c] − F[r, c])`` (periodic); the
rank reported is still that of the images alone.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import jax.numpy as jnp
import numpy as np

from .bump_problem import build_problem, null_modes
from .coloured import ColouredGram, table_colouring
from .identifiability import DEFAULT_TOLERANCE, GramEigh, Identifiability
from .min_norm import MinNormResult, min_norm_least_squares
from .stacked import StackedModel

if TYPE_CHECKING:  # annotations only: strings, never evaluated (__future__)
    from jaxtyping import Float


@dataclass(frozen=True)
class BumpFit:
    """The outcome of :func:`fit_bump_table`.

    ``table``: (h, w), the start plus the minimum-norm change, null modes removed;
    ``solve``: the :class:`~jaxshade.fitting.min_norm.MinNormResult`; ``images``: the
    :class:`~jaxshade.fitting.identifiability.Identifiability` of the images' Jacobian at the
    table; ``uncertainty``: (h, w), the determination map (1 determined, 0 unseen);
    ``n_residuals``: image entries fitted (pixels × channels × targets);
    ``image_loss``: ``0.5 · Σ (image − target)²`` at ``table`` (no smoothness rows).
    """

    table: Float[np.ndarray, "h w"]
    solve: MinNormResult
    images: Identifiability
    uncertainty: Float[np.ndarray, "h w"]
    n_residuals: int
    image_loss: float
    null_modes: int


def _residuals(scene, table_index, targets, smoothness):
    """(image residual fn, fit residual fn, shape, n image entries, (model, params_at))."""
    model, params0, _, _ = build_problem(scene, table_index, targets, 0.0)
    images = StackedModel(model.parts)  # the images only: no pinning rows
    shape = tuple(int(s) for s in params0.bump_tables[table_index].shape)
    target = jnp.asarray(np.concatenate([np.asarray(t, np.float64) for t in targets]).ravel())

    def params_at(x):
        tables = list(params0.bump_tables)
        tables[table_index] = x.reshape(shape)
        return dataclasses.replace(params0, bump_tables=tuple(tables))

    def image_residual(x):
        return jnp.ravel(images.image(params_at(x))) - target

    if smoothness <= 0:
        return image_residual, image_residual, shape, int(target.size), (model, params_at)
    sqrt_w = float(np.sqrt(smoothness))

    def fit_residual(x):
        t = x.reshape(shape)
        return jnp.concatenate([
            image_residual(x),
            sqrt_w * (jnp.roll(t, -1, axis=1) - t).ravel(),
            sqrt_w * (jnp.roll(t, -1, axis=0) - t).ravel(),
        ])  # fmt: skip

    return image_residual, fit_residual, shape, int(target.size), (model, params_at)


def fit_bump_table(
    scene,
    table_index: int,
    targets: list,
    *,
    smoothness: float = 0.0,
    tolerance: float = DEFAULT_TOLERANCE,
    max_steps: int = 256,
    callback: Callable[[int, float, np.ndarray], None] | None = None,
) -> BumpFit:
    """Fit bump table ``table_index`` of ``scene`` to ``targets`` (see the module docstring).

    ``targets``: one (H, W, 3) image (all lights) or one per light (each light alone plus
    ambient). ``tolerance``: τ, relative rank tolerance on the Jacobian's singular values.
    ``max_steps``: accepted LM steps at most. ``callback(step, loss, x)`` after each step.
    """
    image_fn, fit_fn, shape, n_img, (model, params_at) = _residuals(
        scene, table_index, targets, smoothness
    )
    gram = ColouredGram(tuple(int(c) for c in table_colouring(shape)))
    solve = min_norm_least_squares(fit_fn, np.zeros(shape[0] * shape[1]), tolerance=tolerance,
                                   max_steps=max_steps, gram=gram, callback=callback)
    modes = null_modes(shape).reshape(-1, shape[0] * shape[1])
    x = solve.x - modes.T @ (modes @ solve.x)
    if smoothness > 0:
        images = GramEigh(gram=gram)(image_fn, jnp.asarray(x), tolerance)
    else:
        images = solve.identifiability
    r = np.asarray(image_fn(jnp.asarray(x)))
    model.check(params_at(jnp.asarray(x)))
    return BumpFit(
        table=x.reshape(shape), solve=solve, images=images,
        uncertainty=images.determination.reshape(shape), n_residuals=n_img,
        image_loss=0.5 * float(r @ r), null_modes=int(modes.shape[0]),
    )
