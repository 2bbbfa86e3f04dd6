"""Hypothesis-generated scenes: boxes and tilted quads over a floor, random lights.

The default run tries 100 scenes (a few seconds). A campaign:
``JAXSHADE_FUZZ_EXAMPLES=2000 .venv/bin/pytest tests/test_topology_fuzz.py -q`` (it takes
minutes; the count is read at import time).
Each scene that a campaign found broken is kept below as a named regression test.
"""

from __future__ import annotations

import os

import numpy as np
from builders import box, make_scene, quad
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from jaxshade.testing.visibility_oracle import oracle_check
from jaxshade.topology import compute_topology, lit_areas, polygon_areas

coord = st.floats(-2.0, 2.0, allow_nan=False)
size = st.floats(0.1, 1.5, allow_nan=False)
EXAMPLES = int(os.environ.get("JAXSHADE_FUZZ_EXAMPLES", "100"))
FLOOR = quad((-4, -4, 0), (8, 0, 0), (0, 8, 0))


@st.composite
def scenes(draw):
    groups = [[FLOOR]]
    for _ in range(draw(st.integers(1, 3))):
        x, y, z = draw(coord), draw(coord), draw(st.floats(0.0, 1.0))
        groups.append(box((x, y, z), (x + draw(size), y + draw(size), z + draw(size))))
    for _ in range(draw(st.integers(0, 2))):
        o = (draw(coord), draw(coord), draw(st.floats(0.2, 2.0)))
        a = (draw(size), draw(st.floats(-0.5, 0.5)), draw(st.floats(-0.5, 0.5)))
        b = (draw(st.floats(-0.5, 0.5)), draw(size), draw(st.floats(-0.5, 0.5)))
        if np.linalg.norm(np.cross(a, b)) > 1e-3:
            groups.append([quad(o, a, b)])
    lights = []
    if draw(st.booleans()):
        lights.append(("point", (draw(coord), draw(coord), draw(st.floats(2.5, 6.0))), 1.0))
    lights.append(("dir", (draw(st.floats(-1, 1)), draw(st.floats(-1, 1)), -1.0), 1.0))
    return make_scene(groups, lights)


def _check_scene(scene, n_points=60):
    import shapely

    topo = compute_topology(scene)
    la, pa = lit_areas(scene, topo), polygon_areas(scene)
    assert np.all(la <= pa[:, None] * (1 + 1e-12)) and np.all(la >= -1e-12 * pa[:, None])
    for f in range(topo.n_fragments):
        rings = [topo.vertex_snapped[r] for r in topo.rings_of(f)]
        n = np.cross(rings[0][1] - rings[0][0], rings[0][2] - rings[0][0])
        keep = [c for c in range(3) if c != int(np.argmax(np.abs(n)))]
        g = shapely.Polygon(rings[0][:, keep], [h[:, keep] for h in rings[1:]])
        assert g.is_valid or g.buffer(0).area == shapely.Polygon(rings[0][:, keep]).area
    oracle_check(scene, topo, n_points)
    return topo


@settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow],
          phases=[Phase.explicit, Phase.reuse, Phase.generate, Phase.shrink])
@given(scenes())
def test_random_scenes(scene):
    _check_scene(scene)


# ---------------------------------------------------------------- minimal scenes found by fuzzing


def test_regression_eye_grazes_a_wall():
    # the eye (x = 0) is 1e-9 off the plane of the box's -x wall: projecting from it amplified
    # round-off by ~1e10 (an output edge 4e-7 off every candidate line). Now: grazed, not seen.
    s = make_scene([[FLOOR], box((1e-9, 0, 0), (1 + 1e-9, 1, 1))], [("dir", (0, 0, -1.0), 1.0)])
    topo = _check_scene(s, 300)
    assert not np.any(topo.frag_polygon[topo.select(1)] == 5)  # the -x wall (VISIBLE = 1)


def test_regression_sun_just_above_grazing():
    # sun 1.2e-7 rad off the -x wall's plane (above GRAZING): the floor's cut on the wall's
    # plane must project onto itself exactly, not 2 grid units off
    s = make_scene(
        [[FLOOR], box((0.51057479072578082, -1.6324110486378327, 8.9581295764300661e-39),
                      (0.65579936500631086, -0.84992190355528596, 0.5105747907257808))],
        [("dir", (1.1920929e-07, 1.05530511e-01, -1.0), 1.0)],
    )
    _check_scene(s, 300)


def test_regression_needle_frustum_region():
    # the same sun on a box floating over the floor: the frustum through the wall's box is a
    # needle in the floor's plane, on which GEOS's overlay asserted ("unable to determine
    # overlay result geometry dimension")
    s = make_scene(
        [[FLOOR], box((-1.1850153620861945, 0.8102551703607097, 0.43864874993200187),
                      (-0.08501536208619442, 1.681781453701791, 1.8793191486215246))],
        [("dir", (1.1920929e-07, 0.1, -1.0), 1.0)],
    )
    _check_scene(s, 300)


def test_regression_subnormal_edge_on_wall():
    # a wall at x = -1.1e-308 contains the eye (x = 0): its "shadow" was a zero-area sliver with
    # subnormal coordinates, and GEOS's snap-rounded union of it dropped two corners of a
    # neighbour's shadow (and warned "divide by zero")
    t = -1.1125369292536007e-308
    s = make_scene(
        [[FLOOR], box((t, t, 0.091488038520583195), (1.177908718951127, 1.2946649967758574,
                                                     0.74763567532439301)),
         box((-0.00457897606385638, -0.00457897606385638, 0.7661725184256378),
             (0.32279449454954035, 1.3663673999199444, 1.1939534892795396))],
        [("dir", (0.605237, 0.1, -1.0), 1.0)],
    )
    _check_scene(s, 300)


def test_regression_shadow_edge_a_grid_step_from_a_receiver_edge():
    # the shadow of a quad's edge at y = 1e-9 falls parallel to, and 4 grid units from, the
    # box top's edge at y = 1.4e-238: the sub-grid step between them made a "vertex between
    # parallel lines"; the two runs are now merged
    s = make_scene(
        [[FLOOR], box((1e-9, 1.3938758138075126e-238, 1.1125369292536007e-308),
                      (0.59397568015091395, 0.89108070226956537, 0.1)),
         [quad((0.6278733025941734, 1e-9, 0.49592532064477179), (1.0, 0.0, 0.0),
               (0.0, 0.83002823586608343, -0.22586322580773704))]],
        [("dir", (-3.98735600e-01, 8.16789169e-19, -1.0), 1.0)],
    )
    _check_scene(s, 300)


# A sun 4e-8 off two walls' planes (grazed: they cast nothing) lays the shadow lines of the
# boxes' other edges a few grid units apart at angles of 6e-8, joined by real steps shorter
# than the labeller's short-edge length (found 2026-12-21). The junctions between such nearly
# parallel runs are now the two corners of the step (labels._step_through), and such runs are
# no longer merged as a sub-grid step (labels._real_step).


def test_regression_near_grazing_sun_vislit_labels_do_not_match():
    s = make_scene([[FLOOR], box((0, 0, 0), (1, 1, 1)), box((0, 2, 0.25), (1, 3, 1.25))],
                   [("dir", (-5.960464477539063e-08, 1.0, -1.0), 1.0)])
    _check_scene(s, 300)


def test_regression_near_grazing_sun_vislit_vertex_between_parallel_lines():
    s = make_scene([[FLOOR], box((0, 0, 0), (1, 1, 1)),
                    box((0, 2, 0.265625), (1, 3, 0.453125))],
                   [("dir", (-5.960464477539063e-08, -1.0, -1.0), 1.0)])
    _check_scene(s, 300)


def test_regression_three_shadow_lines_meet_and_a_short_step_turns_the_ring():
    # a sun 3e-8 off the x walls' planes: three shadow lines on the floor meet at one point,
    # and the lit ring leaves it along the middle one (1.2e-5 long, at |sin| 2e-3 to the
    # next) and turns onto the last across a step of 6 grid units on a fourth line; the
    # junction was the first and last lines' corner at the mean position, 6e-6 from it
    # (found by a grazing-sun search, 2026-12-21, seed 1 case 258)
    s = make_scene([[FLOOR], box((1.0, -0.75, 0), (1.25, -0.375, 0.8125)),
                    box((-0.625, 0.5, 0.25), (-0.125, 1.5, 1.25)),
                    box((-0.75, -0.375, 0), (-0.625, 0.625, 0.3125))],
                   [("dir", (-2.9802322387695312e-08, 1.52587890625e-05, -1.0), 1.0)])
    _check_scene(s, 300)


# Guards for a fix of the two above: calling lines parallel up to |sin| < 1e-6 (instead of
# 1e-9) labels both of those scenes, but breaks these two, which hypothesis found at once
# (a box 1e-7 off the floor's grid lines under an overhead sun; a point light 1e-7 off the
# plane y = 0 of a box's wall): merged runs then pick a line 1.5e-7 from the vertex.


def test_guard_box_a_hair_off_the_axis_under_an_overhead_sun():
    s = make_scene([[FLOOR], box((1e-07, 0, 0), (1.0000001, 1, 1))],
                   [("dir", (0.0, 0.0, -1.0), 1.0)])
    _check_scene(s, 300)


def test_guard_point_light_a_hair_off_a_wall_plane():
    s = make_scene([[FLOOR], box((1, 0, 1), (2, 1, 2)), [quad((0, 0, 1), (1, 0, 0), (0, 1, 0))]],
                   [("point", (0.0, 1e-07, 3.0), 1.0), ("dir", (0.0, 0.0, -1.0), 1.0)])
    _check_scene(s, 300)
