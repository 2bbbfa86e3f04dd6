"""The reference renderer (jaxshade.reference) against hand values and a ray-cast oracle.

Error bound used against the oracle (tests/oracle_raycast_image.py, n x n stratified samples per
pixel on a regular grid): on a pixel that k fragment edges cross, the midpoint-grid estimate of
each edge's area split is off by at most 1/(2n) of the pixel, so

    |reference − oracle| ≤ k · (1/n) · C + 1e-9        (C: the image's contrast per channel)

(a factor 2 of slack), and pixels that no edge crosses agree to rounding (1e-10 asserted; both
shade at the same pixel-centre point with the same lights). The mean |diff| must be ≤ 1e-3.
"""

from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import shapely
from builders import make_scene as build_scene
from builders import rect as quad
from oracle_raycast_image import project_points, raycast_image

from jaxshade.reference import Fragment, fragments_from_topology, render_fragments, render_reference
from jaxshade.reference.camera import pinhole_frame, project, ray_plane
from jaxshade.reference.coverage import image_polygon, pixel_coverage
from jaxshade.reference.shading import interpolate_vertex_values, mean_value_weights
from jaxshade.scene.document import load_scene
from jaxshade.scene.model import (
    Bump,
    Camera,
    DirectionalLight,
    Material,
    PointLight,
    Polygon,
    Scene,
    SceneObject,
)
from jaxshade.topology import compute_topology

# --- scene building helpers -------------------------------------------------------------------


def make_scene(
    polys,
    lights,
    *,
    eye=(0.0, -5.0, 4.0),
    target=(0.0, 0.0, 0.3),
    size=32,
    fov=45.0,
    ambient=0.15,
    background=0.05,
    materials=None,
):
    """``polys``: list of (Polygon, material name), one object each; materials default to a
    grey 'm'. :func:`builders.make_scene` with this file's camera and shading defaults."""
    return build_scene(
        [[p] for p, _ in polys],
        lights,
        object_materials=[m for _, m in polys],
        eye=eye,
        target=target,
        size=size,
        fov=fov,
        ambient=ambient,
        background=background,
        materials=materials or {"m": Material(albedo=np.array([0.8, 0.6, 0.4]))},
        name="test",
    )


def polygon_fragments(scene):
    """Fragments = the polygons themselves (valid for scenes without occlusion or shadows)."""
    frags = []
    for g, (_, _, poly, _) in enumerate(scene.flat_polygons()):
        frags.append(Fragment(g, "visible", -1, poly.rings))
        for k in range(len(scene.lights)):
            frags.append(Fragment(g, "vislit", k, poly.rings))
    return frags


def edge_counts(scene, fragments):
    """How many fragment edges (in the image) cross or touch each pixel: (H, W) ints."""
    h, w = scene.camera.height, scene.camera.width
    jj, ii = np.meshgrid(np.arange(h), np.arange(w), indexing="ij")
    boxes = shapely.box(ii.ravel(), jj.ravel(), ii.ravel() + 1.0, jj.ravel() + 1.0)
    tree = shapely.STRtree(boxes)
    counts = np.zeros(h * w, dtype=int)
    for f in fragments:
        for ring in f.rings:
            p = project_points(scene, ring)
            segs = shapely.linestrings(np.stack([p, np.roll(p, -1, axis=0)], axis=1))
            _, hit = tree.query(segs, predicate="intersects")
            np.add.at(counts, hit, 1)
    return counts.reshape(h, w)


def compare_with_oracle(scene, fragments, n=16):
    """Render both ways; assert the per-pixel bound and the mean bound; return the errors."""
    ref = render_fragments(scene, fragments)
    ora, smin, smax = raycast_image(scene, samples=n)
    contrast = np.maximum(smax, scene.background) - np.minimum(smin, scene.background)
    k = edge_counts(scene, fragments)
    diff = np.abs(ref - ora)
    bound = k[:, :, None] * (1.0 / n) * contrast[None, None, :] + 1e-9
    worst = np.unravel_index(np.argmax(diff - bound), diff.shape)
    assert np.all(diff <= bound), (
        f"pixel {worst[:2]} off by {diff[worst]:.3g} > bound {bound[worst]:.3g} "
        f"({k[worst[:2]]} edges): ref {ref[worst]:.6f} oracle {ora[worst]:.6f}"
    )
    clean = k == 0
    assert clean.sum() > 0.3 * clean.size  # the comparison must exercise interior pixels
    assert np.max(diff[clean], initial=0.0) <= 1e-10
    assert diff.mean() <= 1e-3, f"mean |diff| {diff.mean():.3g}"
    # the picture is not trivial: lit and unlit values differ
    assert ref.max() - ref.min() > 0.1
    return diff.mean(), diff.max()


FLOOR = quad(-3, -3, 3, 3)

# --- camera -----------------------------------------------------------------------------------


def test_projection_hand_values():
    cam = Camera(np.array([0.0, 0.0, 5.0]), np.zeros(3), np.array([0.0, 1.0, 0.0]), 90.0, 10, 10)
    fr = pinhole_frame(cam)
    # fov 90: F = 5 px; forward −z, right = f × up = (0,0,−1)×(0,1,0) = (1,0,0), up = (0,1,0)
    np.testing.assert_allclose(fr.focal, 5.0)
    np.testing.assert_allclose(fr.right, [1, 0, 0], atol=1e-15)
    p = project(fr, np.array([[0.0, 0.0, 0.0], [1.0, 2.0, 0.0]]))
    np.testing.assert_allclose(p, [[5.0, 5.0], [6.0, 3.0]])
    x = ray_plane(fr.eye, np.array([[1.0, -2.0, -5.0]]), np.array([0.0, 0.0, 1.0]), 0.0)
    np.testing.assert_allclose(x, [[1.0, -2.0, 0.0]])
    with pytest.raises(ValueError, match="not in front"):
        project(fr, np.array([[0.0, 0.0, 6.0]]))


# --- coverage ---------------------------------------------------------------------------------


def test_coverage_sums_to_projected_area():
    # triangle: area = |cross| / 2 computed by hand from the coordinates
    tri = np.array([[1.3, 2.7], [20.1, 5.2], [7.7, 18.9]])
    area = 0.5 * abs((20.1 - 1.3) * (18.9 - 2.7) - (7.7 - 1.3) * (5.2 - 2.7))
    blk = pixel_coverage(image_polygon([tri]), 32, 32)
    np.testing.assert_allclose(blk.values.sum(), area, rtol=1e-13)
    assert np.all((blk.values > 0) & (blk.values <= 1 + 1e-15))
    # square 10.25 x 10.25 with a 3.5 x 2 hole: 105.0625 − 7
    outer = np.array([[3.5, 4.25], [13.75, 4.25], [13.75, 14.5], [3.5, 14.5]])
    hole = np.array([[6.0, 7.0], [9.5, 7.0], [9.5, 9.0], [6.0, 9.0]])
    blk = pixel_coverage(image_polygon([outer, hole]), 20, 20)
    np.testing.assert_allclose(blk.values.sum(), 10.25**2 - 7.0, rtol=1e-13)
    # hole pixels fully uncovered, a pixel fully inside has coverage exactly 1
    cov = np.zeros((20, 20))
    cov[blk.rows, blk.cols] = blk.values
    assert cov[7, 7] == 0.0 and cov[5, 5] == 1.0
    assert cov[4, 3] == pytest.approx(0.75 * 0.5)  # pixel [3,4]x[4,5]: x∈[3.5,4], y∈[4.25,5]


def test_coverage_clips_to_image():
    sq = np.array([[-5.0, -5.0], [2.5, -5.0], [2.5, 1.5], [-5.0, 1.5]])
    blk = pixel_coverage(image_polygon([sq]), 4, 4)
    np.testing.assert_allclose(blk.values.sum(), 2.5 * 1.5)


def test_invalid_fragment_is_an_error():
    bowtie = np.array([[0.0, 0.0], [4.0, 4.0], [4.0, 0.0], [0.0, 4.0]])
    with pytest.raises(ValueError, match="not a valid polygon"):
        image_polygon([bowtie])


# --- shading spot checks ----------------------------------------------------------------------


def one_pixel_scene(lights, material):
    # looking straight down at the origin; a 1x1 image whose pixel centre ray hits (0, 0, 0)
    cam = Camera(np.array([0.0, 0.0, 5.0]), np.zeros(3), np.array([0.0, 1.0, 0.0]), 10.0, 1, 1)
    obj = SceneObject("floor", "m", (Polygon(quad(-10, -10, 10, 10)),))
    return Scene("one", 0.1, 0.0, {"m": material}, (obj,), tuple(lights), cam)


def test_single_pixel_lambert_and_phong_hand_values():
    rho = np.array([0.5, 0.25, 1.0])
    lam = PointLight(np.array([1.0, 2.0, 3.0]), 10.0)
    scene = one_pixel_scene([lam], Material(albedo=rho))
    img = render_fragments(scene, polygon_fragments(scene))
    # at x = 0: d² = 14, E = 10/14, n·ω = 3/√14
    expected = rho * (0.1 + (10 / 14) * 3 / np.sqrt(14))
    np.testing.assert_allclose(img[0, 0], expected, rtol=1e-13)

    spec = Material(albedo=rho, specular=0.4, shininess=7.0)
    scene = one_pixel_scene([lam], spec)
    img = render_fragments(scene, polygon_fragments(scene))
    # r = mirror of ω = (−1, −2, 3)/√14; v = (0, 0, 1): r·v = 3/√14
    expected_spec = expected + 0.4 * (10 / 14) * (3 / np.sqrt(14)) ** 7
    np.testing.assert_allclose(img[0, 0], expected_spec, rtol=1e-13)

    sun = DirectionalLight(np.array([0.0, -3.0, -4.0]), 0.7)  # ω = (0, 3, 4)/5
    scene = one_pixel_scene([sun], Material(albedo=rho))
    img = render_fragments(scene, polygon_fragments(scene))
    np.testing.assert_allclose(img[0, 0], rho * (0.1 + 0.7 * 0.8), rtol=1e-13)


def test_light_below_floor_and_back_face_give_ambient():
    rho = np.array([0.5, 0.5, 0.5])
    below = PointLight(np.array([0.0, 0.0, -2.0]), 10.0)
    scene = one_pixel_scene([below], Material(albedo=rho))
    img = render_fragments(scene, polygon_fragments(scene))
    np.testing.assert_allclose(img[0, 0], rho * 0.1, rtol=1e-14)
    # the floor flipped (seen from its back), the light above: one-sided, so ambient only
    flipped = Polygon(quad(-10, -10, 10, 10)[::-1])
    s2 = one_pixel_scene([PointLight(np.array([0.0, 0.0, 2.0]), 10.0)], Material(albedo=rho))
    s2 = replace(s2, objects=(SceneObject("floor", "m", (flipped,)),))
    img = render_fragments(s2, polygon_fragments(s2))
    np.testing.assert_allclose(img[0, 0], rho * 0.1, rtol=1e-14)
    # two-sided: the seen (back) side is lit by the light on the eye's side, E = 10/4, cos = 1
    two = Polygon(quad(-10, -10, 10, 10)[::-1], two_sided=True)
    s3 = replace(s2, objects=(SceneObject("floor", "m", (two,)),))
    img = render_fragments(s3, polygon_fragments(s3))
    np.testing.assert_allclose(img[0, 0], rho * (0.1 + 2.5), rtol=1e-14)


def test_mean_value_coordinates_reproduce_linear_fields():
    # a concave pentagon; MVC reproduce affine functions inside and outside it
    ring = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 3.0], [2.0, 1.0], [0.0, 3.0]])
    rng = np.random.default_rng(0)
    x = rng.uniform(-1.0, 5.0, size=(200, 2))
    w = mean_value_weights(ring, x)
    np.testing.assert_allclose(w.sum(axis=1), 1.0, atol=1e-10)
    np.testing.assert_allclose(w @ ring, x, atol=1e-9)
    # on an edge and on a vertex: linear along the edge, the vertex's own value
    w = mean_value_weights(ring, np.array([[1.0, 0.0], [4.0, 3.0]]))
    np.testing.assert_allclose(w[0], [0.75, 0.25, 0, 0, 0], atol=1e-15)
    np.testing.assert_allclose(w[1], [0, 0, 1.0, 0, 0], atol=1e-15)


def test_smooth_normals_interpolate_affine_field_on_quad():
    poly = Polygon(quad(-1, -1, 1, 1))
    x = np.array([[0.3, -0.2, 0.0], [-0.9, 0.7, 0.0], [1.5, 0.1, 0.0]])
    field = lambda p: np.stack([0.2 * p[:, 0], -0.1 * p[:, 1] + 0.05, np.ones(len(p))], 1)
    got = interpolate_vertex_values(poly, field(poly.vertices), x)
    np.testing.assert_allclose(got, field(x), atol=1e-12)


# --- reference vs ray-cast oracle, scenes without occlusion ------------------------------------

MAT = {
    "m": Material(albedo=np.array([0.8, 0.6, 0.4])),
    "shiny": Material(albedo=np.array([0.3, 0.5, 0.9]), specular=0.6, shininess=12.0),
}


def scene_floor_point():
    return make_scene([(Polygon(FLOOR), "m")], [PointLight(np.array([0.5, 0.8, 2.0]), 6.0)])


def scene_two_lights():
    return make_scene(
        [(Polygon(FLOOR), "m"), (Polygon(quad(-2.5, 3.2, 2.5, 3.8, 0.0)), "m")],
        [
            PointLight(np.array([-1.0, 0.0, 1.5]), 3.0),
            DirectionalLight(np.array([0.4, 0.3, -1.0]), 0.6),
        ],
    )


def scene_directional():
    # a wall beyond the floor's far edge (so nothing hides or shadows anything), facing −y
    wall = np.array([[-2, 3.2, 0], [2, 3.2, 0], [2, 3.2, 2], [-2, 3.2, 2]], dtype=float)
    return make_scene(
        [(Polygon(FLOOR), "m"), (Polygon(wall), "m")],
        [DirectionalLight(np.array([0.3, 0.5, -1.0]), 0.9)],
    )


def scene_two_sided():
    # a vertical two-sided panel seen from its back; lights on both sides
    panel = np.array([[-1.5, 0.5, 0.0], [-1.5, 0.5, 2.0], [1.5, 0.5, 2.0], [1.5, 0.5, 0.0]])
    return make_scene(
        [(Polygon(panel, two_sided=True), "m")],
        [PointLight(np.array([0.5, -1.5, 1.5]), 4.0), PointLight(np.array([0.0, 2.0, 1.0]), 4.0)],
    )


def scene_back_facing():
    # a one-sided panel facing +y (away from the eye), beyond the floor's far edge
    panel = np.array([[-1.5, 3.5, 0.0], [-1.5, 3.5, 2.0], [1.5, 3.5, 2.0], [1.5, 3.5, 0.0]])
    return make_scene(
        [(Polygon(FLOOR), "m"), (Polygon(panel), "m")],
        [PointLight(np.array([0.5, -1.5, 1.5]), 4.0)],
    )


def scene_specular():
    hole = quad(-0.6, -0.4, 0.4, 0.5)[::-1]
    return make_scene(
        [(Polygon(quad(-2, -2, 2, 2), holes=(hole,)), "shiny")],
        [PointLight(np.array([0.0, 1.0, 1.5]), 3.0)],
        materials=MAT,
    )


def scene_smooth_triangle():
    tri = np.array([[-2.0, -1.5, 0.0], [2.0, -1.5, 0.0], [0.0, 2.0, 0.5]])
    normals = np.array([[-0.4, 0.0, 1.0], [0.4, 0.1, 1.0], [0.0, 0.3, 1.0]])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    return make_scene(
        [(Polygon(tri, normals=normals), "shiny")],
        [PointLight(np.array([0.3, 0.0, 2.0]), 5.0)],
        materials=MAT,
    )


NO_OCCLUSION = (
    scene_floor_point,
    scene_two_lights,
    scene_directional,
    scene_two_sided,
    scene_back_facing,
    scene_specular,
    scene_smooth_triangle,
)


@pytest.mark.parametrize("build", NO_OCCLUSION, ids=lambda b: b.__name__)
def test_reference_matches_raycast_without_occlusion(build):
    scene = build()
    compare_with_oracle(scene, polygon_fragments(scene))


def test_back_facing_panel_is_ambient_only():
    scene = scene_back_facing()
    img = render_fragments(scene, polygon_fragments(scene))
    flat = scene.flat_polygons()
    # the panel's pixels (where its coverage is full) hold ρ·a exactly
    frame = pinhole_frame(scene.camera)
    blk = pixel_coverage(image_polygon([project(frame, flat[1][2].vertices)]), 32, 32)
    full = blk.values == 1.0
    assert full.sum() > 10
    got = img[blk.rows[full], blk.cols[full]]
    np.testing.assert_allclose(got, np.broadcast_to(MAT["m"].albedo * 0.15, got.shape), rtol=1e-14)


# --- a hand-made occlusion scene: a floating square over a floor --------------------------------


def table_scene(lights):
    top = quad(-0.6, -0.5, 0.5, 0.6, 1.0)
    return make_scene([(Polygon(FLOOR), "m"), (Polygon(top), "m")], lights)


def _floor_xy_projection(src, square, directional=False):
    """The square (z=1) projected onto z=0 from point ``src`` (or along direction ``src``)."""
    if directional:
        d = np.asarray(src, dtype=float)
        pts = square - (square[:, 2] / d[2])[:, None] * d
    else:
        s = src[2] / (src[2] - square[:, 2])
        pts = src + s[:, None] * (square - src)
    return shapely.Polygon(pts[:, :2])


def table_fragments(scene):
    """Exact fragments built by hand: visible floor = floor − sight shadow of the top, etc."""
    floor2 = shapely.Polygon(FLOOR[:, :2])
    top = scene.flat_polygons()[1][2].vertices
    hidden = _floor_xy_projection(scene.camera.eye, top)
    visible = floor2.difference(hidden)

    def lift(geom):
        out = []
        for g in getattr(geom, "geoms", [geom]):
            if g.is_empty:
                continue
            rings = [np.asarray(g.exterior.coords)[:-1]]
            rings += [np.asarray(i.coords)[:-1] for i in g.interiors]
            out.append(tuple(np.column_stack([r, np.zeros(len(r))]) for r in rings))
        return out

    frags = [Fragment(0, "visible", -1, r) for r in lift(visible)]
    frags.append(Fragment(1, "visible", -1, (top,)))
    for k, light in enumerate(scene.lights):
        if isinstance(light, PointLight):
            shadow = _floor_xy_projection(light.position, top)
        else:
            shadow = _floor_xy_projection(light.direction, top, directional=True)
        frags += [Fragment(0, "vislit", k, r) for r in lift(visible.difference(shadow))]
        frags.append(Fragment(1, "vislit", k, (top,)))
    return frags


@pytest.mark.parametrize(
    "lights",
    [
        [PointLight(np.array([0.4, 0.3, 3.0]), 8.0)],
        [
            PointLight(np.array([0.4, 0.3, 3.0]), 8.0),
            DirectionalLight(np.array([-0.5, 0.4, -1.0]), 0.5),
        ],
    ],
    ids=["one-point", "point+directional"],
)
def test_reference_matches_raycast_with_shadows_and_occlusion(lights):
    scene = table_scene(lights)
    compare_with_oracle(scene, table_fragments(scene))


# --- end to end with the topology (jaxshade.topology.compute_topology) --------------------------

DATA = Path(__file__).resolve().parent.parent / "data"


@pytest.mark.parametrize(
    "name", ["cube-on-floor", "two-lights", "four-lights", "holes", "interpenetrating", "cyclic"]
)
def test_reference_matches_raycast_end_to_end(name):
    scene = load_scene(DATA / f"{name}.json").with_size(32)
    topo = compute_topology(scene)
    frags = fragments_from_topology(topo, topo.vertex_xyz)
    compare_with_oracle(scene, frags)
    np.testing.assert_array_equal(render_reference(scene, topo), render_fragments(scene, frags))


@pytest.mark.parametrize(
    "build",
    [
        lambda: table_scene(
            [
                PointLight(np.array([0.4, 0.3, 3.0]), 8.0),
                DirectionalLight(np.array([-0.5, 0.4, -1.0]), 0.5),
            ]
        ),
        scene_two_sided,
        scene_back_facing,
        scene_specular,
    ],
    ids=["table-point+directional", "two-sided", "back-facing", "specular-hole"],
)
def test_reference_matches_raycast_end_to_end_built(build):
    scene = build()
    topo = compute_topology(scene)
    compare_with_oracle(scene, fragments_from_topology(topo, topo.vertex_xyz))


def test_overrides_at_fixed_topology_match_a_fresh_topology():
    # move the light and the eye a little: the topology stays the same, so rendering the old
    # topology with overrides must equal rendering the moved scene from scratch
    scene = load_scene(DATA / "cube-on-floor.json").with_size(32)
    topo = compute_topology(scene)
    base = render_reference(scene, topo)
    light = scene.lights[0]
    np.testing.assert_array_equal(render_reference(scene, topo, lights=[light.position]), base)

    new_pos = light.position + np.array([0.03, -0.02, 0.05])
    new_eye = scene.camera.eye + np.array([0.02, 0.01, -0.03])
    moved = scene.with_light(0, position=new_pos).with_eye(new_eye)
    fresh_topo = compute_topology(moved)
    assert fresh_topo.signature()[5:] == topo.signature()[5:]  # same fragments and labels
    fresh = render_reference(moved, fresh_topo)
    over = render_reference(scene, topo, lights={0: new_pos}, eye=new_eye)
    np.testing.assert_allclose(over, fresh, atol=1e-9)
    assert np.abs(over - base).max() > 1e-3  # the overrides did something


def test_lights_override_errors():
    scene = load_scene(DATA / "cube-on-floor.json").with_size(32)
    topo = compute_topology(scene)
    with pytest.raises(ValueError, match="no light 3"):
        render_reference(scene, topo, lights={3: np.zeros(3)})
    with pytest.raises(TypeError, match="cannot replace"):
        render_reference(scene, topo, lights=[DirectionalLight(np.array([0.0, 0, -1]), 1.0)])


# --- bump mapping (jaxshade.reference.bump) plugged into the shading ---------------------------


def test_bump_normal_single_pixel_hand_value():
    # F(u) = sin(2π u) on an 8-column table; floor uv = ((x + 10)/20, (y + 10)/20), so
    # Pu = (20, 0, 0), Pv = (0, 20, 0), N = |Pu × Pv| ẑ = 400 ẑ; at the pixel centre x = 0,
    # (u, v) = (0.5, 0.5) is table column 4 exactly: Fu = (F5 − F3) / (2/8) = −4√2 per unit u
    # (times scale s); D = Fu (N × Pv)/|N| = −20 s Fu x̂; N' = normalize(400 ẑ − 20 s Fu x̂).
    w = 8
    table = np.tile(np.sin(2 * np.pi * np.arange(w) / w), (4, 1))
    s = 0.5
    mat = Material(albedo=np.full(3, 0.5), bump=Bump(table=table, scale=s))
    cam = Camera(np.array([0.0, 0.0, 5.0]), np.zeros(3), np.array([0.0, 1.0, 0.0]), 10.0, 1, 1)
    floor = Polygon(quad(-10, -10, 10, 10), uv=np.array([[0.0, 0], [1, 0], [1, 1], [0, 1]]))
    sun = DirectionalLight(np.array([-1.0, 0.0, -1.0]), 1.0)  # ω = (1, 0, 1)/√2
    scene = Scene("b", 0.0, 0.0, {"m": mat}, (SceneObject("f", "m", (floor,)),), (sun,), cam)
    img = render_fragments(scene, polygon_fragments(scene))
    fu = -4 * np.sqrt(2) * s
    n = np.array([-20 * fu, 0.0, 400.0])  # N + D, with N × Pv = 400 ẑ × 20 ŷ = −8000 x̂
    n /= np.linalg.norm(n)
    expected = 0.5 * max(0.0, n @ np.array([1.0, 0.0, 1.0]) / np.sqrt(2))
    np.testing.assert_allclose(img[0, 0], expected, rtol=1e-12)


# --- timing (printed, not asserted) ------------------------------------------------------------


@pytest.mark.parametrize("size", [64, pytest.param(256, marks=pytest.mark.long)])
def test_reference_render_time_cube(size, capsys):
    scene = load_scene(DATA / "cube-on-floor.json").with_size(size)
    topo = compute_topology(scene)
    t0 = time.perf_counter()
    img = render_reference(scene, topo)
    dt = time.perf_counter() - t0
    assert img.shape == (size, size, 3) and np.all(np.isfinite(img))
    with capsys.disabled():
        print(f"\n[reference] cube-on-floor {size}x{size}: {dt * 1e3:.1f} ms (topology given)")


def test_reference_path_shares_no_code_with_the_jax_path():
    # architecture: the cross-check proves nothing if the two paths share geometry/shading
    import ast

    root = Path(__file__).resolve().parent.parent
    forbidden = ("rendering", "fitting", "compilation")  # the JAX stages and their programs
    jax_libs = ("jax", "jaxlib", "equinox", "optimistix", "lineax")
    files = sorted((root / "jaxshade" / "reference").glob("*.py"))
    assert len(files) >= 5
    for path in files:
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):
                mod = node.module or ""
                absolute = mod.startswith("jaxshade.") and mod.split(".")[1] in forbidden
                parent = node.level >= 2 and mod.split(".")[0] in forbidden
                root_name = mod == "jaxshade" or (node.level >= 2 and not mod)
                assert not (absolute or parent), f"{path.name} imports {mod!r}"
                assert not root_name, f"{path.name} imports through the package root"
                assert mod.split(".")[0] not in jax_libs, f"{path.name} imports {mod!r}"
            elif isinstance(node, ast.Import):
                for alias in node.names:
                    top = alias.name.split(".")[0]
                    assert top not in jax_libs, f"{path.name} imports {alias.name}"
    oracle = ast.parse((root / "tests" / "oracle_raycast_image.py").read_text())
    mods = {n.module for n in ast.walk(oracle) if isinstance(n, ast.ImportFrom)}
    assert mods <= {"__future__", "jaxshade.scene", "jaxshade.scene.model"}, mods


def test_batched_pixel_coverage_is_one_polygons():
    """pixel_coverage_many gives each polygon's pixel_coverage, bit for bit: polygons inside,
    across and outside the image, with holes, empty, and thin."""
    from jaxshade.reference.coverage import pixel_coverage_many

    rng = np.random.default_rng(4)
    polys = [shapely.Polygon(), shapely.box(-5, -5, -1, -1), shapely.box(30, 2, 40, 9)]
    polys.append(shapely.box(2.2, 3.3, 11.7, 9.1).difference(shapely.box(4, 4, 6.5, 7)))
    polys.append(shapely.Polygon([(0.5, 0.5), (20.5, 0.7), (0.6, 0.6000001)]))
    for _ in range(40):
        c = rng.uniform(-4, 36, size=2)
        polys.append(shapely.Polygon(c + rng.uniform(0.1, 6, size=(1,)) *
                                     np.stack([np.cos(t := np.sort(rng.uniform(0, 6.28, 5))),
                                               np.sin(t)], axis=1)).convex_hull)
    many = pixel_coverage_many(polys, 32, 24)
    for p, got in zip(polys, many, strict=True):
        want = pixel_coverage(p, 32, 24)
        for a, b in ((got.rows, want.rows), (got.cols, want.cols), (got.values, want.values)):
            assert a.shape == b.shape and np.array_equal(a, b)
    assert sum(b.values.size for b in many) > 300


def test_pixel_coverage_in_threads_is_the_single_threaded_one(monkeypatch):
    """A large batch's GEOS tests run in threads, each on runs of whole polygons: the blocks
    equal one thread's bit for bit (threads forced here: the machine may have one core), and
    a list holding one polygon object twice stays in one thread (it is never prepared by
    two at once) with the same result."""
    import jaxshade.reference.coverage as cov

    rng = np.random.default_rng(7)
    polys = [shapely.Polygon(), shapely.box(-3, -3, 70, 50).difference(shapely.box(9, 9, 30, 20))]
    for _ in range(300):
        c = rng.uniform(-4, 68, size=2)
        t = np.sort(rng.uniform(0, 6.28, 7))
        r = rng.uniform(0.3, 9.0)
        polys.append(shapely.Polygon(c + r * np.stack([np.cos(t), np.sin(t)], axis=1)).convex_hull)
    monkeypatch.setattr(cov, "THREAD_MIN_SQUARES", 10**12)
    one = cov.pixel_coverage_many(polys, 64, 48)  # one thread
    monkeypatch.setattr(cov, "THREAD_MIN_SQUARES", 0)
    monkeypatch.setattr(cov, "_threads", lambda n: 3)
    runs = []
    real = cov._square_values
    monkeypatch.setattr(cov, "_square_values", lambda *a: runs.append(a[1].size) or real(*a))
    for batch, want in ((polys, one), (polys + polys[5:9], one + one[5:9])):
        runs.clear()
        got = cov.pixel_coverage_many(batch, 64, 48)
        for g, w in zip(got, want, strict=True):
            for a, b in ((g.rows, w.rows), (g.cols, w.cols), (g.values, w.values)):
                assert a.shape == b.shape and np.array_equal(a, b)
        # the first batch ran in many runs (at most 8 a thread, fewer where a large polygon
        # spans several equal shares); the one with repeats in a single run
        if batch is polys:
            assert 3 < len(runs) <= 3 * cov.SPANS_PER_THREAD, runs
        else:
            assert len(runs) == 1, runs
    assert sum(b.values.size for b in one) > 3000
