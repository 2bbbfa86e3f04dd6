"""The hard-case catalogue: named scenes, each with the invariants it must keep at every stage.

Every builder returns a small :class:`~jaxshade.scene.Scene` (one light, a few polygons) so that
most cases land in the same padded size bucket and share one compilation per dtype. Closed-form
invariants (``inv_*``) are written from geometry, independently of the clipper. See
``README.md`` for the table of cases, what each stresses and why each tolerance is what it is.

To add a case: write ``def _my_case() -> Scene`` and append ``Case("my-case", _my_case,
"what it stresses")`` to ``CASES``; ``harness.check_case`` does the rest.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from builders import box, make_scene, poly, quad
from harness import Case

from jaxshade.scene.model import Bump, Material, Polygon, Scene
from jaxshade.topology import lit_areas, polygon_areas

FLOOR = quad((-4, -4, 0), (8, 0, 0), (0, 8, 0))
FLOOR_AREA = 64.0


# ----------------------------------------------------------------------------- invariants


def inv_floor_shadow_area(expected: float, rel: float = 1e-9, light: int = 0):
    """The floor (polygon 0) is in shadow over exactly ``expected`` (closed form)."""

    def check(scene, topo):
        shadow = polygon_areas(scene)[0] - lit_areas(scene, topo)[0, light]
        assert abs(shadow - expected) <= rel * abs(expected) + 1e-15, (
            f"floor shadow area {shadow!r}, closed form {expected!r}"
        )

    return check


def inv_lit_fraction(polys, fraction: float, light: int = 0):
    """Polygons ``polys`` have lit area = fraction x their area."""

    def check(scene, topo):
        la, pa = lit_areas(scene, topo)[:, light], polygon_areas(scene)
        for i in polys:
            assert abs(la[i] - fraction * pa[i]) <= 1e-12 * pa[i], (i, la[i], pa[i])

    return check


def inv_bump_lookup_at_edges(scene, topo):
    """JAX and reference bump lookups agree at u, v exactly 0 and 1 (and just inside them)."""
    from jaxshade.reference import bump as rbump
    from jaxshade.rendering import bump as jbump

    b = next(m.bump for m in scene.materials.values() if m.bump is not None)
    tiny = np.finfo(float).eps
    vals = np.array([0.0, 1.0, tiny, 1.0 - tiny, -tiny / 4])
    uv = np.stack(np.meshgrid(vals, vals), axis=-1).reshape(-1, 2)
    got = jbump.lookup(b.table, uv, repeat=b.repeat)
    want = rbump.lookup(b.table, uv, b.repeat, "bilinear")
    for name, g, w in zip(("F", "Fu", "Fv"), got, want, strict=True):
        g = np.asarray(g)
        assert np.all(np.isfinite(g)), name
        assert np.max(np.abs(g - w)) <= 1e-9 * (1 + np.max(np.abs(w))), (name, g, w)
    # periodic table: u = 0 and u = 1 are the same point of the table
    np.testing.assert_allclose(np.asarray(got[0])[0], np.asarray(got[0])[1], atol=1e-12)


def inv_bump_turns_normal_from_light(scene, topo):
    """Some floor points facing the light geometrically get n'·ω < 0 from the bumps."""
    from jaxshade.reference import bump as rbump

    b = scene.materials["b"].bump
    g = (np.arange(64) + 0.5) / 64
    uv = np.stack(np.meshgrid(g, g), axis=-1).reshape(-1, 2)
    x = np.concatenate([4 * uv - 2, np.zeros((len(uv), 1))], axis=1)  # u = (x + 2) / 4
    n = np.broadcast_to([0.0, 0, 16], x.shape)  # N = Pu x Pv, Pu = (4, 0, 0), Pv = (0, 4, 0)
    pu, pv = np.broadcast_to([4.0, 0, 0], x.shape), np.broadcast_to([0.0, 4, 0], x.shape)
    nb = rbump.bump_normal(b.table, uv, n, pu, pv, repeat=b.repeat, scale=b.scale,
                           mode=b.mode, interpolant="bilinear")  # fmt: skip
    w = scene.lights[0].position - x
    cos = np.sum(nb * w, axis=1) / np.linalg.norm(w, axis=1)
    assert np.min(cos) < -0.05 and np.max(cos) > 0.05, (np.min(cos), np.max(cos))


# ----------------------------------------------------------------------------- the scenes


def grazing() -> Scene:
    # a sun 1e-3 rad above the floor: a 0.5-high block casts a shadow 500 long (off the floor)
    a = 1e-3
    blk = quad((-1, -0.5, 0.0), (0, 1, 0), (0, 0, 0.5))
    return make_scene([[FLOOR], [blk]], [("dir", (np.cos(a), 0.0, -np.sin(a)), 1.0)])


def light_in_plane() -> Scene:
    # the point light lies in the wall's plane x = 0 (a kink: the wall's irradiance ∝ |Lx|
    # and its shadow's width ∝ |Lx| either side): its shadow planes through the wall's
    # edges degenerate; the wall lights nothing and casts nothing. The eye is off the plane
    # x = 0 (the default eye (0, -8, 5) lies in it: the wall would be seen edge-on, an event
    # of the camera's topology on top of the light's)
    wall = quad((0, -1, 0), (0, 2, 0), (0, 0, 2))
    return make_scene([[FLOOR], [wall]], [("point", (0.0, 3.0, 1.0), 4.0)], eye=(1.5, -8.0, 5.0))


def light_inside_box() -> Scene:
    faces = box((-1, -1, 0), (1, 1, 2), inward=True)
    return make_scene(
        [faces], [("point", (0.2, -0.1, 1.3), 2.0)], eye=(0.1, 0.2, 1.0), target=(0, 0, 0)
    )


def coplanar_seam() -> Scene:
    # two halves of an occluder share an edge whose vertices differ in the last bit
    e = np.nextafter(0.3, 1.0)
    left = poly([(-1, -1, 1), (0.3, -1, 1), (e, 1, 1), (-1, 1, 1)])
    right = poly([(np.nextafter(0.3, 0.0), -1, 1), (1.5, -1, 1), (1.5, 1, 1), (0.3, 1, 1)])
    return make_scene([[FLOOR], [left, right]], [("point", (0.2, 0.1, 6.0), 30.0)])


def t_junction() -> Scene:
    floor = poly([(-4, -4, 0), (0, -4, 0), (4, -4, 0), (4, 4, 0), (-4, 4, 0)])
    a = quad((-1, -1, 1), (2, 0, 0), (0, 1, 0))
    b = quad((-0.25, 0, 1), (0.5, 0, 0), (0, 1, 0))
    return make_scene([[floor], [a, b]], [("point", (0.3, -0.6, 5.0), 12.0)])


def coincident() -> Scene:
    q1 = quad((-1, -1, 1), (2, 0, 0), (0, 2, 0))
    q2 = quad((-1, -1, 1), (2, 0, 0), (0, 2, 0))
    return make_scene([[FLOOR], [q1], [q2]], [("point", (0.3, 0.2, 4.0), 9.0)])


def sliver() -> Scene:
    s = quad((-1, 0, 1), (2, 0, 0), (0, 2e-6, 0))  # aspect 1e-6
    return make_scene([[FLOOR], [s]], [("point", (0.3, 0.2, 3.0), 6.0)])


def near_parallel() -> Scene:
    # a needle occluder: two edges meeting at 2e-6 rad at its tip, so the shadow's tip vertex
    # is the intersection of the floor with two shadow planes 2e-6 rad apart (condition ~1e6)
    tip = np.array([1.5, 0.0, 1.0])
    needle = poly([(-1.5, -3e-6, 1.0), tuple(tip), (-1.5, 3e-6, 1.0)])
    other = quad((-1, 0.5, 0.8), (1.5, 0, 0), (0, 0.6, 0))
    return make_scene([[FLOOR], [needle, other]], [("point", (0.2, -0.4, 3.5), 9.0)])


def offset_1e6() -> Scene:
    # 1e6 offsets with 1 mm features: a 1e-3 square and a unit block far from the origin
    off = np.array([1e6, -1e6, 0.0])
    fl = quad(off + (-4, -4, 0), (8, 0, 0), (0, 8, 0))
    feat = quad(off + (1.5, 0.5, 0.5), (1e-3, 0, 0), (0, 1e-3, 0))
    blk = quad(off + (-1, -1, 1), (2, 0, 0), (0, 2, 0))
    return make_scene(
        [[fl], [feat, blk]], [("point", tuple(off + (0.5, 0.3, 4.0)), 9.0)],
        eye=tuple(off + (0.0, -8.0, 5.0)), target=tuple(off),
    )  # fmt: skip


def _scaled(scale: float) -> Scene:
    def q(o, a, b):
        return quad(scale * np.asarray(o, float), scale * np.asarray(a), scale * np.asarray(b))

    floor = q((-4, -4, 0), (8, 0, 0), (0, 8, 0))
    feat = q((0.5, 0.5, 0.5), (1e-3, 0, 0), (0, 1e-3, 0))  # the 1 mm feature at unit scale
    blk = q((-1, -1, 1), (1.2, 0, 0), (0, 1.2, 0))
    return make_scene(
        [[floor], [feat, blk]],
        [("point", tuple(scale * np.array([0.3, 0.2, 4.0])), 9.0 * scale**2)],
        eye=scale * np.array([0.0, -8.0, 5.0]),
        target=(0.0, 0.0, 0.0),
    )


def scale_1e_3() -> Scene:
    return _scaled(1e-3)


def scale_1e3() -> Scene:
    return _scaled(1e3)


def cyclic() -> Scene:
    # three sticks in a pinwheel, each lying over the next where they cross and under the
    # previous one: no depth order exists (seen from the camera and from the light), and no
    # two sticks touch. Stick k runs along d_k on the line n_k·p = R (tangent to a circle of
    # radius R, n_k 120° apart); sticks k and k+1 cross at t = +√3 R along stick k and
    # t = −√3 R along stick k+1, and each rises with slope S along its t, so at the crossing
    # stick k is 2√3 R S = 0.173 above stick k+1 (the crossing spans |Δt| ≤ 0.27 on each,
    # so the gap stays ≥ 0.173 − 2 × 0.27 S = 0.119 > 0). The phase 0.3 rad keeps every
    # edge off the symmetry plane x = 0 of the camera (an image edge exactly on a pixel
    # boundary is a kink of the pixel coverage).
    R, S, W, L, Z = 0.5, 0.1, 0.4, 1.6, 1.2
    sticks = []
    for k in range(3):
        phi = 0.3 + 2 * np.pi * k / 3
        n = np.array([np.cos(phi), np.sin(phi), 0.0])
        d = np.array([-np.sin(phi), np.cos(phi), 0.0])
        c = R * n + np.array([0, 0, Z])
        start = c - L * d - S * L * np.array([0, 0, 1.0]) + 0.5 * W * n
        # quad(o, a, b): normal a × b = 2L W (d × −n) = +z (faces the camera and the light)
        sticks.append(quad(start, 2 * L * d + 2 * S * L * np.array([0, 0, 1.0]), -W * n))
    return make_scene([[FLOOR], sticks], [("point", (0.2, 0.1, 4.0), 9.0)])


def interpenetration() -> Scene:
    a = quad((-1, -1, 0.5), (2, 0, 0), (0, 2, 0))
    b = quad((-0.5, 0, 0), (1, 0, 0), (0, 0, 1.5))  # pierces a along y = 0
    return make_scene([[FLOOR], [a], [b]], [("point", (0.3, -1.0, 3.0), 9.0)])


def occluder_64() -> Scene:
    # a 2 x 2 square at height 1 cut into 8 x 8 abutting pieces: 64 occluders, 224 shared edges
    pieces = [
        quad((-1 + 0.25 * i, -1 + 0.25 * j, 1.0), (0.25, 0, 0), (0, 0.25, 0))
        for i in range(8)
        for j in range(8)
    ]
    return make_scene([[FLOOR], pieces], [("dir", (0.15, 0.1, -1.0), 1.0)])


# the topology event: the shadow of the occluder's edge x = 0.5 (height 1) falls at
# x = 0.5 + (0.5 − Lx) / (Lz − 1) · 1 on the floor; the receiver (a raised tile) has a vertex
# at x = 1.0: with L = (0, 0, 2) the shadow edge passes exactly through that vertex. At the
# same light the tile vertex's own shadow on the base (x = 1.0 · 2.5 / 2 = 1.25) meets the
# occluder edge's shadow there (0.5 · 2.5 / 1 = 1.25); moving the light along x moves the two
# in opposite directions, so the base's shadowed area (a union) has a kink: event_kink
def shadow_edge_through_vertex() -> Scene:
    occ = quad((-0.5, -0.5, 1.0), (1.0, 0, 0), (0, 1.0, 0))
    tile = poly([(1.0, -2.0, 0.0), (2.5, -0.2, 0.0), (2.5, 2.0, 0.0), (1.0, 0.3, 0.0)])
    base = quad((-4, -4, -0.5), (8, 0, 0), (0, 8, 0))
    return make_scene([[base], [tile], [occ]], [("point", (0.0, 0.0, 2.0), 6.0)])


# ----------------------------------------------------------------------------- bump scenes


def _bump_scene(table, *, mode="blinn") -> Scene:
    """A uv-mapped floor (u, v = 0..1 over x, y in [-2, 2]) seen from above, bump-mapped.

    Every bump case uses scale 1 and repeat (1, 1) and puts its amplitude into the table
    (in mode "blinn" F enters only as scale × F): the bump parameters are static in the
    renderer's compilation key, so equal ones let the bump cases share one compilation.
    """
    fl = Polygon(
        vertices=np.array([[-2.0, -2, 0], [2, -2, 0], [2, 2, 0], [-2, 2, 0]]),
        uv=np.array([[0.0, 0], [1, 0], [1, 1], [0, 1]]),
    )
    blk = quad((-0.6, -0.4, 0.8), (0.8, 0, 0), (0, 0.6, 0))
    s = make_scene(
        [[fl], [blk]], [("point", (0.4, 0.3, 3.0), 9.0)], eye=(0.0, -0.5, 6.0),
        target=(0.0, 0.0, 0.0),
    )  # fmt: skip
    bump = Bump(table=np.asarray(table, float), repeat=(1.0, 1.0), scale=1.0, mode=mode)
    mats = {"m": s.materials["m"], "b": Material(albedo=np.array([0.7, 0.6, 0.5]), bump=bump)}
    objs = (dataclasses.replace(s.objects[0], material="b"), s.objects[1])
    return dataclasses.replace(s, materials=mats, objects=objs)


def bump_steps() -> Scene:
    # a step table: F jumps 0 -> 0.05 across columns and rows (discontinuous F), amplitude 0.05
    t = np.zeros((8, 8))
    t[:, 4:] = 1.0
    t[2:5, :] += 0.5
    return _bump_scene(0.05 * t)


def bump_flip() -> Scene:
    # amplitude (3) large enough that the perturbed normal turns away from the light (n'·ω < 0)
    r = np.random.default_rng(7)
    return _bump_scene(3.0 * r.random((8, 8)))


# the camera looks straight down from z = 8 with a pixel footprint of 2/7 on the floor, so the
# pixel centres lie at x, y = (j − 7.5) · 2/7 = odd multiples of 1/7. The floor (x, y in
# [-3, 3]) is mapped by u = (x + 1) / 2, v = (y + 1) / 2: u = 0 and u = 1 (x = -1, x = 1:
# pixel columns 4 and 11), likewise v, fall exactly on pixel centres (up to the rounding of
# the ray), and the lookups there hit the table's wrap seam; no other table grid line
# (u = k/8, x = k/4 − 1) meets a pixel centre (k/4 − 1 = odd/7 only for k = 0, 8).
def bump_uv_edges() -> Scene:
    r = np.random.default_rng(11)
    s = _bump_scene(0.1 * r.random((8, 8)))
    fl = Polygon(
        vertices=np.array([[-3.0, -3, 0], [3, -3, 0], [3, 3, 0], [-3, 3, 0]]),
        uv=np.array([[-1.0, -1.0], [2.0, -1.0], [2.0, 2.0], [-1.0, 2.0]]),
    )
    objs = (dataclasses.replace(s.objects[0], polygons=(fl,)), s.objects[1])
    cam = dataclasses.replace(
        s.camera, eye=np.array([0.0, 0.0, 8.0]), target=np.zeros(3), up=np.array([0.0, 1, 0]),
        fov_y_deg=float(2 * np.degrees(np.arctan(16 / 7 / 8))),
    )  # fmt: skip
    return dataclasses.replace(s, objects=objs, camera=cam)


# ----------------------------------------------------------------------------- the catalogue

CASES: tuple[Case, ...] = (
    Case("grazing", grazing, "sun 1e-3 rad above the floor: shadow planes nearly parallel to it",
         invariants=(inv_floor_shadow_area(5.0),)),  # fmt: skip
    Case("light-in-plane", light_in_plane, "point light in the wall's plane (degenerate planes)",
         invariants=(inv_lit_fraction([1], 0.0), inv_lit_fraction([0], 1.0)),
         fd="event", event_direction=(1.0, 0.0, 0.0), event_delta=1e-4, event_kink=True,
         exceptional="the light in a plane is a topology event: checks on each side"),  # fmt: skip
    Case("light-inside-box", light_inside_box, "point light and eye inside a closed box",
         invariants=(inv_lit_fraction(range(6), 1.0),)),  # fmt: skip
    Case("coplanar-seam", coplanar_seam, "coplanar seam; shared vertices differ in the last bit",
         invariants=(inv_floor_shadow_area(5.0 * (6 / 5) ** 2),)),  # fmt: skip
    Case("t-junction", t_junction, "collinear extra receiver vertex; occluders meeting in a T"),
    Case("coincident", coincident, "two identical polygons (coplanar tie-break)",
         invariants=(inv_lit_fraction([1, 2], 1.0),
                     inv_floor_shadow_area(4.0 * (4 / 3) ** 2))),  # fmt: skip
    Case("sliver", sliver, "occluder of aspect 1e-6"),
    Case("near-parallel", near_parallel, "needle tip: 3-plane system with planes 2e-6 rad apart"),
    Case("offset-1e6", offset_1e6, "1e6 offsets with 1 mm features", f32="spacing-bound",
         exceptional="float32: coordinates near 1e6 are spaced 0.0625 (~1/7 pixel here): "
                     "|f32 - f64| is bounded by harness.f32_spacing_bound, not 1e-3 (an "
                     "expected limitation)", fd_step=1e-5, fd_rtol=1e-4),  # fmt: skip
    Case("scale-1e-3", scale_1e_3, "whole scene scaled by 1e-3 (1 um features)"),
    Case("scale-1e3", scale_1e3, "whole scene scaled by 1e3"),
    Case("cyclic", cyclic, "three sticks in cyclic overlap (no depth order)", oracle_points=600),
    Case("interpenetration", interpenetration, "two polygons piercing each other",
         oracle_points=600),  # fmt: skip
    Case("occluder-64", occluder_64, "an occluder split into 64 abutting pieces",
         invariants=(inv_floor_shadow_area(4.0),), tags=("big",),
         fd_directions=2),  # fmt: skip  # a clipper run costs 0.25 s here: 8 per FD, not 12
    Case("shadow-edge-through-vertex", shadow_edge_through_vertex,
         "a shadow edge exactly through a receiver vertex (a topology event)",
         fd="event", event_direction=(1.0, 0.0, 0.0), event_kink=True,
         exceptional="on a topology event: checks on each side, not a central FD"),  # fmt: skip
    Case("bump-steps", bump_steps, "bump table with steps (discontinuous F)"),
    Case("bump-flip", bump_flip, "bump amplitude large enough to turn normals from the light",
         invariants=(inv_bump_turns_normal_from_light,)),  # fmt: skip
    Case("bump-uv-edges", bump_uv_edges, "bump lookups at u, v exactly 0 and 1 (wrap seam)",
         invariants=(inv_bump_lookup_at_edges,), nonsmooth=("eye",),
         exceptional="pixel centres on the seam u, v = 0, 1 are kinks of the bilinear F in "
                     "the eye: one-sided FDs bracket the gradient there"),  # fmt: skip
)

BY_NAME = {c.name: c for c in CASES}
