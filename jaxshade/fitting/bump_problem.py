"""The bump-table fit as a least-squares problem: what the images can and cannot see.

Shading sees a bump table F only through its central differences one table cell apart
(Blinn §3, bilinear lookup), ``F[r, c+1] − F[r, c−1]`` and ``F[r+1, c] − F[r−1, c]``, so
adding any table whose central differences vanish changes no image. For an h × w periodic
table that null space is the constant plus, when w (h) is even, the alternating patterns
``(−1)^c``, ``(−1)^r`` and ``(−1)^(r+c)``: up to four directions (:func:`null_modes`). The
problem pins them: a residual per null mode keeps the table's component along it at its
initial value (zero), and :func:`remove_null` takes them out of the answer exactly (so it has
mean zero). A smoothness weight W adds the residuals ``sqrt(W) · (F[r, c+1] − F[r, c])`` and
``sqrt(W) · (F[r+1, c] − F[r, c])`` (periodic) for noisy targets.

:func:`build_problem` is the model and residuals of ``jaxshade fit-bump`` and its twin
:func:`~jaxshade.fitting.bump_min_norm.fit_bump_table` (which solves them by minimum-norm
Levenberg–Marquardt); ``experiments/fit_bump.py`` fits the same problem with
:func:`jaxshade.fit`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, NamedTuple

import jax.numpy as jnp
import numpy as np

from ..rendering import Renderer
from ..rendering.params import RenderParams, params_from_scene
from ..scene.model import Scene
from .stacked import StackedModel

if TYPE_CHECKING:  # annotations only: strings, never evaluated (__future__)
    from jaxtyping import Array, ArrayLike, Float


def null_modes(shape: tuple[int, int]) -> Float[np.ndarray, "k h w"]:
    """Orthonormal tables spanning what the bilinear bump lookup cannot see, shape (k, h, w).

    The constant, and for an even width (height) the alternating pattern along columns
    (rows), and their product when both are even (k = 1, 2 or 4).
    """
    h, w = shape
    r, c = np.mgrid[0:h, 0:w]
    modes = [np.ones((h, w))]
    if w % 2 == 0:
        modes.append((-1.0) ** c)
    if h % 2 == 0:
        modes.append((-1.0) ** r)
    if w % 2 == 0 and h % 2 == 0:
        modes.append((-1.0) ** (r + c))
    m = np.stack(modes)
    return m / np.sqrt(h * w)


def remove_null(
    table: Float[ArrayLike, "h w"], modes: Float[ArrayLike, "k h w"]
) -> Float[Array, "h w"]:
    """``table`` minus its components along the orthonormal ``modes`` (numpy or JAX input)."""
    coef = jnp.einsum("khw,hw->k", modes, table)
    return table - jnp.einsum("k,khw->hw", coef, modes)


class BumpProblem(NamedTuple):
    """What :func:`build_problem` returns (unpacks as ``model, params0, target, modes``).

    - ``model``: a :class:`StackedModel` (the renders, then the pinning/smoothness rows);
    - ``params0``: the scene's params with a zero table for the fitted material;
    - ``target``: the stacked targets, float64, zeros in the extra rows;
    - ``modes``: the null modes, shape (k, h, w), in the problem's dtype.
    """

    model: StackedModel
    params0: RenderParams
    target: Float[np.ndarray, "rows cols 3"]
    modes: Float[Array, "k h w"]


def _with_zero_table(params: RenderParams, index: int, dtype) -> RenderParams:
    tables = list(params.bump_tables)
    tables[index] = jnp.zeros(tuple(tables[index].shape), dtype)
    return dataclasses.replace(params, bump_tables=tuple(tables))


def _renders(scene: Scene, params0: RenderParams, per_light: bool, dtype) -> list:
    """One renderer of all lights, or one per light (that light alone plus ambient)."""
    if not per_light:
        return [(Renderer(scene, params=params0, dtype=dtype), None)]
    parts = []
    for k in range(len(scene.lights)):
        one = dataclasses.replace(scene, lights=(scene.lights[k],))
        p1 = dataclasses.replace(params0, lights=(params0.lights[k],))
        parts.append((Renderer(one, params=p1, dtype=dtype), (k,)))
    return parts


def build_problem(
    scene: Scene,
    table_index: int,
    targets: Sequence[Float[ArrayLike, "H W 3"]],
    smoothness: float,
    dtype=None,
) -> BumpProblem:
    """The model, start params and stacked target of a bump fit (see the module docstring).

    Args:
        scene: the scene (its table for the material sets only the table's shape).
        table_index: index of the table in ``params.bump_tables``.
        targets: (H, W, 3) images: one (all lights) or one per light.
        smoothness: W ≥ 0, the weight of the finite-difference residuals.
        dtype: the renders' float type (default float64).
    """
    dtype = dtype or jnp.float64
    params0 = _with_zero_table(params_from_scene(scene, dtype), table_index, dtype)
    shape = tuple(params0.bump_tables[table_index].shape)
    parts = _renders(scene, params0, len(targets) != 1, dtype)
    modes = jnp.asarray(null_modes(shape), dtype)
    sqrt_w = math.sqrt(smoothness)

    def extra(params: RenderParams) -> Float[Array, " n"]:
        t = params.bump_tables[table_index]
        # pin the invisible components at their start value (zero); see the module docstring
        res = [jnp.einsum("khw,hw->k", modes, t)]
        if smoothness > 0:
            res.append(sqrt_w * (jnp.roll(t, -1, axis=1) - t).ravel())
            res.append(sqrt_w * (jnp.roll(t, -1, axis=0) - t).ravel())
        return jnp.concatenate(res)

    model = StackedModel(parts, extra)
    cols = targets[0].shape[1]
    pad = np.zeros((model.extra_rows(cols), cols, 3))
    target = np.concatenate([*(np.asarray(t, np.float64) for t in targets), pad], axis=0)
    return BumpProblem(model, params0, target, modes)
