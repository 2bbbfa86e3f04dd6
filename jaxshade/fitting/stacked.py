"""A :class:`~jaxshade.fitting.model.RenderModel` that stacks several renders into one image.

One :func:`jaxshade.fit` can then match several targets at once (photometric stereo: the
scene lit by each light alone), plus extra residual rows (regularisers, pinned components)
packed below the images. Used by the bump-table fit (:mod:`jaxshade.fitting.bump_problem`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Hashable, Sequence
from typing import TYPE_CHECKING

import jax
import jax.numpy as jnp

from ..rendering.params import RenderParams
from .model import RenderModel

if TYPE_CHECKING:  # annotations only: strings, never evaluated (__future__)
    from jaxtyping import Array, Float


def restrict_lights(params: RenderParams, lights: Sequence[int] | None) -> RenderParams:
    """``params`` with only the lights ``lights`` (in that order); ``None``: all of them."""
    if lights is None:
        return params
    return dataclasses.replace(params, lights=tuple(params.lights[i] for i in lights))


@dataclasses.dataclass(frozen=True, eq=False)
class StackedModel:
    """Several renders (and extra residual rows) stacked along the row axis.

    - ``parts[i] = (renderer, lights)``: renderer i renders ``params`` restricted to the light
      indices ``lights`` (``None``: all lights); every renderer has the same image width.
    - ``extra(params)``: a flat vector of additional residuals (target zero), packed into rows
      of the images' width (zero-padded at the end); ``None`` for none.

    ``image(params)`` has shape ``(sum of the parts' rows + extra_rows(cols), cols, 3)``.
    """

    parts: tuple[tuple[RenderModel, tuple[int, ...] | None], ...]
    extra: Callable[[RenderParams], Float[Array, " n"]] | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "parts", tuple(self.parts))

    def image(self, params: RenderParams) -> Float[Array, "rows cols 3"]:
        imgs = [r.image(restrict_lights(params, lt)) for r, lt in self.parts]
        if self.extra is not None:
            cols = imgs[0].shape[1]
            e = self.extra(params)
            pad = (-e.shape[0]) % (cols * 3)
            e = jnp.concatenate([e, jnp.zeros(pad, e.dtype)])
            imgs.append(e.reshape(-1, cols, 3))
        return jnp.concatenate(imgs, axis=0)

    def extra_rows(self, cols: int) -> int:
        """Rows the extra residuals take at image width ``cols``."""
        if self.extra is None:
            return 0
        n = jax.eval_shape(self.extra, self.parts[0][0].params0).shape[0]
        return -(-n // (cols * 3))

    def refresh(self, params: RenderParams) -> StackedModel:
        new = tuple((r.refresh(restrict_lights(params, lt)), lt) for r, lt in self.parts)
        if all(n is r for (n, _), (r, _) in zip(new, self.parts, strict=True)):
            return self
        return StackedModel(new, self.extra)

    @property
    def signature(self) -> Hashable:
        return tuple(r.signature for r, _ in self.parts)

    def check(self, params: RenderParams) -> None:
        for r, lt in self.parts:
            r.check(restrict_lights(params, lt))
