"""A solve whose trial step outgrows a fixed-size buffer re-buckets and goes on (issue 14).

The real case is the rasterizer's slot buckets (a far start lengthens shadow edges past the
slots counted at the start: "exact_coverage: the layer needs more slots than n_slots"); the
toy model here raises the same error from inside the compiled step whenever the light moves
more than ``room`` from where the model was built, and ``widened`` doubles the room. The
far-start fit of the real renderer is in ``tests/test_cli_fit_light_search.py`` (slow).
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest

from jaxshade.fitting import fit, select_light_position
from jaxshade.rendering.params import CameraParams, PointLightParams, RenderParams

N = 16


def _params(x: float) -> RenderParams:
    cam = CameraParams(jnp.array([0.0, -5, 5]), jnp.zeros(3), jnp.array([0.0, 0, 1]),
                       jnp.asarray(40.0))
    light = PointLightParams(jnp.array([x, 0.5, 1.5]), jnp.asarray(4.0))
    return RenderParams((light,), cam, jnp.asarray(0.05), jnp.asarray(0.0))


def _blob(params):
    lx, ly, _ = params.lights[0].position
    g = (jnp.arange(N) + 0.5) / N
    r2 = (g[None, :] - lx) ** 2 + (g[:, None] - ly) ** 2
    return jnp.broadcast_to(jnp.exp(-r2 / 0.18)[..., None], (N, N, 3)) + params.ambient


class Buffered:
    """A smooth blob whose centre follows the light; ``room``: how far the light may move
    from ``x0`` before the (pretend) buffer overflows inside the compiled step."""

    signature = "toy-buffered"

    def __init__(self, x0: float, room: float):
        self.x0, self.room, self.widenings = x0, room, 0

    def image(self, params):
        lx = params.lights[0].position[0]
        return eqx.error_if(_blob(params), jnp.abs(lx - self.x0) > self.room,
                            "toy: the layer needs more slots than n_slots")

    def refresh(self, params):
        return self

    def check(self, params):
        pass

    def widened(self, params):
        new = Buffered(float(params.lights[0].position[0]), 2 * self.room)
        new.widenings = self.widenings + 1
        return new


def test_a_long_move_re_buckets_and_converges():
    target = np.asarray(Buffered(0.0, 10.0).image(_params(0.5)))
    res = fit(Buffered(0.2, 0.05), _params(0.2), target, select=select_light_position(0))
    assert res.rebuckets >= 1 and res.model.widenings == res.rebuckets
    assert float(res.value[0]) == pytest.approx(0.5, abs=1e-9)
    assert res.verdict == "converged" and res.residual_rms < 1e-10


def test_without_widened_the_overflow_propagates():
    class Fixed(Buffered):
        widened = None

    target = np.asarray(Buffered(0.0, 10.0).image(_params(0.5)))
    with pytest.raises(RuntimeError, match="needs more slots"):
        fit(Fixed(0.2, 0.05), _params(0.2), target, select=select_light_position(0))


class Flagged(Buffered):
    """:class:`Buffered` with the overflow as a value (``split_flagged``), as the real
    renderer hands it to the fits: the compiled step returns the flag, nothing raises."""

    def split_flagged(self):
        def apply(dyn, params):
            return _blob(params)

        def overflow(dyn, params):
            x0, room = dyn
            return jnp.abs(params.lights[0].position[0] - x0) > room

        return "toy-flagged", (jnp.asarray(self.x0), jnp.asarray(self.room)), apply, overflow

    def widened(self, params):
        new = Flagged(float(params.lights[0].position[0]), 2 * self.room)
        new.widenings = self.widenings + 1
        return new


def test_a_flagged_overflow_re_buckets_without_recompiling():
    from jaxshade.fitting import CompiledSteps

    cache = CompiledSteps()
    target = np.asarray(Buffered(0.0, 10.0).image(_params(0.5)))
    res = fit(Flagged(0.2, 0.05), _params(0.2), target, select=select_light_position(0),
              cache=cache)
    assert res.rebuckets >= 1 and res.model.widenings == res.rebuckets
    assert float(res.value[0]) == pytest.approx(0.5, abs=1e-9)
    assert res.verdict == "converged" and res.residual_rms < 1e-10
    # the widened models have the same static key: their buffers are traced arguments
    assert len(cache.solves) == 1


def test_a_flagged_overflow_without_widened_is_an_error():
    class Fixed(Flagged):
        widened = None

    target = np.asarray(Buffered(0.0, 10.0).image(_params(0.5)))
    with pytest.raises(RuntimeError, match="needs more slots"):
        fit(Fixed(0.2, 0.05), _params(0.2), target, select=select_light_position(0))


def test_the_image_shape_comes_from_the_model_without_tracing(data_dir):
    """``fit`` asks a model's ``image_shape`` before tracing its image (seconds per process)."""
    from jaxshade import Renderer
    from jaxshade.fitting import CompiledSteps
    from jaxshade.scene.document import load_scene

    class Untraceable(Flagged):
        image_shape = (N, N, 3)

        def image(self, params):
            raise AssertionError("traced")

    assert CompiledSteps().image_shape(Untraceable(0.0, 1.0), _params(0.5)) == (N, N, 3)
    r = Renderer(load_scene(data_dir / "two-lights.json").with_size(12, 9))
    assert r.image_shape == (9, 12, 3)  # rows, cols
