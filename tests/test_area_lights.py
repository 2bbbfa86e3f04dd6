"""Area lights: the format, the clipper's visible parts, the reference, the JAX path, derivatives.

The ladder of oracles, from independent to exact:

1. the ray-casting oracle (``jaxshade.testing.visibility_oracle``, shares no code with the
   clipper): points of the emitter are visible from a sample exactly where the clipper's
   visible part contains them;
2. a quadrature of the irradiance integral (midpoint rule on the emitter, ray-cast
   visibility): the reference's Lambert formula agrees to the quadrature's own accuracy;
3. the reference image (numpy + shapely) against the JAX image: ≤ 1e-12 of the image maximum;
4. JAX derivatives (forward mode, along random directions) against central differences of
   the reference, which recomputes every visible part from scratch at the moved parameters.
"""

from __future__ import annotations

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
import shapely

import jaxshade as js
from jaxshade.reference.area_light import area_irradiance
from jaxshade.scene import penumbra
from jaxshade.scene.model import AreaLight
from jaxshade.testing.area_lights import moved_area_light
from jaxshade.testing.visibility_oracle import blocked, flats
from jaxshade.topology.emitter import CLIPPED, EMPTY, WHOLE, visible_parts

jax.config.update("jax_enable_x64", True)

SCENES = ("slab", "frame", "tilted", "bumped", "grazing", "mixed")


def _scene(name: str, width: int = 40):
    return getattr(penumbra, f"{name}_scene")(width)


def _area_index(scene) -> int:
    return next(k for k, lt in enumerate(scene.lights) if isinstance(lt, AreaLight))


# ---------------------------------------------------------------------------- the format


def test_an_area_light_round_trips_through_its_document():
    scene = penumbra.frame_scene(16)
    doc = js.scene_to_dict(scene)
    light = doc["lights"][0]
    assert light["type"] == "area" and len(light["holes"]) == 1 and "two_sided" not in light
    back = js.scene_from_dict(doc)
    assert js.scene_to_dict(back) == doc
    np.testing.assert_array_equal(back.lights[0].holes[0], scene.lights[0].holes[0])


BAD = (
    ({"vertices": [[0, 0, 4], [1, 0, 4], [2, 0, 4]]}, "light 0: zero area"),
    ({"vertices": [[0, 0, 4], [1, 0, 4], [1, 1, 4.5], [0, 1, 4]]}, "light 0: not planar"),
    ({"vertices": [[0, 0, 4], [1, 1, 4], [1, 0, 4], [0, 1, 4]]}, "light 0: self-intersecting"),
    ({"vertices": [[0, 0, 4], [1, 0, 4], [1, 0, 4], [0, 1, 4]]},
     "light 0: repeated consecutive vertices"),
    ({"radiance": -1.0}, "light 0: radiance must be >= 0"),
    ({"radiance": "bright"}, "light 0: radiance"),
    ({"two_sided": 1}, "light 0: two_sided must be true or false"),
    ({"vertices": [[0, 0, 4], [1, 0, 4]]}, "light 0"),
    ({"holes": [[[5, 5, 4], [6, 5, 4], [6, 6, 4]]]}, "light 0"),
    ({"size": 3}, "light 0: unknown field 'size'"),
)


@pytest.mark.parametrize(("change", "message"), BAD, ids=[m for _, m in BAD])
def test_a_bad_emitter_is_refused_naming_the_light(change, message):
    doc = js.scene_to_dict(penumbra.slab_scene(16))
    doc["lights"][0].update(change)
    with pytest.raises(js.SceneError) as e:
        js.scene_from_dict(doc)
    assert message in str(e.value), str(e.value)


def test_a_zero_radiance_emitter_is_valid_and_dark():
    scene = penumbra.slab_scene(16)
    doc = js.scene_to_dict(scene)
    doc["lights"][0]["radiance"] = 0.0
    dark = js.scene_from_dict(doc)
    img = js.render_reference(dark)
    # ambient only: the floor's albedo times the ambient, nothing more
    assert np.max(img) <= 0.8 * dark.ambient + 1e-12


# ---------------------------------------------------------------------------- 1: the clipper


def _floor_points(n: int, rng, half: float = 2.5) -> np.ndarray:
    return np.column_stack([rng.uniform(-half, half, n), rng.uniform(-half, half, n),
                            np.zeros(n)])  # fmt: skip


@pytest.mark.parametrize("name", ["slab", *(pytest.param(n, marks=pytest.mark.slow)
                                             for n in ("frame", "tilted", "grazing"))])
def test_visible_parts_agree_with_ray_casting(name):
    scene = _scene(name, 16)
    k = _area_index(scene)
    rng = np.random.default_rng(7)
    x = _floor_points(400, rng, 1.9)
    parts = visible_parts(scene, k, x, np.zeros(len(x), dtype=int))
    assert CLIPPED in set(parts.status.tolist())
    fr, fls = parts.frame, flats(scene)
    ring = fr.rings3[0]
    wrong = checked = 0
    for s in range(0, len(x), 6):
        # emitter points: random convex combinations of the outer ring's corners
        w = rng.dirichlet(np.ones(len(ring)), size=10)
        pts = w @ ring
        y2 = np.stack([(pts - fr.c) @ fr.u, (pts - fr.c) @ fr.v], axis=1)
        inside = shapely.contains_xy(parts.shapes[s], y2[:, 0], y2[:, 1])
        on_emitter = shapely.contains_xy(fr.shape, y2[:, 0], y2[:, 1])
        for q in range(len(pts)):
            blk, amb = blocked(fls, x[s][None], 0, point=pts[q], tol=1e-9)
            if amb[0] or not on_emitter[q]:
                continue
            checked += 1
            wrong += bool(inside[q]) == bool(blk[0])
    assert checked > 300 and wrong == 0, f"{wrong} of {checked}"


def test_a_sample_behind_a_one_sided_emitter_sees_nothing():
    scene = penumbra.slab_scene(16)  # the emitter faces down, from z = 2.2
    x = np.array([[0.0, 0.0, 3.0], [0.0, 0.0, 0.0], [0.0, 0.0, 2.2]])
    parts = visible_parts(scene, 0, x, np.zeros(3, dtype=int))
    assert parts.status.tolist() == [EMPTY, EMPTY, EMPTY]  # above it, under the slab, in it
    two = js.scene_from_dict({**js.scene_to_dict(scene), "lights": [
        {**js.scene_to_dict(scene)["lights"][0], "two_sided": True}]})
    assert visible_parts(two, 0, x[:1], np.zeros(1, dtype=int)).status.tolist() == [WHOLE]


def test_points_under_a_solid_standing_on_the_floor_see_nothing():
    """The floor under tilted's cube (on the floor's plane, under the cube's bottom face) and
    a point inside the cube: every ray to the emitter leaves through the cube, so nothing is
    seen. (A culling of the faces seen from behind would be wrong here: from such points
    every face but the bottom is seen from behind.)"""
    scene = _scene("tilted", 16)
    k = _area_index(scene)
    rng = np.random.default_rng(11)
    # the cube: centre (0.6, 0.2, 0.35), side 0.7, so its footprint is [0.25, 0.95] × [-0.15, 0.55]
    under = np.column_stack([rng.uniform(0.27, 0.93, 40), rng.uniform(-0.13, 0.53, 40),
                             np.zeros(40)])  # fmt: skip
    inside = np.array([[0.6, 0.2, 0.3]])
    x = np.concatenate([under, inside])
    parts = visible_parts(scene, k, x, np.zeros(len(x), dtype=int))
    assert parts.status[-1] == EMPTY  # inside: the cube hides all of it
    # under it: only the emitter's part below the floor's plane is unblocked (the emitter
    # reaches 0.4 below it), which the floor's horizon then cuts away: E = 0
    fr = parts.frame
    for s in np.flatnonzero(parts.status == CLIPPED).tolist():
        pts = _lift(fr, shapely.get_coordinates(parts.shapes[s]))
        assert np.all(pts[:, 2] <= 1e-9), pts[:, 2].max()
    e = area_irradiance(scene, k, under, np.zeros(len(under), dtype=int),
                        np.tile([0.0, 0.0, 1.0], (len(under), 1)))  # fmt: skip
    assert np.all(e == 0.0), e.max()
    fls = flats(scene)
    for s in range(len(x)):  # the ray caster agrees: the emitter's centre is hidden
        assert blocked(fls, x[s][None], 0, point=fr.rings3[0].mean(axis=0), tol=1e-9)[0][0]


def _lift(fr, y2):
    return fr.c + y2[:, :1] * fr.u + y2[:, 1:2] * fr.v


def test_convex_solids_are_the_closed_convex_outward_objects():
    from jaxshade.scene import generators as g
    from jaxshade.scene.model import SceneObject
    from jaxshade.topology.emitter import convex_solids

    box = g.box((0.0, 0.0, 0.5), 1.0, name="box", material="wood", subdivide=2)
    open_box = SceneObject("open", "wood", box.polygons[1:])
    inside_out = SceneObject("inside_out", "wood", tuple(
        dataclasses.replace(p, vertices=p.vertices[::-1]) for p in box.polygons))
    b2 = g.box((3.0, 0.0, 0.5), 1.0, name="b2", material="wood")
    two = SceneObject("two", "wood", (*g.box((-3.0, 0.0, 0.5), 1.0).polygons, *b2.polygons))
    objects = [g.floor(8.0, name="floor", material="floor"), box, open_box, inside_out, two]
    scene = g.make_scene("solids", objects, penumbra._materials(),
                         [penumbra.square_emitter()], width=8, height=8)  # fmt: skip
    got = convex_solids(scene)
    sizes = [len(o.polygons) for o in objects]
    expect = np.repeat([-1, 1, -1, -1, -1], sizes)  # only the box (object 1) is one
    assert got.tolist() == expect.tolist()


def test_fully_lit_parts_are_where_the_clipper_sees_the_whole_emitter():
    """Random floor points of the frame scene (an emitter with a hole, a frame of bars):
    inside the fully lit polygons exactly where visible_parts says WHOLE (points within 1e-7
    of a polygon's boundary are left out)."""
    from jaxshade.topology.emitter import fully_lit_parts

    scene = _scene("frame", 16)
    lit = fully_lit_parts(scene, 0)
    shape = shapely.union_all([shapely.Polygon(outer[:, :2], [h[:, :2] for h in holes])
                               for outer, holes in lit[0]])  # fmt: skip
    rng = np.random.default_rng(5)
    x = _floor_points(3000, rng, 3.0)
    parts = visible_parts(scene, 0, x, np.zeros(len(x), dtype=int))
    near = shapely.distance(shape.boundary, shapely.points(x[:, :2])) <= 1e-7
    inside = shapely.contains_xy(shape, x[:, 0], x[:, 1])
    whole = parts.status == WHOLE
    assert 200 < np.sum(inside & ~near) < 2900  # both kinds are well represented
    assert np.array_equal(inside[~near], whole[~near])


@pytest.mark.parametrize("threads", [2, 3])
def test_visible_parts_do_not_depend_on_the_thread_count(monkeypatch, threads):
    """Samples are split over threads in interleaved chunks and merged: the arrays and shapes
    are those of one thread, bit for bit (frame: holes in the emitter, many occluders)."""
    import jaxshade.topology.emitter as em

    scene = _scene("frame", 16)
    x = _floor_points(900, np.random.default_rng(9), 2.5)
    on = np.zeros(len(x), dtype=int)
    monkeypatch.setattr(em, "usable_cores", lambda: 1)
    one = visible_parts(scene, 0, x, on)
    monkeypatch.setattr(em, "usable_cores", lambda: threads)
    monkeypatch.setattr(em, "MIN_THREAD_SAMPLES", 100)
    many = visible_parts(scene, 0, x, on)
    assert np.sum(one.status == CLIPPED) > 100
    for f in ("status", "edge_sample", "edge_kind", "edge_index", "edge_next", "vertex_2d",
              "vertex_exact", "edge_hole"):  # fmt: skip
        assert np.array_equal(getattr(one, f), getattr(many, f)), f
    assert all(a.equals_exact(b, 0.0) for a, b in zip(one.shapes, many.shapes, strict=True))


def test_the_exact_rings_bound_the_snapped_region():
    """The exact vertices (recomputed from the labels) give the clipper's region to within
    its snap grid: the two areas agree to a few grid units times the perimeter."""
    scene = penumbra.frame_scene(16)
    x = _floor_points(300, np.random.default_rng(3), 1.5)
    parts = visible_parts(scene, 0, x, np.zeros(len(x), dtype=int))
    for s in np.flatnonzero(parts.status == CLIPPED)[:60].tolist():
        area = sum((-1 if hole else 1) * shapely.Polygon(r).area
                   for r, hole in parts.exact_rings(s))  # fmt: skip
        snapped = parts.shapes[s]
        assert abs(area - snapped.area) <= 64 * parts.frame.grid * (snapped.length + 1.0)


# ---------------------------------------------------------------------------- 2: quadrature


def _quadrature(scene, k, x, n, grid: int = 160) -> float:
    """L ∫ max(0, n·ω) max(0, n_e·(−ω)) / r² dA over the emitter's outer ring, by the midpoint
    rule on its bounding parallelogram, visibility by ray casting (independent of both
    renderers and of the clipper)."""
    light = scene.lights[k]
    ring = np.asarray(light.vertices)
    p0, a, b = ring[0], ring[1] - ring[0], ring[3] - ring[0]
    u = (np.arange(grid) + 0.5) / grid
    s, t = np.meshgrid(u, u)
    y = p0 + s.reshape(-1, 1) * a + t.reshape(-1, 1) * b
    n_e = np.cross(a, b)
    area = np.linalg.norm(n_e)
    n_e /= area
    d = y - x
    r2 = np.sum(d * d, axis=1)
    r = np.sqrt(r2)
    cos_x = np.maximum(d @ n, 0.0) / r
    cos_e = np.maximum(-(d @ n_e), 0.0) / r
    # the segment y -> x for every node at once (a segment is blocked from either end; the
    # receiver, x's own plane, is grazed by x and so blocks nothing)
    vis = ~blocked(flats(scene), y, -1, point=x)[0]
    return float(light.radiance) * float(np.sum(vis * cos_x * cos_e / r2)) * area / grid**2


@pytest.mark.parametrize("point", [(2.0, 1.5, 0.0), (0.75, 0.5, 0.0), (0.0, 0.55, 0.0),
                                   (-0.7, -0.2, 0.0)])  # fmt: skip
def test_the_reference_irradiance_is_the_integral(point):
    """Lambert's closed form on the clipper's visible part against an independent
    quadrature (a fully lit point, penumbra points, an umbra point): to the quadrature's own
    accuracy (midpoint rule, 160² nodes: ~1e-5 relative where visibility is smooth, ~1e-2
    in a penumbra, where the visibility step costs it one node's width)."""
    scene = penumbra.slab_scene(16)
    x = np.asarray(point, dtype=np.float64)
    e = area_irradiance(scene, 0, x[None], np.zeros(1, dtype=int), np.array([[0.0, 0, 1]]))[0]
    q = _quadrature(scene, 0, x, np.array([0.0, 0, 1]))
    assert abs(e - q) <= 2e-2 * max(abs(q), 1e-3), (e, q)


def test_an_unoccluded_small_emitter_is_lambert_cosine_law():
    """Far from a small emitter, E → L A cos θ_x cos θ_e / d² (the point-light limit)."""
    light = penumbra.square_emitter((0.3, -0.2, 5.0), 0.005, 10.0)
    scene = penumbra.slab_scene(16, lights=(light,))
    x = np.array([[2.5, 2.5, 0.0]])
    e = area_irradiance(scene, 0, x, np.zeros(1, dtype=int), np.array([[0.0, 0.0, 1.0]]))[0]
    d = np.array([0.3, -0.2, 5.0]) - x[0]
    cos = d[2] / np.linalg.norm(d)
    expected = 10.0 * (0.01**2) * cos * cos / (d @ d)
    assert abs(e - expected) <= 1e-5 * expected


# ---------------------------------------------------------------------------- 3: JAX = reference


@pytest.mark.parametrize("name", SCENES)
def test_the_jax_image_is_the_reference_image(name):
    scene = _scene(name, 32)
    ref = js.render_reference(scene)
    r = js.Renderer(scene)
    img = np.asarray(r(r.params0))
    assert ref.max() > 0.1
    err = np.max(np.abs(img - ref)) / ref.max()
    assert err <= 1e-12, f"{name}: {err:.3e} of the image maximum"


def test_float32_renders_finite_and_close():
    scene = penumbra.slab_scene(24)
    ref = js.render_reference(scene)
    r = js.Renderer(scene, dtype=jnp.float32)
    img = np.asarray(r(r.params0), dtype=np.float64)
    assert np.all(np.isfinite(img)) and np.max(np.abs(img - ref)) <= 1e-4 * ref.max()


# ---------------------------------------------------------------------------- 4: derivatives


def _check_jvp(name, direction, reference_at, select, h=1e-5):
    scene = _scene(name, 24)
    r = js.Renderer(scene)
    p0 = r.params0
    x0 = select(p0)
    jvp = jax.jvp(lambda v: r(eqx.tree_at(select, p0, v)), (x0,), (jnp.asarray(direction),))[1]
    fd = (reference_at(scene, +h) - reference_at(scene, -h)) / (2 * h)
    jvp = np.asarray(jvp)
    scale = np.max(np.abs(fd))
    assert scale > 1e-3, f"{name}: the derivative is zero everywhere ({scale})"
    err = np.max(np.abs(jvp - fd)) / scale
    assert err <= 1e-6, f"{name}: {err:.3e} of the largest entry"


@pytest.mark.parametrize("name", ["slab", "frame", "tilted", "bumped", "grazing"])
def test_translation_derivative_is_the_reference_difference(name):
    d = np.array([0.6, -0.3, 0.74])
    k = _area_index(_scene(name, 8))
    _check_jvp(name, d, lambda s, e: js.render_reference(moved_area_light(s, k, t=e * d)),
               lambda p: p.lights[k].translation)  # fmt: skip


@pytest.mark.parametrize("name", ["slab", "tilted"])
def test_rotation_and_scale_derivatives_are_the_reference_differences(name):
    k = _area_index(_scene(name, 8))
    w = np.array([0.2, 0.5, -0.3])
    _check_jvp(name, w, lambda s, e: js.render_reference(moved_area_light(s, k, w=e * w)),
               lambda p: p.lights[k].rotation)  # fmt: skip
    _check_jvp(name, 1.0, lambda s, e: js.render_reference(moved_area_light(s, k, log_s=e)),
               lambda p: p.lights[k].log_scale)  # fmt: skip


def test_radiance_derivative_is_the_image_of_the_light_alone():
    scene = _scene("mixed", 24)
    k = _area_index(scene)
    _check_jvp("mixed", 1.0, lambda s, e: js.render_reference(
        moved_area_light(s, k, radiance=s.lights[k].radiance + e)),
        lambda p: p.lights[k].radiance, h=1e-3)  # fmt: skip


def test_occluder_motion_derivative_is_the_reference_difference():
    d = np.array([0.2, 0.7, 0.3])
    scene = _scene("slab", 24)
    r = js.Renderer(scene, params=js.params_from_scene(scene, motions=True))
    p0 = r.params0
    jvp = jax.jvp(lambda t: r(eqx.tree_at(lambda p: p.motions[1].translation, p0, t)),
                  (p0.motions[1].translation,), (jnp.asarray(d),))[1]  # fmt: skip
    h = 1e-5
    fd = (js.render_reference(scene.with_motion("slab", translation=h * d))
          - js.render_reference(scene.with_motion("slab", translation=-h * d))) / (2 * h)
    err = np.max(np.abs(np.asarray(jvp) - fd)) / np.max(np.abs(fd))
    assert err <= 1e-6, f"{err:.3e}"


def test_bump_table_derivative_is_the_reference_difference():
    scene = _scene("bumped", 24)
    r = js.Renderer(scene)
    p0 = r.params0
    table = np.asarray(p0.bump_tables[0])
    direction = np.random.default_rng(2).normal(size=table.shape)
    jvp = jax.jvp(lambda t: r(eqx.tree_at(lambda p: p.bump_tables[0], p0, t)),
                  (p0.bump_tables[0],), (jnp.asarray(direction),))[1]  # fmt: skip
    h = 1e-5

    def at(e):
        m = scene.materials["floor"]
        bump = dataclasses.replace(m.bump, table=table + e * direction, source=None)
        mats = {**scene.materials, "floor": dataclasses.replace(m, bump=bump)}
        return js.render_reference(dataclasses.replace(scene, materials=mats))

    fd = (at(h) - at(-h)) / (2 * h)
    err = np.max(np.abs(np.asarray(jvp) - fd)) / np.max(np.abs(fd))
    assert err <= 1e-6, f"{err:.3e}"


def test_a_moved_emitter_needs_a_new_topology_and_refresh_gives_it():
    scene = _scene("slab", 24)
    r = js.Renderer(scene)
    p = eqx.tree_at(lambda q: q.lights[0].translation, r.params0, jnp.array([0.4, 0.0, 0.0]))
    assert not r.holds(p)
    with pytest.raises(js.TopologyError):
        r(p)
    fresh = r.refresh(p)
    moved = moved_area_light(scene, 0, t=(0.4, 0.0, 0.0))
    err = np.max(np.abs(np.asarray(fresh(p)) - js.render_reference(moved)))
    assert err <= 1e-12 * np.max(np.abs(js.render_reference(moved)))
