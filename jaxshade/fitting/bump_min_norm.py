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
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import jax.numpy as jnp
import jax.tree_util as jtu
import numpy as np

from .bump_problem import build_problem, null_modes
from .coloured import ColouredGram, table_colouring
from .identifiability import DEFAULT_TOLERANCE, GramEigh, Identifiability
from .min_norm import MinNormResult, min_norm_least_squares
from .stacked import restrict_lights

if TYPE_CHECKING:  # annotations only: strings, never evaluated (__future__)
    from jaxtyping import ArrayLike, Float


@dataclass(frozen=True)
class BumpFit:
    """The outcome of :func:`fit_bump_table`.

    ``table``: (h, w), the start plus the minimum-norm change, null modes removed;
    ``solve``: the :class:`~jaxshade.fitting.min_norm.MinNormResult`; ``images``: the
    :class:`~jaxshade.fitting.identifiability.Identifiability` of the images' Jacobian at the
    table (``images.determined`` of ``images.unknowns`` directions, at relative tolerance
    ``images.tolerance``); ``determination``: (h, w), how far the images determine each
    texel (1 determined, 0 seen by no pixel; :attr:`uncertainty` is its complement);
    ``n_residuals``: image entries fitted (pixels × channels × targets);
    ``image_loss``: ``0.5 · Σ (image − target)²`` at ``table`` (no smoothness rows);
    ``null_modes``: how many table patterns the lookup cannot see (removed from ``table``).
    """

    table: Float[np.ndarray, "h w"]
    solve: MinNormResult
    images: Identifiability
    determination: Float[np.ndarray, "h w"]
    n_residuals: int
    image_loss: float
    null_modes: int

    @property
    def uncertainty(self) -> Float[np.ndarray, "h w"]:
        """(h, w), 1 − :attr:`determination`: 0 where the images determine a texel, 1 where
        no pixel sees it."""
        return 1.0 - self.determination

    @property
    def determined(self) -> int:
        """Table directions the images determine (the Jacobian's numerical rank)."""
        return self.images.determined

    @property
    def undetermined(self) -> int:
        """Table directions the images leave at the start (zero)."""
        return self.images.undetermined

    def __repr__(self) -> str:
        h, w = self.table.shape
        return (f"BumpFit(table={h}x{w}, determined={self.determined} of {h * w}, "
                f"image_loss={self.image_loss:.6g}, iterations={self.solve.iterations}, "
                f"converged={self.solve.converged})")  # fmt: skip


@dataclass(frozen=True)
class _TableResidual:
    """The image residual of one bump table, as a function of the flat table: a static key
    (what is computed) separate from its data (the renderers' arrays, the start parameters
    and the target), so one compiled program serves every fit of the same kind
    (:func:`~jaxshade.fitting.identifiability.as_traced_fn`): a second fit compiles nothing.

    ``parts``: per render, (the renderer's static key, the light indices it renders);
    ``applies``: the renderers' ``apply`` functions (equal keys compute the same, so they take
    no part in comparisons); ``smoothness``: W ≥ 0, with the image rows alone when 0 or when
    ``images_only``."""

    parts: tuple
    table_index: int
    shape: tuple[int, int]
    smoothness: float
    images_only: bool
    applies: tuple = field(compare=False)

    def __call__(self, data, x):
        dynamics, params0, target = data
        tables = list(params0.bump_tables)
        tables[self.table_index] = x.reshape(self.shape)
        params = dataclasses.replace(params0, bump_tables=tuple(tables))
        imgs = [apply(dyn, restrict_lights(params, lights))
                for apply, dyn, (_, lights) in zip(self.applies, dynamics, self.parts, strict=True)]
        r = jnp.concatenate([jnp.ravel(i) for i in imgs]) - target
        if self.images_only or self.smoothness <= 0:
            return r
        t, sqrt_w = x.reshape(self.shape), float(np.sqrt(self.smoothness))
        return jnp.concatenate([
            r, sqrt_w * (jnp.roll(t, -1, axis=1) - t).ravel(),
            sqrt_w * (jnp.roll(t, -1, axis=0) - t).ravel(),
        ])  # fmt: skip


def _residuals(scene, table_index, targets, smoothness):
    """(image residual fn, fit residual fn, shape, n image entries, (model, params_at)); the
    residuals are ``jax.tree_util.Partial`` s of a :class:`_TableResidual`."""
    model, params0, _, _ = build_problem(scene, table_index, targets, 0.0)
    shape = tuple(int(s) for s in params0.bump_tables[table_index].shape)
    target = jnp.asarray(np.concatenate([np.asarray(t, np.float64) for t in targets]).ravel())
    splits = [renderer.split() for renderer, _ in model.parts]
    parts = tuple((key, lights) for (key, _, _), (_, lights) in zip(splits, model.parts,
                                                                   strict=True))  # fmt: skip
    data = (tuple(dyn for _, dyn, _ in splits), params0, target)
    applies = tuple(apply for _, _, apply in splits)

    def residual(images_only: bool) -> jtu.Partial:
        static = _TableResidual(parts, table_index, shape, float(smoothness), images_only,
                                applies)  # fmt: skip
        return jtu.Partial(static, data)

    def params_at(x):
        tables = list(params0.bump_tables)
        tables[table_index] = x.reshape(shape)
        return dataclasses.replace(params0, bump_tables=tuple(tables))

    return residual(True), residual(False), shape, int(target.size), (model, params_at)


def table_index(scene, material: str | int | None) -> int:
    """The index in ``params.bump_tables`` of ``material``'s table: a material name, an
    index, or ``None`` for the scene's only bump-mapped material. ``ValueError`` naming the
    bump-mapped materials otherwise."""
    names = scene.bump_material_names()
    have = ", ".join(repr(n) for n in names) or "none"
    if material is None:
        if len(names) == 1:
            return 0
        raise ValueError(f"fit_bump_table: name the material to fit (bump materials: {have})")
    if isinstance(material, (int, np.integer)) and not isinstance(material, bool):
        if 0 <= int(material) < len(names):
            return int(material)
        raise ValueError(f"fit_bump_table: no bump table {material} (bump materials: {have})")
    if material not in names:
        raise ValueError(f"fit_bump_table: {material!r} is not a bump-mapped material "
                         f"(bump materials: {have})")  # fmt: skip
    return names.index(material)


def fit_bump_table(
    scene,
    targets: Sequence[Float[ArrayLike, "H W 3"]] | Float[ArrayLike, "H W 3"],
    material: str | int | None = None,
    *,
    smoothness: float = 0.0,
    tolerance: float = DEFAULT_TOLERANCE,
    max_steps: int = 256,
    callback: Callable[[int, float, np.ndarray], None] | None = None,
) -> BumpFit:
    """Fit the bump table of ``material`` in ``scene`` to target images (module docstring).

    ``targets``: one (H, W, 3) image (the scene with all its lights), or a list with one
    image per light (that light alone plus ambient: photometric stereo), linear values.
    ``material``: the bump-mapped material's name or its index among the bump tables;
    ``None`` when the scene has one. The fit starts from a flat table (zeros) of the
    material's table shape. ``smoothness``: W ≥ 0, adds periodic finite-difference rows
    ``sqrt(W) · (F[r, c+1] − F[r, c])`` and the same along rows. ``tolerance``: τ, relative
    rank tolerance on the Jacobian's singular values. ``max_steps``: accepted LM steps at
    most. ``callback(step, loss, x)`` after each step.

    Returns a :class:`BumpFit`: the table, how many directions the images determine
    (``determined``, ``undetermined``) and the per-texel ``determination`` map. Programs are
    compiled once per kind of problem (scene sizes, image size, number of targets): a second
    fit of the same kind compiles nothing.
    """
    m = table_index(scene, material)
    if hasattr(targets, "shape") and np.ndim(targets) == 3:
        targets = [targets]
    targets = list(targets)
    image_fn, fit_fn, shape, n_img, (model, params_at) = _residuals(
        scene, m, targets, smoothness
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
        determination=images.determination.reshape(shape), n_residuals=n_img,
        image_loss=0.5 * float(r @ r), null_modes=int(modes.shape[0]),
    )
