"""The exact clipper against the ray-casting oracle, conservation laws and its own contract."""

from __future__ import annotations

import functools
import glob
import os

import numpy as np
import pytest
import shapely
from builders import box, make_scene, quad

from jaxshade.scene.document import load_scene
from jaxshade.testing.visibility_oracle import oracle_check
from jaxshade.topology import (
    LIT,
    VISIBLE,
    VISLIT,
    compute_shadows,
    compute_topology,
    fragment_polygons,
    lit_areas,
    polygon_areas,
    recompute_vertices,
)

DATA = os.path.join(os.path.dirname(__file__), "..", "data")
SCENES = sorted(os.path.basename(p) for p in glob.glob(os.path.join(DATA, "*.json")))
SMALL = [s for s in SCENES if s not in ("site.json", "bump-sphere.json")]


@functools.cache
def _scene_topo(name: str):
    s = load_scene(os.path.join(DATA, name))
    return s, compute_topology(s)


@pytest.mark.parametrize("name", SMALL)
def test_oracle_data_scenes(name):
    s, topo = _scene_topo(name)
    checked, skipped = oracle_check(s, topo, 400)
    assert checked >= 300 * (len(s.lights) + 1) // 2
    assert skipped <= 0.05 * (checked + skipped)


@pytest.mark.long
@pytest.mark.parametrize("name", SCENES)
def test_oracle_data_scenes_many_points(name):
    s, topo = _scene_topo(name)
    checked, _ = oracle_check(s, topo, 12000, seed=1)
    assert checked >= 8000


def test_oracle_small_generated_site():
    from jaxshade.scene.generators import site_scene_with_polygons

    s = site_scene_with_polygons(100, seed=2)
    checked, _ = oracle_check(s, compute_topology(s), 1500, seed=3)
    assert checked >= 1000


@pytest.mark.long
def test_oracle_site_shadows():
    s = load_scene(os.path.join(DATA, "site.json"))
    topo = compute_shadows(s)
    checked, _ = oracle_check(s, topo, 20000, seed=3, camera=False)
    assert checked >= 15000


@pytest.mark.parametrize("name", SCENES)
def test_lit_at_most_area_and_recompute(name):
    s, topo = _scene_topo(name)
    la, pa = lit_areas(s, topo), polygon_areas(s)
    assert np.all(la >= -1e-12 * pa[:, None])
    assert np.all(la <= pa[:, None] * (1 + 1e-12))
    x = recompute_vertices(topo, s)
    # the clipper's snapped corners agree with the label geometry, scaled by conditioning
    err = np.linalg.norm(x - topo.vertex_snapped, axis=1)
    assert np.all(err <= 1e-9 * s.diagonal + 64 * topo.vertex_grid)
    assert np.median(err) <= 1e-9 * s.diagonal


def _floor_boxes():
    floor = quad((-4, -4, 0), (8, 0, 0), (0, 8, 0))
    return [
        [floor],
        box((-1, -1, 0), (0, 0.5, 1.5)),
        box((0.8, 0.2, 0.3), (1.6, 1.4, 0.9)),
        [quad((-2, 1, 2), (1.5, 0.3, 0.2), (0.2, 1.2, 0.1))],
    ]


def _proj_union_area(scene, d):
    d = np.asarray(d, float) / np.linalg.norm(d)
    a = np.array([1.0, 0, 0]) if abs(d[0]) < 0.9 else np.array([0, 1.0, 0])
    e1 = np.cross(d, a)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(d, e1)
    ps = []
    for _, _, p, _ in scene.flat_polygons():
        rr = [np.stack([r @ e1, r @ e2], 1) for r in p.rings]
        g = shapely.Polygon(rr[0], rr[1:])
        if g.area > 1e-14:
            ps.append(g)
    return shapely.union_all(ps).area


def test_conservation_directional():
    d = (-0.4, 0.3, -1.0)
    s = make_scene(_floor_boxes(), [("dir", d, 1.0)])
    topo = compute_shadows(s)
    la = lit_areas(s, topo)[:, 0]
    dn = np.asarray(d) / np.linalg.norm(d)
    cos = np.array(
        [
            abs(np.cross(p.vertices[1] - p.vertices[0], p.vertices[2] - p.vertices[0]) @ dn)
            / np.linalg.norm(np.cross(p.vertices[1] - p.vertices[0], p.vertices[2] - p.vertices[0]))
            for _, _, p, _ in s.flat_polygons()
        ]
    )
    total = float(la @ cos)
    ref = _proj_union_area(s, d)
    assert abs(total - ref) <= 1e-9 * ref, (total, ref)


def test_closed_box_faces_away_fully_shadowed():
    s = make_scene(
        [box((0, 0, 0), (1, 2, 3))], [("point", (3, -2, 5), 1.0), ("dir", (1, 0.5, -2), 1.0)]
    )
    topo = compute_shadows(s)
    la, pa = lit_areas(s, topo), polygon_areas(s)
    for k, lt in enumerate(s.lights):
        for i, (_, _, p, _) in enumerate(s.flat_polygons()):
            n = np.cross(p.vertices[1] - p.vertices[0], p.vertices[2] - p.vertices[0])
            toward = (lt.position - p.vertices[0]) @ n if k == 0 else -(lt.direction @ n)
            if toward < 0:
                assert la[i, k] == 0.0
            else:  # a convex solid's faces toward the light are fully lit
                assert abs(la[i, k] - pa[i]) <= 1e-12 * pa[i]


@pytest.mark.parametrize("k", [2, 8, 64])
def test_split_occluder_leaves_lit_areas(k):
    floor = quad((-4, -4, 0), (8, 0, 0), (0, 8, 0))
    whole = quad((-1, -1, 1), (2, 0, 0), (0.5, 2, 0.3))
    pieces = [quad((-1 + 2 * j / k, -1, 1), (2 / k, 0, 0), (0.5, 2, 0.3)) for j in range(k)]
    lights = [("point", (0.5, 0.3, 4.0), 1.0), ("dir", (0.3, -0.2, -1), 1.0)]
    a = lit_areas(s1 := make_scene([[floor], [whole]], lights), compute_shadows(s1))
    b = lit_areas(s2 := make_scene([[floor], pieces], lights), compute_shadows(s2))
    assert np.allclose(a[0], b[0], rtol=1e-9, atol=0)
    assert a[0, 0] < 64 - 1.0  # the occluder really casts a shadow


def test_recompute_follows_the_light():
    """Moving the light a little keeps the topology; recomputing the old labels at the new
    light reproduces a fresh clipper run at that light."""
    groups = _floor_boxes()
    s0 = make_scene(groups, [("point", (1.0, -0.5, 5.0), 1.0), ("dir", (-0.4, 0.3, -1), 1.0)])
    t0 = compute_topology(s0)
    newl = [np.array([1.0 + 1e-4, -0.5 - 2e-4, 5.0 + 1e-4]), np.array([-0.4001, 0.3, -1.0])]
    s1 = make_scene(groups, [("point", newl[0], 1.0), ("dir", newl[1], 1.0)])
    t1 = compute_topology(s1)
    assert t0.signature() == t1.signature()
    x = recompute_vertices(t0, s0, lights=newl)
    assert np.max(np.abs(x - t1.vertex_xyz)) <= 1e-12 * s0.diagonal
    moved = np.linalg.norm(x - t0.vertex_xyz, axis=1)
    assert np.max(moved) > 1e-6  # shadow vertices did move


def test_vislit_is_visible_and_lit():
    s, topo = _scene_topo("cube-on-floor.json")
    assert topo.select(VISIBLE).size > 0
    for k in range(len(s.lights)):
        for i in range(len(s.flat_polygons())):

            def area(kind, light, i=i):
                fs = [f for f in topo.select(kind, light) if topo.frag_polygon[f] == i]
                gs = []
                for f in fs:
                    r = fragment_polygons(topo, int(f))
                    n = np.cross(r[0][1] - r[0][0], r[0][2] - r[0][0])
                    ax = int(np.argmax(np.abs(n)))
                    keep = [c for c in range(3) if c != ax]
                    gs.append(shapely.Polygon(r[0][:, keep], [h[:, keep] for h in r[1:]]))
                return shapely.union_all(gs) if gs else shapely.Polygon()

            vl, v, lt = area(VISLIT, k), area(VISIBLE, -1), area(LIT, k)
            if vl.is_empty:
                continue
            ref = shapely.intersection(v, lt).area
            assert abs(vl.area - ref) <= 1e-6 * max(ref, 1e-300) + 1e-12
