"""Object motions (issue 16, deliverable 1): plane provenance, moved planes, moved scenes.

The JAX geometry moves the topology's *planes* by each object's motion; the numpy side moves
the *scene* (``Scene.with_motion``) and the clipper recomputes everything from scratch. Where the
topology still holds (small motions) the two must agree to float64 rounding.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from builders import box, make_scene, poly, quad

from jaxshade.rendering.geometry import PlaneArrays, vertices
from jaxshade.rendering.motion import rotation_matrix
from jaxshade.rendering.params import params_from_scene
from jaxshade.rendering.renderer import Renderer, clip_at
from jaxshade.scene.rigid import object_centroid
from jaxshade.scene.rigid import rotation_matrix as rotation_matrix_np
from jaxshade.topology import compute_shadows, compute_topology
from jaxshade.topology.types import FIXED, SHADOW

FLOOR = [quad((-3.0, -3.0, 0.0), (6.0, 0.0, 0.0), (0.0, 6.0, 0.0))]
LIGHTS = [("point", (1.3, 0.7, 5.0), 20.0), ("dir", (0.3, 0.2, -1.0), 1.0)]


def box_scene(size=24):
    return make_scene([FLOOR, box((-0.5, -0.5, 0.5), (0.5, 0.5, 1.5))], LIGHTS, size=size)


def holed_scene(size=24):
    sq = [[-1.0, -1.0, 1.0], [1.0, -1.0, 1.0], [1.0, 1.0, 1.0], [-1.0, 1.0, 1.0]]
    hole = [[-0.3, -0.4, 1.0], [-0.3, 0.4, 1.0], [0.5, 0.4, 1.0], [0.5, -0.4, 1.0]]
    return make_scene([FLOOR, [poly(sq, [hole], two_sided=True)]], LIGHTS, size=size)


def with_motion(params, i, t=(0, 0, 0), w=(0, 0, 0), log_s=0.0):
    m = params.motions[i]
    return eqx.tree_at(lambda p: (p.motions[i].translation, p.motions[i].rotation,
                                  p.motions[i].log_scale), params,
                       (jnp.asarray(t, m.translation.dtype), jnp.asarray(w, m.rotation.dtype),
                        jnp.asarray(log_s, m.log_scale.dtype)))  # fmt: skip


def jax_vertices(scene, topo, params):
    lo, hi = scene.bounding_box()
    tab = PlaneArrays.from_topology(topo, 0.5 * (lo + hi))
    return np.asarray(vertices(tab, params))


def test_planes_carry_the_object_that_moves_them():
    scene = box_scene()
    topo = compute_shadows(scene)
    pl = topo.planes
    assert pl.obj is not None and pl.obj.shape == pl.kind.shape
    # every polygon's own plane is its object's; shadow planes come from the box's edges
    flat = scene.flat_polygons()
    for g, p in enumerate(topo.receiver_plane):
        assert pl.obj[p] == flat[g][0]
    assert np.all(pl.obj[pl.kind == SHADOW] == 1)
    assert set(np.unique(pl.obj[pl.kind == FIXED])) <= {0, 1}


@pytest.mark.parametrize("make", [box_scene, holed_scene])
@pytest.mark.parametrize("motion", [
    dict(t=(0.013, -0.021, 0.017)),
    dict(w=(0.021, 0.012, -0.033)),
    dict(t=(-0.01, 0.02, 0.005), w=(0.015, -0.02, 0.01), log_s=0.012),
])  # fmt: skip
def test_moved_planes_give_the_moved_scenes_vertices(make, motion):
    scene = make()
    topo = compute_shadows(scene)
    p = with_motion(params_from_scene(scene, motions=True), 1, **motion)
    moved = scene.with_motion("o1", translation=motion.get("t", (0, 0, 0)),
                              rotation=motion.get("w", (0, 0, 0)),
                              scale=float(np.exp(motion.get("log_s", 0.0))))  # fmt: skip
    fresh = compute_shadows(moved)  # the clipper, from scratch, on the numpy-moved polygons
    # the same fragments and rings (plane rows may split where rounding breaks coincidences)
    assert fresh.signature()[5:10] == topo.signature()[5:10]
    err = np.max(np.abs(jax_vertices(scene, topo, p) - fresh.vertex_xyz))
    assert err <= 1e-12 * scene.diagonal, err
    # and the moved vertices did move (the test is not vacuous)
    assert np.max(np.abs(fresh.vertex_xyz - topo.vertex_xyz)) > 1e-3


def test_identity_motions_change_nothing():
    scene = holed_scene()
    topo = compute_shadows(scene)
    err = np.max(np.abs(jax_vertices(scene, topo, params_from_scene(scene, motions=True))
                        - topo.vertex_xyz))  # fmt: skip
    assert err <= 1e-13 * scene.diagonal
    assert scene.with_motion("o1") is scene


def test_a_topology_of_a_moved_scene_is_written_in_unmoved_coordinates():
    """``compute_topology(moved, base=scene)``: the structure of the moved scene, the plane
    table of the unmoved one — equal to it, bit for bit, when nothing changed structurally
    (a translation by binary fractions keeps every coincidence of the axis-aligned box)."""
    scene = box_scene()
    p = with_motion(params_from_scene(scene, motions=True), 1, t=(0.125, -0.0625, 0.25))
    topo = clip_at(scene, p, camera=False)
    assert topo.signature() == compute_shadows(scene).signature()
    moved = compute_shadows(scene.with_motion(1, translation=(0.125, -0.0625, 0.25)))
    np.testing.assert_allclose(topo.vertex_xyz, moved.vertex_xyz, rtol=0, atol=1e-13)
    err = np.max(np.abs(jax_vertices(scene, topo, p) - moved.vertex_xyz))
    assert err <= 1e-12 * scene.diagonal


def test_rotation_matrix_matches_numpy_and_is_nan_free_at_zero():
    for w in ([0.3, -0.2, 0.5], [1e-6, 2e-6, -1e-6], [0.0, 0.0, 2.5]):
        np.testing.assert_allclose(np.asarray(rotation_matrix(jnp.asarray(w))),
                                   rotation_matrix_np(w), rtol=0, atol=1e-15)  # fmt: skip
    for dtype in (jnp.float32, jnp.float64):
        g = jax.jacfwd(lambda w: rotation_matrix(w))(jnp.zeros(3, dtype))
        assert np.all(np.isfinite(np.asarray(g)))
        # d(R x)/dw at 0 is −[x]×: for x = e_z, d(Rz)/dw_x = −e_y... check one entry
        assert abs(float(g[1, 2, 0]) + 1.0) < 1e-6  # ∂R_yz/∂w_x = −1


def test_centroid_counts_shared_vertices_once():
    obj = box_scene().objects[1]
    np.testing.assert_allclose(object_centroid(obj), [0.0, 0.0, 1.0], atol=1e-15)


@pytest.mark.long  # three renderer compiles (minutes on the loaded 2-core machine)
def test_render_with_motion_params_equals_render_of_the_moved_scene():
    """Planes *and* shading data (normals, offsets) move: the image of the base scene at motion
    parameters is the image of the numpy-moved scene (the same topology structure)."""
    scene = box_scene(size=20)
    t, w, log_s = (0.02, -0.03, 0.01), (0.02, 0.015, -0.025), 0.015
    p = with_motion(params_from_scene(scene, motions=True), 1, t=t, w=w, log_s=log_s)
    moved = scene.with_motion(1, translation=t, rotation=w, scale=float(np.exp(log_s)))
    img = Renderer(scene, params=p)(p)
    ref = Renderer(moved)(params_from_scene(moved))
    assert float(jnp.max(jnp.abs(img - ref))) <= 1e-10
    base = Renderer(scene)(params_from_scene(scene))
    assert float(jnp.max(jnp.abs(base - ref))) > 1e-3


def test_topology_of_the_moved_scene_keeps_its_structure():
    scene = holed_scene()
    moved = scene.with_motion("o1", translation=(0.05, 0.0, 0.0))
    a = compute_topology(moved, camera=False, base=scene)
    assert a.signature() == compute_shadows(scene).signature()
