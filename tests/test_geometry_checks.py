"""Checks of the geometry gradients (issue 16, deliverable 4).

* image derivatives with respect to object motions = central differences of the reference
  render (numpy), which recomputes the topology from scratch on the numpy-moved scene;
* a named kink: where an edge passes a vertex the area is continuous but its one-sided
  derivatives differ, and the JAX derivative of each side's topology is that side's;
* float32: gradients with respect to motions and lights are finite (no NaN).
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from builders import box, make_scene, poly, quad

from jaxshade.reference import render_reference
from jaxshade.rendering import Renderer
from jaxshade.rendering.lit_area import LitAreas
from jaxshade.rendering.params import params_from_scene
from jaxshade.topology import compute_shadows, lit_areas

FLOOR = [quad((-3.0, -3.0, 0.0), (6.0, 0.0, 0.0), (0.0, 6.0, 0.0))]


def _moved(params, i, x):
    """``params`` with object i's motion (t, w, log s) = x (7,)."""
    return eqx.tree_at(lambda p: (p.motions[i].translation, p.motions[i].rotation,
                                  p.motions[i].log_scale), params,
                       (x[:3], x[3:6], x[6]))  # fmt: skip


@pytest.mark.long  # one jacfwd compile of the whole renderer (minutes on a loaded machine)
def test_image_derivatives_wrt_motion_equal_central_differences_of_the_reference():
    scene = make_scene([FLOOR, box((-0.6, -0.5, 0.4), (0.4, 0.5, 1.2))],
                       [("point", (1.3, 0.7, 5.0), 20.0)], size=16, eye=(0.5, -6.0, 5.0))
    p0 = params_from_scene(scene, motions=True)
    r = Renderer(scene, params=p0)
    jac = np.asarray(jax.jacfwd(lambda x: r(_moved(p0, 1, x)))(jnp.zeros(7)))  # (H, W, 3, 7)
    h = 1e-6
    worst = 0.0
    for j in range(7):
        e = np.zeros(7)
        e[j] = h
        up = scene.with_motion(1, translation=e[:3], rotation=e[3:6], scale=np.exp(e[6]))
        dn = scene.with_motion(1, translation=-e[:3], rotation=-e[3:6], scale=np.exp(-e[6]))
        fd = (render_reference(up) - render_reference(dn)) / (2 * h)
        scale = np.max(np.abs(fd))
        assert scale > 1e-2, j  # every component moves some pixel
        worst = max(worst, float(np.max(np.abs(jac[..., j] - fd)) / scale))
    assert worst <= 1e-6, worst


# -- named kinks -----------------------------------------------------------------------------
# (name, scene builder, object, motion component, kink position, one-sided derivatives of the
# floor's lit area there: left, right), the derivatives worked out by hand below.
def _edge_scene():
    plate = [poly([[2.5, -0.5, 1.0], [3.5, -0.5, 1.0], [3.5, 0.5, 1.0], [2.5, 0.5, 1.0]],
                  two_sided=True)]  # fmt: skip
    return make_scene([FLOOR, plate], [("dir", (0.0, 0.0, -1.0), 1.0)], size=16)


KINKS = [
    # a 1 × 1 plate above the floor's edge x = 3, lit from straight above, translated by t
    # along x: its shadow is x ∈ [2.5 + t, 3.5 + t]. For t < −0.5 the shadow lies inside the
    # floor (a hole in its lit region: lit area 35, derivative 0); for t > −0.5 it hangs over
    # the floor's edge (a notch: lit area 35.5 + t, derivative +1). At t = −0.5 the shadow's
    # right edge reaches the floor's edge: the shadow's corners (3, ±0.5) pass onto it.
    ("plate-shadow-edge-meets-floor-edge", _edge_scene, 1, 0, -0.5, 0.0, 1.0),
]


@pytest.mark.parametrize("name, build, obj, comp, at, left, right", KINKS,
                         ids=[k[0] for k in KINKS])  # fmt: skip
def test_named_kink_has_different_one_sided_derivatives(name, build, obj, comp, at, left,
                                                         right):  # fmt: skip
    scene = build()
    d = 1e-3  # each side's topology, a little away from the kink

    def x_at(v):
        x = np.zeros(7)
        x[comp] = v
        return x

    def numpy_floor(v):
        x = x_at(v)
        moved = scene.with_motion(obj, translation=x[:3], rotation=x[3:6], scale=np.exp(x[6]))
        return lit_areas(moved, compute_shadows(moved))[0, 0]

    got = []
    for v, want in ((at - d, left), (at + d, right)):
        p = _moved(params_from_scene(scene, motions=True), obj, jnp.asarray(x_at(v)))
        areas = LitAreas(scene, params=p)  # the topology on this side
        g = jax.grad(lambda x: areas(_moved(p, obj, x))[0, 0])(jnp.asarray(x_at(v)))[comp]
        fd = (numpy_floor(v + 1e-6) - numpy_floor(v - 1e-6)) / 2e-6
        assert abs(float(g) - fd) <= 1e-6, (name, v, float(g), fd)
        assert abs(float(g) - want) <= 1e-9, (name, v, float(g), want)
        got.append(float(g))
    assert abs(got[0] - got[1]) > 0.5  # the derivative jumps: a kink, not a smooth point
    # the area itself is continuous across it
    assert abs(numpy_floor(at - 1e-7) - numpy_floor(at + 1e-7)) < 1e-6


def test_float32_gradients_are_finite():
    """Lit areas in float32: gradients with respect to an object's motion (at the identity,
    where the rotation's series branch is taken) and to both lights are finite."""
    plate = [poly([[-1.0, -1.0, 1.0], [1.0, -1.0, 1.0], [1.0, 1.0, 1.0], [-1.0, 1.0, 1.0]],
                  [[[-0.3, -0.4, 1.0], [-0.3, 0.4, 1.0], [0.5, 0.4, 1.0], [0.5, -0.4, 1.0]]],
                  two_sided=True)]  # fmt: skip
    scene = make_scene([FLOOR, plate], [("point", (0.7, 0.9, 5.0), 20.0),
                                        ("dir", (0.3, 0.2, -1.0), 1.0)], size=16)
    p = params_from_scene(scene, jnp.float32, motions=True)
    areas = LitAreas(scene, params=p, dtype=jnp.float32)
    a = areas(p)
    assert a.dtype == jnp.float32
    np.testing.assert_allclose(np.asarray(a), lit_areas(scene, compute_shadows(scene)),
                               rtol=1e-5, atol=1e-5)  # fmt: skip
    g = jax.grad(lambda q: jnp.sum(areas(q)[0]))(p)
    leaves = [g.motions[1].translation, g.motions[1].rotation, g.motions[1].log_scale,
              g.lights[0].position, g.lights[1].direction]
    for leaf in leaves:
        assert leaf.dtype == jnp.float32 and np.all(np.isfinite(np.asarray(leaf)))
    assert float(jnp.max(jnp.abs(g.motions[1].translation))) > 0.1
