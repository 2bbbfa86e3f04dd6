"""The verdict of a bump-table fit: ``converged``, ``local_minimum`` or ``not_converged``.

A rule of this module's own (issue 14 asks every fit for one; a shared verdict module for
the light fits was in progress elsewhere when this was written, and the two should become
one):

==================  ========================================================================
``converged``       the minimum-norm solve met its criteria (a small step, or a zero
                    gradient in the determined subspace) **and**
                    ``residual_rms <= KAPPA * sigma``.
``local_minimum``   the solve met its criteria but the residual is more than the noise
                    explains.
``not_converged``   the solve stopped at ``max_steps``.
==================  ========================================================================

``residual_rms = sqrt(mean((image − target)²))`` over every target entry (no smoothness rows).
``sigma = sqrt(s² + (q/2)² + floor²)``: ``s`` the noise standard deviation, given or
estimated from the targets by Immerkær's method (J. Immerkær, "Fast noise variance
estimation", CVIU 64(2), 1996: ``s = sqrt(π/2) / (6 (H−2)(W−2)) · Σ |I * M|`` with the 3 × 3
mask ``M = [[1, −2, 1], [−2, 4, −2], [1, −2, 1]]``, per target and channel, the channels and
targets pooled by their mean); ``q/2`` half the quantisation step when a target holds only
multiples of 1/255 or 1/65535 (a PNG read back); ``floor = sqrt(eps_float64) · max(1,
max |target|)``, the precision below which a residual is zero. ``KAPPA = 1.5``. Noise-free
targets give ``s ≈ 0`` only where the image is piecewise linear; bump shading is not, so the
estimate over-states noise on smooth synthetic targets — a bias toward ``converged`` that
is small next to the gap between a right fit (residual ~1e-10) and a wrong one.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

Verdict = Literal["converged", "local_minimum", "not_converged"]
KAPPA = 1.5


def immerkaer_sigma(image: np.ndarray) -> float:
    """Immerkær's noise estimate of an (H, W) or (H, W, C) image (H, W ≥ 3), image units."""
    a = np.asarray(image, dtype=np.float64)
    a = a[..., None] if a.ndim == 2 else a
    d = a[:-2] - 2.0 * a[1:-1] + a[2:]
    resp = np.abs(d[:, :-2] - 2.0 * d[:, 1:-1] + d[:, 2:])
    return float(np.sqrt(np.pi / 2.0) / 6.0 * np.mean(resp))


def _quantisation(targets) -> float:
    for levels in (255, 65535):
        if all(np.all(np.abs(t * levels - np.round(t * levels)) <= 1e-9 * levels)
               for t in targets):  # fmt: skip
            return 1.0 / levels
    return 0.0


@dataclass(frozen=True)
class BumpVerdict:
    """``verdict`` with its evidence: ``residual_rms``, ``sigma`` (the level compared with),
    ``noise`` (``s``: given or estimated), ``threshold`` (``KAPPA · sigma``)."""

    verdict: Verdict
    residual_rms: float
    sigma: float
    noise: float
    threshold: float

    def describe(self) -> str:
        """The verdict in words."""
        what = f"residual RMS {self.residual_rms:.3g} against noise level {self.sigma:.3g}"
        if self.verdict == "converged":
            return f"converged: the solve met its criteria and the {what} is explained"
        if self.verdict == "local_minimum":
            return (f"local minimum: the solve stopped, but the {what} is more than the noise "
                    f"explains (limit {KAPPA:g} x); the table is probably wrong")
        return f"not converged: the solve hit its step limit ({what})"


def bump_verdict(solver_ok: bool, image_loss: float, targets, noise_sigma: float | None = None
                 ) -> BumpVerdict:
    """The verdict of a fit whose image loss ``0.5 Σ (image − target)²`` is ``image_loss``.

    ``targets``: the (H, W, 3) target images; ``noise_sigma``: the noise standard deviation
    per value when known (``None``: estimated, see the module docstring).
    """
    ts = [np.asarray(t, dtype=np.float64) for t in targets]
    n = sum(t.size for t in ts)
    rms = float(np.sqrt(2.0 * image_loss / n)) if np.isfinite(image_loss) else float("nan")
    s = float(np.mean([immerkaer_sigma(t) for t in ts])) if noise_sigma is None else noise_sigma
    floor = float(np.sqrt(np.finfo(np.float64).eps)) * max(1.0, max(np.max(np.abs(t)) for t in ts))
    sigma = float(np.sqrt(s**2 + (0.5 * _quantisation(ts)) ** 2 + floor**2))
    if not solver_ok:
        v: Verdict = "not_converged"
    elif np.isfinite(rms) and rms <= KAPPA * sigma:
        v = "converged"
    else:
        v = "local_minimum"
    return BumpVerdict(v, rms, sigma, s, KAPPA * sigma)
