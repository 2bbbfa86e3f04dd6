"""An honest verdict on a fit: did it converge, or stop in a local minimum?

A solver that stops on its tolerances has found *a* stationary point; on a periodic scene that
can be the image of the light shifted by one period (issue 14). The verdict compares the
residual with what the target's noise explains:

==================  ========================================================================
``converged``       the solver's criteria hold (its tolerances were met and the topology
                    settled) **and** ``residual_rms <= KAPPA * sigma``.
``local_minimum``   the solver's criteria hold but the residual is larger than the noise
                    explains: a stationary point that does not reproduce the target.
``not_converged``   the solver's criteria do not hold (step limit, non-finite estimate,
                    topology not settled), whatever the residual.
==================  ========================================================================

``residual_rms = sqrt(2 * loss / n) = sqrt(mean(r**2))`` over the ``n`` fitted entries (pixels
times channels) of the residual ``r`` the fit minimised.

The noise level ``sigma`` (one value, per channel value, in image units) is

    sigma = sqrt(s**2 + (q / 2)**2 + floor**2)

* ``s``: the noise standard deviation, given (``--noise-sigma``) or *estimated from the target*
  with :func:`estimate_noise_sigma` (below);
* ``q / 2``: half the quantisation step when the target holds only multiples of 1/255 or
  1/65535 (an 8- or 16-bit PNG): rounding errs by at most ``q / 2`` per value, and over a flat
  region the error is the same at every pixel, so ``q / 2`` (not ``q / sqrt(12)``) is what a
  correct fit's RMS residual can reach;
* ``floor = sqrt(eps) * max(1, max |target|)``, ``eps`` the fit's float type's machine
  epsilon (1.5e-8 in float64): the precision below which a residual is "zero".

Noise-free synthetic targets (``s ≈ 0``): the estimator returns ~0 (exactly 0 where the image
is piecewise linear along rows and columns), so ``sigma`` is the ``floor``: the exact answer
(residual ~1e-13 in float64) is ``converged``; a wrong basin (~1e-2) is ``local_minimum``,
by five orders of magnitude. ``KAPPA = 1.5``: the χ² spread of an RMS over thousands of
values is ~1 %, so 1.5 leaves room for the estimator's own error and the estimate's bias,
while a misfit comparable to the noise (RMS ≥ 1.1 ``s``) is still caught.

Estimator (:func:`estimate_noise_sigma`): J. Immerkær, "Fast noise variance estimation",
*Computer Vision and Image Understanding* 64(2), 300–302, 1996. The 3×3 mask
``M = [[1, -2, 1], [-2, 4, -2], [1, -2, 1]]`` is the product of second differences along rows
and columns, so it annihilates every image of the form ``f(row) + g(col)`` (constants, linear
ramps, and horizontal or vertical edges) and responds to i.i.d. noise of standard deviation
``s`` with standard deviation ``6 s`` (``sum(M**2) = 36``). Immerkær averages ``|I * M|``;
here the *median* is taken instead (``s = median |I * M| / (6 * 0.6745)``; 0.6745 is the
median of ``|N(0, 1)|``), so the responses at oblique shadow edges and corners — a minority of
pixels — do not dominate it; then the pixels whose response exceeds 4 × 6 s (edges: a Gaussian
pixel does so with probability 6e-5) and their 8 neighbours are left out and the median is
taken again, "away from edges", which removes most of the edges' remaining bias. Channels
are pooled.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np

if TYPE_CHECKING:  # annotations only: strings, never evaluated (__future__)
    from jaxtyping import ArrayLike, Float

Verdict = Literal["converged", "local_minimum", "not_converged"]

KAPPA = 1.5  # converged when residual_rms <= KAPPA * sigma
_MAD_TO_STD = 0.6744897501960817  # median of |N(0, 1)|
_QUANTISATIONS = (255, 65535)  # 8- and 16-bit PNG targets


def estimate_noise_sigma(image: ArrayLike) -> float:
    """The pixel noise standard deviation of ``image``, per channel value (image units).

    ``image``: shape ``(rows, cols)`` or ``(rows, cols, channels)``, at least 3 × 3, finite.
    Immerkær's mask with a median (see the module docstring): robust to smooth shading,
    horizontal and vertical edges exactly, and to oblique edges covering under half the
    pixels. Returns 0.0 for an image that is piecewise ``f(row) + g(col)`` (noise-free).
    """
    a = np.asarray(image, dtype=np.float64)
    if a.ndim == 2:
        a = a[..., None]
    if a.ndim != 3 or a.shape[0] < 3 or a.shape[1] < 3:
        raise ValueError(
            f"estimate_noise_sigma: image must have shape (rows, cols[, channels]) with at "
            f"least 3 rows and columns, got {np.shape(image)}"
        )
    if not np.all(np.isfinite(a)):
        raise ValueError("estimate_noise_sigma: image has non-finite values")
    d_rows = a[:-2] - 2.0 * a[1:-1] + a[2:]
    response = np.abs(d_rows[:, :-2] - 2.0 * d_rows[:, 1:-1] + d_rows[:, 2:])
    first = np.median(response) / (6.0 * _MAD_TO_STD)
    # away from edges: drop the pixels whose response is beyond 4 σ (no noise pixel of a
    # Gaussian image, 6e-5 of them) and their 8 neighbours, then take the median again
    strong = np.any(response > 4.0 * 6.0 * first, axis=-1)
    near = strong.copy()
    for dr in (-1, 0, 1):
        for dc in (-1, 0, 1):
            near |= np.roll(np.roll(strong, dr, axis=0), dc, axis=1)
    kept = response[~near]
    if kept.size == 0:
        return float(first)
    return float(np.median(kept) / (6.0 * _MAD_TO_STD))


def quantisation_step(image: ArrayLike) -> float:
    """``1/255`` or ``1/65535`` when every value of ``image`` is a multiple of it (to 1e-9
    of a step: an 8- or 16-bit PNG read back), else ``0.0``."""
    a = np.asarray(image, dtype=np.float64)
    for levels in _QUANTISATIONS:
        x = a * levels
        if np.all(np.abs(x - np.round(x)) <= 1e-9 * max(1.0, float(np.max(np.abs(x))))):
            return 1.0 / levels
    return 0.0


@dataclass(frozen=True)
class NoiseLevel:
    """What a fit's residual is compared with (see the module docstring).

    ``sigma``: the combined level; ``noise``: the standard deviation used (given or
    estimated), ``source``: ``"given"`` or ``"estimated"``; ``quantisation``: ``q / 2``
    (0 for a float target); ``floor``: the numerical floor.
    """

    sigma: float
    noise: float
    source: Literal["given", "estimated"]
    quantisation: float
    floor: float


def noise_level(
    target: ArrayLike, noise_sigma: float | None = None, *, dtype=np.float64
) -> NoiseLevel:
    """The :class:`NoiseLevel` of ``target`` (shape ``(rows, cols, 3)``): ``noise_sigma``
    when given (a positive finite number), else :func:`estimate_noise_sigma` of the target;
    ``dtype`` is the fit's float type (it sets the numerical floor)."""
    t = np.asarray(target, dtype=np.float64)
    if noise_sigma is None:
        noise, source = estimate_noise_sigma(t), "estimated"
    else:
        noise, source = float(noise_sigma), "given"
        if not (np.isfinite(noise) and noise > 0):
            raise ValueError(f"noise_level: noise_sigma must be positive and finite, got "
                             f"{noise_sigma!r}")
    q_half = 0.5 * quantisation_step(t)
    floor = float(np.sqrt(np.finfo(dtype).eps)) * max(1.0, float(np.max(np.abs(t))))
    sigma = float(np.sqrt(noise**2 + q_half**2 + floor**2))
    return NoiseLevel(sigma, noise, source, q_half, floor)


@dataclass(frozen=True)
class FitVerdict:
    """A fit's :data:`Verdict` with its evidence.

    ``residual_rms``: ``sqrt(mean(r**2))`` of the fitted residual; ``sigma``: the
    :class:`NoiseLevel`'s combined level it was compared with; ``threshold``:
    ``KAPPA * sigma``; ``solver_ok``: the solver's criteria held; ``noise``: the level.
    """

    verdict: Verdict
    residual_rms: float
    sigma: float
    threshold: float
    solver_ok: bool
    noise: NoiseLevel

    def describe(self) -> str:
        """The verdict in words (for the command line's human output)."""
        ratio = self.residual_rms / self.sigma if self.sigma > 0 else float("inf")
        what = f"residual RMS {self.residual_rms:.3g} = {ratio:.3g} × noise {self.sigma:.3g}"
        if self.verdict == "converged":
            return f"converged: the solver met its tolerances and the {what} is explained"
        if self.verdict == "local_minimum":
            return (f"local minimum: the solver stopped, but the {what} is more than the "
                    f"noise explains (limit {KAPPA:g} ×); the answer is probably wrong")
        return f"not converged: the solver's criteria did not hold ({what})"


def residual_rms(loss: float, n: int) -> float:
    """``sqrt(2 * loss / n)``: the RMS of a residual whose ``0.5 * sum(r**2)`` is ``loss``."""
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
        raise ValueError(f"residual_rms: n must be a positive int, got {n!r}")
    loss = float(loss)
    return float(np.sqrt(2.0 * loss / n)) if np.isfinite(loss) else float("nan")


def judge(solver_ok: bool, rms: float, noise: NoiseLevel, *, kappa: float = KAPPA) -> FitVerdict:
    """The verdict for a fit that ended with RMS residual ``rms`` (see the module docstring)."""
    threshold = kappa * noise.sigma
    if not solver_ok:
        v: Verdict = "not_converged"
    elif np.isfinite(rms) and rms <= threshold:
        v = "converged"
    else:
        v = "local_minimum"
    return FitVerdict(v, float(rms), noise.sigma, threshold, bool(solver_ok), noise)


def fit_verdict(
    result,
    target: Float[ArrayLike, "rows cols 3"],
    *,
    noise_sigma: float | None = None,
    mask: ArrayLike | None = None,
    weights: ArrayLike | None = None,
    dtype=np.float64,
) -> FitVerdict:
    """The verdict of a :class:`~jaxshade.fitting.refresh.FitResult` against its ``target``.

    ``mask`` and ``weights`` as given to :func:`jaxshade.fit` (they set ``n`` and, for
    weights, the noise scale: ``sigma * sqrt(mean(weights))`` over the fitted entries).
    ``result.succeeded`` is the solver's criteria.
    """
    t = np.asarray(target, dtype=np.float64)
    keep = np.ones(t.shape, bool)
    if mask is not None:
        m = np.asarray(mask, dtype=bool)
        keep = np.broadcast_to(m[..., None] if m.shape == t.shape[:2] else m, t.shape)
    n = int(keep.sum())
    noise = noise_level(t, noise_sigma, dtype=dtype)
    if weights is not None:
        w = np.broadcast_to(np.asarray(weights, dtype=np.float64), t.shape)[keep]
        scale = float(np.sqrt(np.mean(w)))
        noise = NoiseLevel(noise.sigma * scale, noise.noise * scale, noise.source,
                           noise.quantisation * scale, noise.floor * scale)
    return judge(bool(result.succeeded), residual_rms(result.loss, n), noise)


def images_verdict(
    solver_ok: bool,
    loss: float,
    targets,
    *,
    noise_sigma: float | None = None,
    dtype=np.float64,
) -> FitVerdict:
    """The verdict of a fit to several target images at once (``fit-bump``'s photometric
    stereo): ``loss = 0.5 * sum((image - target)**2)`` over every entry of every target.

    Each target's :func:`noise_level` is computed on its own (an estimate never mixes two
    images); the levels are pooled as root mean squares, the quantisation step and the floor
    as their largest, then :func:`judge` applies the one rule of this module.
    """
    ts = [np.asarray(t, dtype=np.float64) for t in targets]
    if not ts:
        raise ValueError("images_verdict: no target images")
    levels = [noise_level(t, noise_sigma, dtype=dtype) for t in ts]

    def rms(values):
        return float(np.sqrt(np.mean(np.square(values))))

    pooled = NoiseLevel(rms([lv.sigma for lv in levels]), rms([lv.noise for lv in levels]),
                        levels[0].source, max(lv.quantisation for lv in levels),
                        max(lv.floor for lv in levels))  # fmt: skip
    return judge(bool(solver_ok), residual_rms(loss, sum(t.size for t in ts)), pooled)


__all__ = [
    "KAPPA",
    "FitVerdict",
    "NoiseLevel",
    "Verdict",
    "estimate_noise_sigma",
    "fit_verdict",
    "images_verdict",
    "judge",
    "noise_level",
    "quantisation_step",
    "residual_rms",
]
