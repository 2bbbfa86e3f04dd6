"""What a light fit's targets determine: the Jacobian's rank over the fitted parts, and the
parts that trade off against each other.

After a fit of several parts (a light's position and strength, an area light's size and
radiance, the ambient), the image Jacobian J with respect to the solver's variables z tells
which combinations the targets pin down: its singular values s_i, columns scaled to common
units (positions in scene diagonals; log-scales, angles and log-strengths as they are), and
right singular vectors. A direction with s_i ≤ τ · s_max is undetermined (moving along it
changes no pixel, to first order): e.g. an area light's size against its radiance when the
target shows no penumbra — a smaller, brighter emitter lights the scene the same. The
weakest direction is reported by part, so the command line can say what trades off.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import jax
import numpy as np
from jax.flatten_util import ravel_pytree

from .identifiability import DEFAULT_TOLERANCE
from .parameterisations import Unknowns, default_parameterisation
from .residuals import residual_data


@dataclass(frozen=True)
class TradeOffs:
    """``unknowns``: the solver's variables; ``determined``: how many directions the targets
    determine at relative tolerance ``tolerance``; ``ratio``: the smallest singular value over
    the largest (the fit's conditioning); ``weakest``: the direction of the smallest, as
    ``{part: weight}`` (unit length over all variables; a part's weight is the norm of its
    variables' components, signed by the largest of them)."""

    unknowns: int
    determined: int
    tolerance: float
    ratio: float
    weakest: dict[str, float]

    @property
    def undetermined(self) -> int:
        return self.unknowns - self.determined

    def describe(self) -> str:
        """One line for the command line's warning."""
        parts = ", ".join(f"{w:+.2f} {name}" for name, w in self.weakest.items()
                          if abs(w) >= 0.05)  # fmt: skip
        if not self.undetermined:
            return (f"the targets determine all {self.unknowns} directions; the weakest is "
                    f"{parts} (singular value ratio {self.ratio:.2g})")
        return (f"the targets determine {self.determined} of {self.unknowns} directions; "
                f"they trade off along {parts} (singular value ratio {self.ratio:.2g})")


def trade_offs(
    model,
    params,
    select: Callable,
    names: Sequence[str],
    *,
    scales: Sequence[float] | None = None,
    tolerance: float = DEFAULT_TOLERANCE,
) -> TradeOffs:
    """:class:`TradeOffs` of ``select`` at ``params`` (the fitted estimate).

    ``names``: one label per part of the selection (a tuple selection's parts, in order; a
    single array: one name); ``scales``: per part, the length that makes one unit of its
    variables (default 1: a position's part should be given the scene diagonal).
    """
    unknowns = Unknowns(select, default_parameterisation(select), "trade_offs")
    anchor = unknowns.anchor(params)
    z = unknowns.to_internal(anchor, anchor)
    parts = z if isinstance(z, tuple) else (z,)
    if len(parts) != len(names):
        raise ValueError(f"trade_offs: {len(names)} names for {len(parts)} parts")
    sizes = [int(np.size(p)) for p in parts]
    z0, unravel = ravel_pytree(z)
    image = jax.eval_shape(model.image, params)
    data = residual_data(np.zeros(image.shape, image.dtype), where="trade_offs")

    def residual(zflat):
        return data(model.image(unknowns.params(unravel(zflat), params, anchor)))

    jac = np.asarray(jax.jit(jax.jacfwd(residual))(z0), dtype=np.float64)
    col = np.repeat(np.asarray(scales if scales is not None else [1.0] * len(sizes), float),
                    sizes)  # fmt: skip
    jac = jac * col[None, :]  # d residual / d (variable in common units: z / scale)
    _, s, vt = np.linalg.svd(jac, full_matrices=False)
    s_max = float(s[0]) if s.size and s[0] > 0 else 1.0
    determined = int(np.sum(s > tolerance * s_max))
    v = vt[-1]
    weakest, start = {}, 0
    for name, n in zip(names, sizes, strict=True):
        comp = v[start : start + n]
        start += n
        big = comp[int(np.argmax(np.abs(comp)))]
        weakest[name] = float(np.sign(big) * np.linalg.norm(comp))
    return TradeOffs(int(z0.size), determined, float(tolerance), float(s[-1] / s_max), weakest)
