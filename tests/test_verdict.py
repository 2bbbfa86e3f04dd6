"""The fit verdict: the noise estimator and the converged / local_minimum / not_converged rule.

Pure numpy: no renders. The fits that produce verdicts are in ``tests/test_search.py``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from jaxshade.fitting.verdict import (
    KAPPA,
    estimate_noise_sigma,
    fit_verdict,
    judge,
    noise_level,
    quantisation_step,
    residual_rms,
)


def _shaded(rows: int = 96, cols: int = 80) -> np.ndarray:
    """A noise-free image with what renders have: linear ramps, a vertical and a horizontal
    edge, and one corner where they cross."""
    r, c = np.mgrid[0:rows, 0:cols].astype(np.float64)
    img = 0.2 + 0.004 * r + 0.002 * c
    img = np.where(c > 30, img + 0.3, img)
    img = np.where(r > 50, img * 0.5, img)
    return np.stack([img, 0.9 * img, 0.8 * img], axis=-1)


def test_estimator_is_zero_on_sums_of_row_and_column_functions():
    r, c = np.mgrid[0:40, 0:50].astype(np.float64)
    img = np.sin(r / 3.0) + np.where(c > 17, 1.0, 0.0) + 0.01 * c**2
    assert estimate_noise_sigma(img) == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("sigma", [1e-3, 1e-2, 5e-2])
def test_estimator_recovers_gaussian_noise_on_a_shaded_image(sigma):
    rng = np.random.default_rng(1)
    clean = _shaded()
    noisy = clean + rng.normal(scale=sigma, size=clean.shape)
    # 3 channels x 94 x 78 responses: the median's relative spread is ~1.5 %
    assert estimate_noise_sigma(noisy) == pytest.approx(sigma, rel=0.06)


def test_estimator_ignores_an_oblique_edge():
    rng = np.random.default_rng(2)
    r, c = np.mgrid[0:128, 0:128].astype(np.float64)
    clean = np.where(r > 0.7 * c + 10, 0.8, 0.1)  # a diagonal shadow edge: the mask sees it
    noisy = clean + rng.normal(scale=0.01, size=clean.shape)
    mean_abs = np.mean(np.abs(  # Immerkær's original mean would be biased by the edge
        noisy[:-2, :-2] - 2 * noisy[:-2, 1:-1] + noisy[:-2, 2:] - 2 * noisy[1:-1, :-2]
        + 4 * noisy[1:-1, 1:-1] - 2 * noisy[1:-1, 2:] + noisy[2:, :-2] - 2 * noisy[2:, 1:-1]
        + noisy[2:, 2:])) * np.sqrt(np.pi / 2) / 6
    assert mean_abs > 0.0115  # the edge inflates the mean ...
    assert estimate_noise_sigma(noisy) == pytest.approx(0.01, rel=0.06)  # ... not the median


def test_estimator_rejects_bad_images():
    with pytest.raises(ValueError, match="at least 3 rows"):
        estimate_noise_sigma(np.zeros((2, 5, 3)))
    with pytest.raises(ValueError, match="non-finite"):
        estimate_noise_sigma(np.full((4, 4), np.nan))


def test_quantisation_step():
    rng = np.random.default_rng(3)
    assert quantisation_step(rng.integers(0, 256, (8, 8, 3)) / 255.0) == pytest.approx(1 / 255)
    assert quantisation_step(rng.integers(0, 65536, (8, 8, 3)) / 65535.0) == pytest.approx(
        1 / 65535)
    assert quantisation_step(rng.random((8, 8, 3))) == 0.0


def test_noise_free_target_gets_the_numerical_floor():
    t = _shaded()
    lvl = noise_level(t)
    assert lvl.source == "estimated" and lvl.quantisation == 0.0
    eps = np.finfo(np.float64).eps
    assert lvl.floor == pytest.approx(np.sqrt(eps) * max(1.0, t.max()))
    assert lvl.sigma < 1e-7
    # the exact answer (~1e-13) is converged; a wrong basin (~1e-2) is not
    assert judge(True, 1e-13, lvl).verdict == "converged"
    assert judge(True, 1e-2, lvl).verdict == "local_minimum"
    assert judge(False, 1e-13, lvl).verdict == "not_converged"


def test_eight_bit_target_allows_half_a_step():
    # a flat region rounded to 8 bits errs by the same amount at every pixel: up to q / 2
    t = np.round(np.full((16, 16, 3), 0.4 + 0.49 / 255) * 255) / 255
    lvl = noise_level(t)
    assert lvl.quantisation == pytest.approx(0.5 / 255)
    assert judge(True, 0.49 / 255, lvl).verdict == "converged"
    assert judge(True, 2.0 / 255, lvl).verdict == "local_minimum"


def test_given_sigma_and_the_kappa_rule():
    lvl = noise_level(_shaded(), 0.01)
    assert lvl.source == "given" and lvl.noise == 0.01
    assert judge(True, 0.0101, lvl).verdict == "converged"
    assert judge(True, KAPPA * 0.01 * 1.01, lvl).verdict == "local_minimum"
    with pytest.raises(ValueError, match="positive and finite"):
        noise_level(_shaded(), -1.0)


@dataclass
class _Outcome:  # the two members of a FitResult that fit_verdict reads
    succeeded: bool
    loss: float


def test_fit_verdict_counts_entries_and_masks():
    rng = np.random.default_rng(4)
    t = _shaded(40, 40) + rng.normal(scale=0.02, size=(40, 40, 3))
    n = t.size
    rms = 0.021
    v = fit_verdict(_Outcome(True, 0.5 * n * rms**2), t)
    assert v.residual_rms == pytest.approx(rms)
    assert v.verdict == "converged"
    mask = np.zeros((40, 40), bool)
    mask[:10] = True  # a quarter of the entries: the same loss is twice the RMS
    v = fit_verdict(_Outcome(True, 0.5 * n * rms**2), t, mask=mask)
    assert v.residual_rms == pytest.approx(2 * rms)
    assert v.verdict == "local_minimum"
    assert "local minimum" in v.describe()
    # weights 1/σ² make the residual dimensionless: the level scales with sqrt(mean w)
    v = fit_verdict(_Outcome(True, 0.5 * n * 1.0), t, weights=1 / 0.02**2)
    assert v.sigma == pytest.approx(noise_level(t).sigma / 0.02)
    assert v.verdict == "converged"
    assert "converged" in v.describe()


def test_residual_rms():
    assert residual_rms(0.5 * 4 * 9.0, 4) == pytest.approx(3.0)
    assert np.isnan(residual_rms(float("nan"), 4))
    with pytest.raises(ValueError, match="positive int"):
        residual_rms(1.0, 0)
