"""Smooth normals on polygons with more than three vertices, in the JAX path.

The JAX renderer interpolates vertex normals with mean value coordinates
(``jaxshade.rendering.shading.mean_value_weights``); the reference has its own implementation
(``jaxshade.reference.shading.mean_value_weights``, numpy, no shared code). Tolerances:

* weights, float64: 1e-12 absolute — the same formula evaluated in another order; away from
  the boundary the weights are O(1) and the difference is rounding;
* images, float64: 1e-9 absolute, as for every JAX-vs-reference comparison (test_render.py);
* gradients: 1e-5 of the largest component against central differences of the reference
  (the FD truncation error at the steps used, as in test_render.py).
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import assert_allclose_with_report, central_fd

from jaxshade import Renderer
from jaxshade.reference import render_reference
from jaxshade.reference.shading import mean_value_weights as ref_weights
from jaxshade.rendering.shading import mean_value_weights
from jaxshade.scene.document import scene_from_dict
from jaxshade.topology import compute_topology


def star(n: int, concave: bool, rng) -> np.ndarray:
    """A simple polygon (counter-clockwise): n vertices at increasing angles."""
    ang = np.sort(rng.uniform(0, 2 * np.pi, n)) if n > 4 else np.arange(n) * 2 * np.pi / n
    rad = np.where(np.arange(n) % 2 == 1, 0.45, 1.0) if concave else rng.uniform(0.8, 1.2, n)
    return np.stack([rad * np.cos(ang), rad * np.sin(ang)], axis=1)


def weights(ring, x, dtype=jnp.float64):
    """JAX weights of points x (m, 2) for one ring, broadcast as the renderer does."""
    x = jnp.asarray(x, dtype)
    return mean_value_weights(jnp.broadcast_to(jnp.asarray(ring, dtype), x.shape[:1] +
                                               np.shape(ring)), x)


def padded(ring: np.ndarray, k: int) -> np.ndarray:
    return ring[np.minimum(np.arange(k), len(ring) - 1)]


@pytest.mark.parametrize("n,concave", [(4, False), (5, False), (6, True), (9, True)])
def test_weights_match_reference_and_reproduce_linear_functions(n, concave):
    rng = np.random.default_rng(n)
    ring = star(n, concave, rng)
    inside = rng.uniform(-0.3, 0.3, (40, 2))
    outside = rng.uniform(-3, 3, (40, 2))
    t = rng.uniform(0.1, 0.9, n)[:, None]
    # points on edges are rounded off them, hence the relative on-edge test of both paths
    on_edges = (1 - t) * ring + t * np.roll(ring, -1, axis=0)
    x = np.concatenate([inside, outside, on_edges, ring])
    want = ref_weights(ring, x)
    for k in (n, n + 3):  # the renderer pads short rings by repeating the last vertex
        got = np.asarray(weights(padded(ring, k), x))
        merged = got[:, :n].copy()
        merged[:, n - 1] += got[:, n:].sum(axis=1)
        assert_allclose_with_report(merged, want, rtol=0.0, atol=1e-12,
                                    what=f"n={n}, K={k}: JAX vs reference weights")
    # an independent property: weights sum to 1 and reproduce x (linear precision), inside,
    # on the boundary and outside (signed angles)
    got = np.asarray(weights(ring, x))
    assert_allclose_with_report(got.sum(1), np.ones(len(x)), rtol=0, atol=1e-12, what="sum")
    assert_allclose_with_report(got @ ring, x, rtol=0, atol=1e-10, what="linear precision")


def test_weights_gradients_finite_on_edges_and_vertices_float64_and_float32():
    ring = star(5, True, np.random.default_rng(0))
    x = np.concatenate([ring, 0.5 * (ring + np.roll(ring, -1, axis=0)), [[0.0, 0.0]]])
    for dtype in (jnp.float64, jnp.float32):
        def f(p, r=jnp.asarray(ring, dtype)):
            return mean_value_weights(r[None], p[None])[0]

        jac = jax.vmap(jax.jacfwd(f))(jnp.asarray(x, dtype))
        w = weights(ring, x, dtype)
        assert np.all(np.isfinite(np.asarray(jac))) and np.all(np.isfinite(np.asarray(w)))
        assert_allclose_with_report(np.asarray(w, np.float64), ref_weights(ring, x), rtol=0,
                                    atol=1e-12 if dtype == jnp.float64 else 1e-5,
                                    what=f"{dtype.__name__} weights at vertices and edges")


def _cylinder_quads(n: int, radius: float, length: float):
    """Half a cylinder lying on the floor along x, as n smooth quads (radial normals)."""
    out = []
    angles = np.linspace(0.0, np.pi, n + 1)
    for a0, a1 in zip(angles[:-1], angles[1:], strict=True):
        y0, z0, y1, z1 = radius * np.cos(a0), radius * np.sin(a0), radius * np.cos(a1), \
            radius * np.sin(a1)
        v = [[-length / 2, y0, z0 + 0.01], [length / 2, y0, z0 + 0.01],
             [length / 2, y1, z1 + 0.01], [-length / 2, y1, z1 + 0.01]]
        nrm = [[0, np.cos(a0), np.sin(a0)], [0, np.cos(a0), np.sin(a0)],
               [0, np.cos(a1), np.sin(a1)], [0, np.cos(a1), np.sin(a1)]]
        # outward: the right-hand rule on (x, then the arc) points away from the axis
        out.append({"vertices": v[::-1], "normals": nrm[::-1]})
    return out


def smooth_scene(size: int = 32) -> dict:
    rng = np.random.default_rng(3)
    ring = star(6, True, rng)
    # a concave hexagon, tilted, with normals that vary around it
    tilt = np.array([[1, 0, 0], [0, np.cos(0.4), -np.sin(0.4)], [0, np.sin(0.4), np.cos(0.4)]])
    hexa = (np.column_stack([0.5 * ring, np.zeros(6)]) @ tilt.T) + [1.1, 1.0, 1.1]
    hn = [[0.3 * np.cos(a), 0.3 * np.sin(a), 1.0] for a in np.arange(6)]
    hn = (np.asarray(hn) @ tilt.T).tolist()
    pent = star(5, False, rng) * 0.45
    pent = np.column_stack([pent + [-1.2, 1.1], np.full(5, 0.9)])
    pn = [[0.2 * np.sin(2 * a), 0.25 * np.cos(a), 1.0] for a in np.arange(5)]
    return {
        "format": "jaxshade.scene/1", "name": "smooth-ngons", "ambient": 0.1, "background": 0.05,
        "materials": {"floor": {"albedo": [0.8, 0.8, 0.8]},
                      "shiny": {"albedo": [0.3, 0.6, 0.9], "specular": 0.4, "shininess": 15}},
        "objects": [
            {"name": "floor", "material": "floor",
             "polygons": [{"vertices": [[-3, -3, 0], [3, -3, 0], [3, 3, 0], [-3, 3, 0]]}]},
            {"name": "cyl", "material": "shiny", "polygons": _cylinder_quads(6, 0.6, 2.0)},
            {"name": "hexa", "material": "shiny",
             "polygons": [{"vertices": hexa.tolist(), "normals": hn, "two_sided": True}]},
            {"name": "pent", "material": "shiny",
             "polygons": [{"vertices": pent.tolist(), "normals": pn}]},
        ],
        "lights": [{"type": "point", "position": [0.8, -1.5, 3.0], "intensity": 9.0},
                   {"type": "directional", "direction": [-0.3, 0.4, -1.0], "irradiance": 0.5}],
        "camera": {"eye": [0.4, -4.5, 3.6], "target": [0.0, 0.3, 0.4], "up": [0, 0, 1],
                   "fov_y_deg": 50, "width": size, "height": size},
    }


@pytest.fixture(scope="module")
def scene():
    return scene_from_dict(smooth_scene())


def test_smooth_ngons_render_matches_reference_float64_and_float32(scene):
    topo = compute_topology(scene)
    ref = render_reference(scene, topo)
    r = Renderer(scene, topo)
    img = np.asarray(r(r.params0))
    assert_allclose_with_report(img, ref, rtol=0.0, atol=1e-9, what="smooth n-gons: JAX vs ref")
    # not vacuous: the smooth normals change the picture (against the same scene, flat)
    flat = scene_from_dict({**smooth_scene(), "objects": [
        {**o, "polygons": [{k: v for k, v in p.items() if k != "normals"} for p in o["polygons"]]}
        for o in smooth_scene()["objects"]]})
    assert np.abs(render_reference(flat, compute_topology(flat)) - ref).max() > 0.05
    r32 = Renderer(scene, topo, dtype=jnp.float32)
    img32 = np.asarray(r32(r32.params0), dtype=np.float64)
    assert np.all(np.isfinite(img32))
    assert_allclose_with_report(img32, ref, rtol=0.0, atol=1e-4, what="float32 vs reference")


@pytest.mark.parametrize(
    "what,h", [("light", 1e-5), pytest.param("eye", 1e-5, marks=pytest.mark.long)]
)
def test_smooth_ngons_gradient_matches_reference_fd(scene, what, h):
    topo = compute_topology(scene)
    r = Renderer(scene, topo)
    target = np.asarray(r(r.params0)) + 0.05 * np.random.default_rng(0).standard_normal(
        (scene.camera.height, scene.camera.width, 3))
    if what == "light":
        x0 = np.asarray(scene.lights[0].position)

        def sel(p, x):
            return eqx.tree_at(lambda p: p.lights[0].position, p, x)

        def ref(x):
            return render_reference(scene, topo, lights={0: x})

        def moved(x):
            return scene.with_light(0, position=x)
    else:
        x0 = np.asarray(scene.camera.eye)

        def sel(p, x):
            return eqx.tree_at(lambda p: p.camera.eye, p, x)

        def ref(x):
            return render_reference(scene, topo, eye=x)

        def moved(x):
            return scene.with_eye(x)
    for i in range(3):
        for s in (-h, h):
            e = np.zeros(3)
            e[i] = s
            assert compute_topology(moved(x0 + e)).signature() == topo.signature()

    def loss_jax(x):
        return jnp.sum((r(sel(r.params0, x)) - target) ** 2)

    g = np.asarray(jax.grad(loss_jax)(jnp.asarray(x0)))
    fd = central_fd(lambda x: np.sum((ref(x) - target) ** 2), x0, h)
    assert np.all(np.isfinite(g)) and np.abs(g).max() > 0
    assert_allclose_with_report(g, fd, rtol=0.0, atol=1e-5 * np.abs(fd).max(),
                                what=f"smooth n-gons d loss / d {what}")
