"""Differentiable lit areas (issue 16, deliverable 2) and their derivatives.

Expected values come from the numpy/shapely path: ``jaxshade areas`` (``areas_document`` on
``compute_shadows``) at perturbed lights, and the clipper run from scratch on numpy-moved
scenes (``Scene.with_motion``) for object motions — never from the JAX code under test.
"""

from __future__ import annotations

import contextlib
import io
import json

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from builders import box, make_scene, poly, quad

from jaxshade.cli import main
from jaxshade.rendering.lit_area import LitAreas, lit_area_gradients
from jaxshade.rendering.params import params_from_scene
from jaxshade.scene.document import save_scene
from jaxshade.topology import compute_shadows, lit_areas, polygon_areas
from jaxshade.topology.measure import areas_document

FLOOR = [quad((-3.0, -3.0, 0.0), (6.0, 0.0, 0.0), (0.0, 6.0, 0.0))]
SQ = [[-1.0, -1.0, 1.0], [1.0, -1.0, 1.0], [1.0, 1.0, 1.0], [-1.0, 1.0, 1.0]]
HOLE = [[-0.3, -0.4, 1.0], [-0.3, 0.4, 1.0], [0.5, 0.4, 1.0], [0.5, -0.4, 1.0]]


def scene_with(lights, size=16):
    """A floor, a box (object o1) and a holed two-sided plate (object o2) above the floor."""
    plate = [poly(np.array(SQ) + [1.2, 0.3, 0.6], [np.array(HOLE) + [1.2, 0.3, 0.6]],
                  two_sided=True)]  # fmt: skip
    return make_scene([FLOOR, box((-1.2, -0.8, 0.3), (-0.4, 0.0, 1.0)), plate], lights,
                      size=size)  # fmt: skip


POINT = [("point", (0.7, 0.9, 5.0), 20.0)]
DIRECTIONAL = [("dir", (0.3, 0.2, -1.0), 1.0)]
BOTH = [("point", (0.7, 0.9, 5.0), 20.0), ("dir", (-0.25, 0.35, -1.0), 1.0)]


def numpy_lit(scene):
    return np.array([r["lit"] for r in areas_document(scene, compute_shadows(scene))["polygons"]])


def test_jax_lit_areas_equal_the_numpy_ones_and_holes_subtract():
    scene = scene_with(BOTH)
    got = np.asarray(LitAreas(scene)(params_from_scene(scene)))
    ref = lit_areas(scene, compute_shadows(scene))
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12)
    # the plate is lit on its upper side in full by both lights: square minus hole
    plate = len(scene.flat_polygons()) - 1
    assert abs(polygon_areas(scene)[plate] - (4.0 - 0.64)) < 1e-12
    np.testing.assert_allclose(got[plate], [4.0 - 0.64] * 2, atol=1e-12)
    assert np.all(got[0] < polygon_areas(scene)[0] - 0.1)  # the floor is shadowed


SLOW = pytest.mark.long  # the default suite keeps one case of each (both light kinds, the box)


@pytest.mark.parametrize("lights", [pytest.param(POINT, marks=SLOW),
                                    pytest.param(DIRECTIONAL, marks=SLOW), BOTH],
                         ids=["point", "dir", "both"])  # fmt: skip
def test_d_lit_equals_central_differences_of_areas(lights):
    scene = scene_with(lights)
    lit, d_lit = lit_area_gradients(scene)
    np.testing.assert_allclose(lit, numpy_lit(scene), rtol=0, atol=1e-12)
    h = 1e-5
    fd = np.zeros_like(d_lit)
    for k, lt in enumerate(scene.lights):
        field = "position" if lt.type == "point" else "direction"
        for i in range(3):
            e = np.zeros(3)
            e[i] = h
            v = getattr(lt, field)
            up = numpy_lit(scene.with_light(k, **{field: v + e}))[:, k]
            down = numpy_lit(scene.with_light(k, **{field: v - e}))[:, k]
            fd[:, k, i] = (up - down) / (2 * h)
    scale = np.max(np.abs(fd))
    assert scale > 0.05  # the floor's lit area does depend on the lights
    assert np.max(np.abs(d_lit - fd)) <= 1e-6 * scale


def test_areas_gradient_on_the_command_line(tmp_path):
    scene = scene_with(BOTH)
    path = tmp_path / "s.json"
    save_scene(scene, path)
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(["areas", str(path), "--json", "--gradient"]) == 0
    doc = json.loads(out.getvalue())
    lit, d_lit = lit_area_gradients(scene)
    rows = doc["polygons"]
    assert len(rows) == len(scene.flat_polygons())
    for g, row in enumerate(rows):
        assert np.shape(row["d_lit"]) == (2, 3)
        np.testing.assert_allclose(row["d_lit"], d_lit[g], rtol=0, atol=1e-12)
        np.testing.assert_allclose(row["lit"], lit[g], rtol=0, atol=1e-12)
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(["areas", str(path), "--json"]) == 0
    assert "d_lit" not in json.loads(out.getvalue())["polygons"][0]


def _motion_params(params, i, t, w, log_s):
    return eqx.tree_at(lambda p: (p.motions[i].translation, p.motions[i].rotation,
                                  p.motions[i].log_scale), params,
                       (t, w, log_s))  # fmt: skip


@pytest.mark.parametrize("obj", [1, pytest.param(2, marks=SLOW)], ids=["box", "holed-plate"])
def test_area_derivatives_with_respect_to_motions_equal_the_reference(obj):
    """∂(lit areas)/∂(translation, rotation, log scale) of one object = central differences
    of the clipper run from scratch on the numpy-moved scene."""
    scene = scene_with(BOTH)
    areas = LitAreas(scene)
    p0 = params_from_scene(scene, motions=True)

    def f(x):  # x = (t, w, log s) (7,)
        return areas(_motion_params(p0, obj, x[:3], x[3:6], x[6]))

    jac = np.asarray(jax.jacfwd(f)(jnp.zeros(7)))  # (N, K, 7)
    h = 1e-5
    fd = np.zeros_like(jac)
    for j in range(7):
        x = np.zeros(7)
        x[j] = h
        up = scene.with_motion(obj, translation=x[:3], rotation=x[3:6], scale=np.exp(x[6]))
        down = scene.with_motion(obj, translation=-x[:3], rotation=-x[3:6],
                                 scale=np.exp(-x[6]))  # fmt: skip
        fd[..., j] = (lit_areas(up, compute_shadows(up))
                      - lit_areas(down, compute_shadows(down))) / (2 * h)  # fmt: skip
    scale = np.max(np.abs(fd))
    assert scale > 0.05
    assert np.max(np.abs(jac - fd)) <= 1e-6 * scale, np.max(np.abs(jac - fd)) / scale
