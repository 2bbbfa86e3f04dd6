"""The JAX renderer on the clipper's hard cases: values agree with the reference, gradients are
finite, in float64 and float32.

Each case is a small scene (24² image) that stresses one numerical weakness of the pipeline:
grazing light, a light in a polygon's plane (its plane equations degenerate), a sliver, far
offsets, a light almost touching an occluder (shadow edges reaching to the horizon),
interpenetration, cyclic overlap, a concave occluder with a hole.

Tolerances: values ≤ 1e-9 per pixel (float64, both paths exact); gradients finite (no NaN or
inf) for the light and the eye in both precisions — the double-``where`` guards are what is
under test; float32 images finite and within 1e-3 of float64 (coordinates in float32 carry
~1e-7 relative error, amplified at most by the edge count crossing a pixel), except for the
1e6 offset, which float32 cannot represent (its spacing there is 0.06 scene units).
"""

from __future__ import annotations

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from builders import box, make_scene, poly, quad
from helpers import assert_allclose_with_report

from jaxshade import Renderer
from jaxshade.reference import render_reference
from jaxshade.topology import compute_topology

FLOOR = quad((-4, -4, 0), (8, 0, 0), (0, 8, 0))
SIZE = 24


def _grazing():
    a = 1e-3
    blk = quad((-1, -0.5, 0.0), (0, 1, 0), (0, 0, 0.5))
    return make_scene([[FLOOR], [blk]], [("dir", (np.cos(a), 0.0, -np.sin(a)), 1.0)])


def _light_in_plane():
    wall = quad((0, -1, 0), (0, 2, 0), (0, 0, 2))
    return make_scene([[FLOOR], [wall]], [("point", (0.0, 3.0, 1.0), 4.0)])


def _sliver():
    s = poly([(-1, 0, 1), (1, 0, 1), (1, 2e-6, 1), (-1, 2e-6, 1)])
    return make_scene([[FLOOR], [s]], [("point", (0.3, 0.2, 3.0), 6.0)])


def _offset():
    off = np.array([1e6, -1e6, 0.0])
    fl = quad(off + (-4, -4, 0), (8, 0, 0), (0, 8, 0))
    blk = [dataclasses.replace(p, vertices=p.vertices + off) for p in box((-1, -1, 0), (1, 1, 1))]
    return make_scene(
        [[fl], blk], [("point", tuple(off + (1.0, 0.5, 4.0)), 9.0)],
        eye=tuple(off + (0.0, -8.0, 5.0)), target=tuple(off),
    )  # fmt: skip


def _light_close_to_occluder():
    blk = quad((-0.5, -0.5, 1.0), (1, 0, 0), (0, 1, 0))
    return make_scene([[FLOOR], [blk]], [("point", (0.1, 0.05, 1.0 + 1e-4), 2.0)])


def _interpenetrating():
    a = quad((-1.5, -0.2, 0.2), (3, 0, 1.2), (0, 0.4, 0))
    b = quad((-1.5, -1.0, 1.4), (3, 0, -1.2), (0, 0.4, 0))
    return make_scene([[FLOOR], [a], [b]], [("point", (0.5, -0.5, 4.0), 9.0)])


def _cyclic():
    p1 = quad((-1.5, -0.9, 1.0), (3.0, 0, 0.3), (0, 0.5, 0))
    p2 = quad((0.9, -1.5, 1.3), (0, 3.0, -0.3), (-0.5, 0, 0))
    p3 = quad((1.0, 1.0, 1.15), (-2.5, -1.0, 0.0), (0.2, -0.5, 0.0))
    return make_scene([[FLOOR], [p1], [p2], [p3]], [("dir", (0.1, 0.05, -1.0), 1.0)])


def _holes():
    outer = [(-1.5, -1, 1), (1.5, -1, 1), (1.5, 1, 1), (0, 0.2, 1), (-1.5, 1, 1)]
    hole = [(-0.5, -0.6, 1), (-0.5, -0.2, 1), (0.5, -0.2, 1), (0.5, -0.6, 1)]
    return make_scene([[FLOOR], [poly(outer, [hole])]], [("point", (0.2, 0.3, 4.0), 9.0)])


CASES = {
    "grazing": _grazing,
    "light-in-plane": _light_in_plane,
    "sliver": _sliver,
    "offset-1e6": _offset,
    "light-close-to-occluder": _light_close_to_occluder,
    "interpenetrating": _interpenetrating,
    "cyclic": _cyclic,
    "concave-with-hole": _holes,
}


def _light_leaf(p):
    lt = p.lights[0]
    return lt.position if hasattr(lt, "position") else lt.direction


def _set_light(p, x):
    return eqx.tree_at(_light_leaf, p, x)


# the default suite keeps two cases (a sliver and the far-from-origin scene: the precision
# extremes); every case runs under ``-m long`` (each compiles its own programs, ~1-2 min)
DEFAULT_CASES = ("sliver", "offset-1e6")


@pytest.mark.parametrize("name", [
    n if n in DEFAULT_CASES else pytest.param(n, marks=pytest.mark.long) for n in CASES
])
def test_hard_case_values_and_finite_gradients(name):
    scene = CASES[name]().with_size(SIZE)
    topo = compute_topology(scene)
    ref = render_reference(scene, topo)
    results = {}
    for dtype in (jnp.float64, jnp.float32):
        r = Renderer(scene, topo, dtype=dtype)
        p0 = r.params0

        def loss(light, eye, r=r, p0=p0):
            p = eqx.tree_at(lambda p: p.camera.eye, _set_light(p0, light), eye)
            img = r(p)
            return jnp.sum(img**2), img

        (val, img), grads = jax.value_and_grad(loss, argnums=(0, 1), has_aux=True)(
            _light_leaf(p0), p0.camera.eye
        )
        img = np.asarray(img, dtype=np.float64)
        assert np.all(np.isfinite(img)), f"{name} {dtype.__name__}: non-finite image"
        for g in grads:
            assert np.all(np.isfinite(np.asarray(g))), f"{name} {dtype.__name__}: non-finite grad"
        results[dtype] = img
    assert_allclose_with_report(results[jnp.float64], ref, rtol=0, atol=1e-9, what=f"{name} f64")
    if name == "offset-1e6":
        return  # float32 spacing at 1e6 is 0.06 scene units: only finiteness is meaningful
    assert_allclose_with_report(
        results[jnp.float32], results[jnp.float64], rtol=0, atol=1e-3, what=f"{name} f32"
    )
