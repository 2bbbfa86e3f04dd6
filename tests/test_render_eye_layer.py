"""The eye's layer (VISIBLE) depends on no light: what the render and the fits build on it.

1. The render solves that layer's vertex positions a second time with the lights' derivative
   stopped (``rendering.image._eye_xy``), so a differentiated render forms no tangent of its
   coverage. That is right only because no vertex of a real (non-padding) VISIBLE edge lies
   on a shadow plane: checked here on every data scene, then the mechanism itself (the
   linear map in the lights is empty, the camera's derivative is kept). That the image's
   light derivative is still the reference path's finite difference is
   ``tests/test_render.py``'s gradient tests.
2. A fit whose unknowns reach no input of that layer renders it once per solve
   (``Renderer.split_over_eye``, ``fitting.refresh._reaches_eye``): the image so made equals
   the whole render to rounding, and only light and bump-table selections take that path.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxshade import (
    Renderer,
    select_ambient,
    select_bump_table,
    select_light_direction,
    select_light_intensity,
    select_light_position,
)
from jaxshade.fitting.parameterisations import Identity
from jaxshade.fitting.refresh import _reaches_eye
from jaxshade.fitting.select import Selection
from jaxshade.rendering.image import _eye_xy, image_xy
from jaxshade.scene.document import load_scene
from jaxshade.topology.types import SHADOW

jax.config.update("jax_enable_x64", True)

SCENES = ("bump-plane", "bump-sphere", "cube-on-floor", "cyclic", "demo", "four-lights", "holes",
          "interpenetrating", "three-lights", "two-lights",
          pytest.param("site", marks=pytest.mark.long))  # fmt: skip


@pytest.mark.parametrize("name", SCENES)
def test_no_visible_edge_ends_on_a_shadow_plane(data_dir, name):
    r = Renderer(load_scene(data_dir / f"{name}.json").with_size(32))
    planes, vis = r._arrays.planes, r._arrays.visible
    on_shadow = np.any(np.asarray(planes.kind)[np.asarray(planes.vertex_planes)] == SHADOW,
                       axis=1)  # fmt: skip
    real = np.asarray(vis.edge_frag) >= 0  # padding edges name no fragment
    ends = np.asarray(vis.edges)[real]
    assert ends.size > 0
    assert not on_shadow[ends].any()
    if r._arrays.lit is not None:  # the check can fail: light layers do end on shadow planes
        lit = np.asarray(r._arrays.lit.edges)[np.asarray(r._arrays.lit.edge_frag) >= 0]
        assert on_shadow[lit].any()


def _renderer(data_dir):
    return Renderer(load_scene(data_dir / "two-lights.json").with_size(32))


def test_eye_layer_has_no_tangent_in_the_lights(data_dir):
    r = _renderer(data_dir)
    p0 = r.params0

    def eye(lights):
        return _eye_xy(r._spec, r._arrays, eqx.tree_at(lambda p: p.lights, p0, lights))

    def every(lights):
        return image_xy(r._spec, r._arrays, eqx.tree_at(lambda p: p.lights, p0, lights))

    np.testing.assert_array_equal(eye(p0.lights), every(p0.lights))  # the same values
    _, lin_eye = jax.linearize(eye, p0.lights)
    _, lin_all = jax.linearize(every, p0.lights)
    # the linear map of the eye's positions is a constant zero: no equation reads the tangent
    tangent_eqns = jax.make_jaxpr(lin_eye)(p0.lights).jaxpr.eqns
    assert all(e.primitive.name == "broadcast_in_dim" for e in tangent_eqns), tangent_eqns
    assert len(jax.make_jaxpr(lin_all)(p0.lights).jaxpr.eqns) > 10  # the plain solve has one


def test_eye_layer_keeps_the_cameras_derivative(data_dir):
    r = _renderer(data_dir)
    p0 = r.params0

    def at(f, eye):
        return f(r._spec, r._arrays, eqx.tree_at(lambda p: p.camera.eye, p0, eye))

    t = jnp.array([0.3, -0.2, 0.1])
    _, d_eye = jax.jvp(lambda e: at(_eye_xy, e), (p0.camera.eye,), (t,))
    _, d_all = jax.jvp(lambda e: at(image_xy, e), (p0.camera.eye,), (t,))
    assert np.abs(np.asarray(d_eye)).max() > 0
    np.testing.assert_array_equal(np.asarray(d_eye), np.asarray(d_all))


@pytest.mark.parametrize("name", ["two-lights", "bump-sphere", "holes"])
def test_image_over_the_eye_layer_is_the_whole_render(data_dir, name):
    r = Renderer(load_scene(data_dir / f"{name}.json").with_size(32))
    _, dyn, eye_fn, apply_over, _ = r.split_over_eye()
    _, dyn_full, apply_full, _ = r.split_flagged()
    p0 = r.params0
    eye, overflow = eye_fn(dyn, p0)
    assert not bool(overflow)
    whole = np.asarray(apply_full(dyn_full, p0))
    # the same arithmetic in another program: XLA may fuse it otherwise (rounding, float64)
    tight = {"rtol": 1e-14, "atol": 1e-15}
    np.testing.assert_allclose(np.asarray(apply_over(dyn, eye, p0)), whole, **tight)
    # at other light values, the eye's layer made at p0 still gives the whole render there
    lt = p0.lights[0]
    leaf = "position" if hasattr(lt, "position") else "direction"
    moved = eqx.tree_at(lambda p: getattr(p.lights[0], leaf), p0,
                        getattr(lt, leaf) * (1 + 1e-3))  # fmt: skip
    np.testing.assert_allclose(np.asarray(apply_over(dyn, eye, moved)),
                               np.asarray(apply_full(dyn_full, moved)), **tight)  # fmt: skip
    assert not np.array_equal(np.asarray(apply_full(dyn_full, moved)), whole)


def test_only_light_and_bump_selections_skip_the_eye_layer(data_dir):
    r = Renderer(load_scene(data_dir / "bump-sphere.json").with_size(16))
    p0 = r.params0
    point = next(k for k, lt in enumerate(p0.lights) if hasattr(lt, "position"))
    for sel in (select_light_position(point), select_light_intensity(point),
                select_bump_table(0)):  # fmt: skip
        assert not _reaches_eye(sel, p0, Renderer.eye_inputs), sel
    assert _reaches_eye(select_ambient(), p0, Renderer.eye_inputs)
    for fn in (lambda p: p.camera.eye, lambda p: p.background,
               lambda p: (p.lights[point].position, p.camera.fov_y_deg),
               lambda p: p.lights[point].position * 2.0):  # arithmetic: cannot tell
        assert _reaches_eye(Selection("by hand", fn, Identity()), p0, Renderer.eye_inputs)


def test_directional_light_selection_skips_the_eye_layer(data_dir):
    r = Renderer(load_scene(data_dir / "two-lights.json").with_size(16))
    k = next(k for k, lt in enumerate(r.params0.lights) if hasattr(lt, "direction"))
    assert not _reaches_eye(select_light_direction(k), r.params0, Renderer.eye_inputs)
