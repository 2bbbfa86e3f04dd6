"""The reference bump filter (a direct periodic sum in numpy) against scipy.ndimage.

``jaxshade.reference.bump.filter_table`` used to call ``scipy.ndimage.gaussian_filter``
(``mode="grid-wrap"``, ``truncate=12``), which the project does not declare. It is now written
out in numpy; where scipy is installed, this test proves the two agree to the last bit. The
JAX path (``jaxshade.rendering.bump.filter_table``, FFTs) is compared with the reference in
``tests/test_bump.py``.
"""

from __future__ import annotations

import numpy as np
import pytest

from jaxshade.reference import bump as ref


@pytest.mark.parametrize("width", (0.01, 0.3, 1.0, 2.7, 9.0, 20.0))
@pytest.mark.parametrize("shape", ((2, 2), (3, 5), (16, 12), (7, 33)))
def test_filter_is_scipy_gaussian_grid_wrap(shape, width):
    ndimage = pytest.importorskip("scipy.ndimage")
    table = np.random.default_rng(11).random(shape)
    want = ndimage.gaussian_filter(table, sigma=width, mode="grid-wrap", truncate=12.0)
    np.testing.assert_array_equal(ref.filter_table(table, width), want)


def test_filter_keeps_a_constant_and_the_mean_without_scipy():
    table = np.random.default_rng(12).random((5, 8))
    np.testing.assert_allclose(ref.filter_table(np.full((4, 6), 0.25), 1.3), 0.25, rtol=1e-15)
    np.testing.assert_allclose(ref.filter_table(table, 2.0).mean(), table.mean(), rtol=1e-14)
    np.testing.assert_array_equal(ref.filter_table(table, 0), table)
    # rolling the table rolls the result: the sum is circular (periodic table)
    shifted = ref.filter_table(np.roll(table, 3, axis=1), 0.7)
    np.testing.assert_allclose(shifted, np.roll(ref.filter_table(table, 0.7), 3, axis=1),
                               rtol=0, atol=1e-15)
