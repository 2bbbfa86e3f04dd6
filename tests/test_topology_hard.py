"""Hard cases for the exact clipper, one test each; every one is also checked by the oracle and
by recomputing its vertices from the labels."""

from __future__ import annotations

import numpy as np
import pytest
from builders import box, make_scene, poly, quad

from jaxshade.testing.visibility_oracle import oracle_check
from jaxshade.topology import compute_shadows, compute_topology, lit_areas, polygon_areas

FLOOR = quad((-4, -4, 0), (8, 0, 0), (0, 8, 0))


def _check(scene, n=300, camera=False):
    topo = compute_topology(scene) if camera else compute_shadows(scene)
    checked, _ = oracle_check(scene, topo, n, camera=camera)
    assert checked > 0
    la, pa = lit_areas(scene, topo), polygon_areas(scene)
    assert np.all(la <= pa[:, None] * (1 + 1e-12)) and np.all(la >= -1e-12 * pa[:, None])
    err = np.linalg.norm(topo.vertex_xyz - topo.vertex_snapped, axis=1)
    assert np.all(err <= 1e-9 * scene.diagonal + 64 * topo.vertex_grid)
    return topo, la


def _square_shadow(lit, floor_area=64.0):
    return floor_area - lit


def test_grazing_light():
    # sun 1e-6 rad above the floor's plane: a 1e-6-high slab casts a shadow about 1 long
    a = 1e-6
    d = (np.cos(a), 0.0, -np.sin(a))
    blk = quad((-1, -0.5, 1e-6), (0, 1, 0), (0, 0, 1e-6))  # faces -x, toward the light
    s = make_scene([[FLOOR], [blk]], [("dir", d, 1.0)])
    _, la = _check(s)
    shadow = 64.0 - la[0, 0]
    # shadow from x = -1 to -1 + 1e-6 / tan(a), width 1 (an independent closed form)
    assert shadow == pytest.approx(1e-6 / np.tan(a), rel=1e-6)


def test_point_light_in_polygon_plane():
    wall = quad((0, -1, 0), (0, 2, 0), (0, 0, 2))  # plane x = 0
    s = make_scene([[FLOOR], [wall]], [("point", (0.0, 3.0, 1.0), 1.0)])
    _, la = _check(s)
    assert la[1, 0] == 0.0  # grazing: lights nothing
    assert la[0, 0] == pytest.approx(64.0, rel=1e-12)  # an edge-on wall casts nothing


def test_coplanar_seam_last_bit():
    # two halves of an occluder share an edge whose vertices differ in the last bit
    e = np.nextafter(0.3, 1.0)
    left = poly([(-1, -1, 1), (0.3, -1, 1), (e, 1, 1), (-1, 1, 1)])
    right = poly([(np.nextafter(0.3, 0.0), -1, 1), (1.5, -1, 1), (1.5, 1, 1), (0.3, 1, 1)])
    whole = quad((-1, -1, 1), (2.5, 0, 0), (0, 2, 0))
    lights = [("point", (0.2, 0.1, 3.0), 1.0), ("dir", (0.2, 0.1, -1.0), 1.0)]
    s2 = make_scene([[FLOOR], [left, right]], lights)
    s1 = make_scene([[FLOOR], [whole]], lights)
    _, la2 = _check(s2)
    _, la1 = _check(s1)
    assert np.allclose(la2[0], la1[0], rtol=1e-9, atol=0)


def test_t_junction():
    # a receiver whose edge carries an extra (collinear) vertex, and occluders meeting in a T
    floor = poly([(-4, -4, 0), (0, -4, 0), (4, -4, 0), (4, 4, 0), (-4, 4, 0)])
    a = quad((-1, -1, 1), (2, 0, 0), (0, 1, 0))
    b = quad((-0.25, 0, 1), (0.5, 0, 0), (0, 1, 0))
    s = make_scene([[floor], [a, b]], [("dir", (0.1, 0.2, -1.0), 1.0)])
    _, la = _check(s)
    # the union of the occluders projects to area 2 + 0.5 (closed form)
    assert 64.0 - la[0, 0] == pytest.approx(2.5, rel=1e-9)


def test_coincident_polygons():
    q1 = quad((-1, -1, 1), (2, 0, 0), (0, 2, 0))
    q2 = quad((-1, -1, 1), (2, 0, 0), (0, 2, 0))
    s = make_scene([[FLOOR], [q1], [q2]], [("point", (0.3, 0.2, 4.0), 1.0)])
    _, la = _check(s)
    assert la[1, 0] == pytest.approx(4.0, rel=1e-12) and la[2, 0] == pytest.approx(4.0, rel=1e-12)
    # shadow of a 2x2 square at height 1 from height 4: scaled by 4/3
    assert 64.0 - la[0, 0] == pytest.approx(4.0 * (4 / 3) ** 2, rel=1e-9)


def test_sliver():
    sl = quad((-1, 0, 1), (2, 0, 0), (0, 2e-6, 0))  # aspect 1e-6
    s = make_scene([[FLOOR], [sl]], [("dir", (0.0, 0.0, -1.0), 1.0)])
    _, la = _check(s)
    assert 64.0 - la[0, 0] == pytest.approx(4e-6, rel=1e-6)


@pytest.mark.parametrize("offset,scale", [(1e6, 1.0), (0.0, 1e-3), (0.0, 1e3)])
def test_offsets_and_scales(offset, scale):
    o = np.array([offset, -offset, 0.5 * offset])

    def q(a, b, c):
        return quad(o + scale * np.asarray(a), scale * np.asarray(b), scale * np.asarray(c))

    floor = q((-2, -2, 0), (4, 0, 0), (0, 4, 0))
    feat = q((0, 0, 0.5), (1e-3, 0, 0), (0, 1e-3, 0))  # a 1 mm feature at unit scale
    big = q((-1, -1, 1), (0.5, 0, 0), (0, 0.5, 0))
    s = make_scene(
        [[floor], [feat, big]],
        [("dir", (0.0, 0.0, -1.0), 1.0)],
        eye=o + scale * np.array([0, -6, 4]),
        target=o,
    )
    _, la = _check(s)
    expect = scale**2 * (16.0 - 0.25 - 1e-6)
    assert la[0, 0] == pytest.approx(expect, rel=1e-9)


def test_point_light_very_close_to_occluder():
    occ = quad((-0.5, -0.5, 1.0), (1, 0, 0), (0, 1, 0))
    s = make_scene([[FLOOR], [occ]], [("point", (0.0, 0.0, 1.0 + 1e-6), 1.0)])
    _, la = _check(s)
    assert la[0, 0] == pytest.approx(0.0, abs=1e-9)  # the shadow covers the whole floor


def test_occluder_partly_behind_receiver_plane():
    occ = quad((-1, 0, -1), (2, 0, 0), (0, 0.5, 2))  # crosses z = 0 along y = 0.25
    s = make_scene([[FLOOR], [occ]], [("dir", (0.0, 0.3, -1.0), 1.0)])
    _, la = _check(s)
    # the part above z = 0 (y 0.25..0.5, z 0..1) projects to y in [0.25, 0.8]: area 2 * 0.55
    assert 64.0 - la[0, 0] == pytest.approx(2 * 0.55, rel=1e-9)


def test_point_light_inside_closed_box():
    faces = box((-1, -1, 0), (1, 1, 2), inward=True)
    s = make_scene(
        [faces], [("point", (0.2, -0.1, 1.3), 1.0)], eye=(0.1, 0.2, 1.0), target=(0, 0, 0)
    )
    topo, la = _check(s, camera=True)
    pa = polygon_areas(s)
    assert np.allclose(la[:, 0], pa, rtol=1e-12)  # every inner face fully lit


def test_cyclic_overlap():
    # three sticks each over the next: no depth order exists
    sticks = [
        quad((-1.5, -0.2, 1.0), (3, 0, 0.3), (0, 0.4, 0)),
        quad((-0.2, -1.5, 1.3), (0, 3, -0.3), (0.4, 0, 0)),
        quad((-1.0, -1.0, 1.15), (2, 2, 0), (-0.3, 0.3, 0)),
    ]
    s = make_scene(
        [[FLOOR], sticks], [("dir", (0.05, 0.1, -1.0), 1.0), ("point", (0.2, 0.1, 4.0), 1.0)]
    )
    _check(s, n=600, camera=True)


def test_interpenetration():
    a = quad((-1, -1, 0.5), (2, 0, 0), (0, 2, 0))
    b = quad((-0.5, 0, 0), (1, 0, 0), (0, 0, 1.5))  # pierces a along y = 0
    s = make_scene(
        [[FLOOR], [a], [b]], [("dir", (0.1, 0.4, -1.0), 1.0), ("point", (0.3, -1.0, 3.0), 1.0)]
    )
    _check(s, n=600, camera=True)


def test_concave_occluder_with_hole():
    outer = [(-1, -1, 1), (1, -1, 1), (1, 1, 1), (0, 0.2, 1), (-1, 1, 1)]
    hole = [(-0.5, -0.5, 1), (-0.5, -0.1, 1), (0.5, -0.1, 1), (0.5, -0.5, 1)]
    occ = poly(outer, [hole])
    s = make_scene([[FLOOR], [occ]], [("dir", (0.0, 0.0, -1.0), 1.0)])
    _, la = _check(s)
    area = 4.0 - 0.8 - 0.4  # square minus the notch triangle minus the hole
    assert 64.0 - la[0, 0] == pytest.approx(area, rel=1e-9)


def test_two_lights_overlapping_shadows():
    occ = quad((-0.5, -0.5, 1), (1, 0, 0), (0, 1, 0))
    s = make_scene([[FLOOR], [occ]], [("dir", (0.2, 0, -1), 1.0), ("dir", (-0.2, 0, -1), 1.0)])
    topo, la = _check(s)
    assert 64.0 - la[0, 0] == pytest.approx(1.0, rel=1e-9)
    assert 64.0 - la[0, 1] == pytest.approx(1.0, rel=1e-9)
