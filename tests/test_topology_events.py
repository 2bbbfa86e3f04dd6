"""Topology events (jaxshade.topology.events) and the two one-sided derivatives at them.

Every derivative ``lit_area_derivatives`` returns is checked against one-sided finite
differences of the reference path: the numpy clipper run from scratch on the numpy-moved
scene (``Scene.with_motion``), its exact lit areas (``jaxshade.topology.lit_areas``), at
steps h and 2h on each side (Richardson: O(h²)). An entry without an event must equal both
one-sided differences; an entry the result marks one-sided must have left = the difference
from below and right = the one from above. Expected values are never taken from the JAX path.
"""

from __future__ import annotations

import dataclasses
import json
import warnings

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest

from jaxshade.cli import main
from jaxshade.rendering.lit_area import MOTION_AXES, LitAreas, lit_area_derivatives
from jaxshade.rendering.params import params_from_scene
from jaxshade.scene.document import save_scene
from jaxshade.scene.generators import box, floor, make_scene
from jaxshade.scene.model import DirectionalLight, Material, PointLight, Polygon, SceneObject
from jaxshade.topology import compute_shadows, lit_areas
from jaxshade.topology.events import TopologyEventWarning, detect_events

MATS = {"floor": Material(albedo=np.full(3, 0.8)), "box": Material(albedo=np.full(3, 0.5))}
SUN = DirectionalLight(np.array([0.6, 0.3, -1.0]), 1.0)
# finite-difference step, scene units / radians: ~100 × the clipper's tolerance (1e-9 × the
# diagonal, ~1e-8 here), below which it resolves a sliver of the other side only in part
H = 1e-6
RTOL = 1e-6


def scene_of(objects, light=SUN):
    return make_scene("events", objects, MATS, [light], width=16, height=16)


def resting_box(cx: float):
    """A unit cube resting on a 6 × 6 floor at x = cx (2.3: its shadow runs off the +x edge)."""
    return scene_of([floor(6.0), box((cx, 0.0, 0.5), 1.0, name="box")])


def box_on_wall():
    """A cube floating beside a wall (x = 1, facing −x), its +x face flush with it; the sun
    travels toward the wall."""
    wall = Polygon(vertices=np.array([[1.0, -3.0, 0.0], [1.0, -3.0, 3.0], [1.0, 3.0, 3.0],
                                      [1.0, 3.0, 0.0]]))  # fmt: skip
    light = DirectionalLight(np.array([1.0, 0.3, -0.4]), 1.0)
    return scene_of([SceneObject("wall", "floor", (wall,)),
                     box((0.5, 0.0, 1.5), 1.0, name="box")], light)  # fmt: skip


def flush_overhang():
    """A wall (y = 0, facing −y) and a horizontal two-sided plate whose back edge lies on it."""
    wall = Polygon(vertices=np.array([[-2.0, 0.0, 0.0], [2.0, 0.0, 0.0], [2.0, 0.0, 3.0],
                                      [-2.0, 0.0, 3.0]]))  # fmt: skip
    plate = Polygon(vertices=np.array([[-1.0, 0.0, 2.0], [1.0, 0.0, 2.0], [1.0, -0.5, 2.0],
                                       [-1.0, -0.5, 2.0]]), two_sided=True)  # fmt: skip
    e = np.deg2rad(50.0)
    light = DirectionalLight(np.array([0.2, np.cos(e), -np.sin(e)]), 1.0)
    return scene_of([SceneObject("wall", "floor", (wall,)),
                     SceneObject("overhang", "box", (plate,))], light)  # fmt: skip


def shadow_through_corner():
    """A floating box (top at z = 2) whose shadow edge — that of its top +y edge — runs
    exactly through the corner of a diamond tile lying just above the floor (z = 0.01)."""
    y0 = 0.5 + 0.2 * (2.0 - 0.01)  # the top +y edge's shadow line at the tile's height
    tile = Polygon(vertices=np.array([[1.8, y0, 0.01], [2.3, y0 + 0.5, 0.01],
                                      [1.8, y0 + 1.0, 0.01], [1.3, y0 + 0.5, 0.01]]))  # fmt: skip
    light = DirectionalLight(np.array([0.5, 0.2, -1.0]), 1.0)
    return scene_of([floor(8.0), SceneObject("tile", "floor", (tile,)),
                     box((0.75, 0.0, 1.5), (1.5, 1.0, 1.0), name="box")], light)  # fmt: skip


def plate(name: str, x0: float, x1: float, y0: float, y1: float, z: float) -> SceneObject:
    """A horizontal one-sided square [x0, x1] × [y0, y1] at height z, facing up."""
    return SceneObject(name, "box", (Polygon(vertices=np.array(
        [[x0, y0, z], [x1, y0, z], [x1, y1, z], [x0, y1, z]])),))  # fmt: skip


def shadows_crossing_on_an_edge(light="sun", dx: float = 0.0):
    """Two plates (z = 3 and 2) whose shadow edges — a's +x edge, b's +y edge — cross
    exactly at X = (0.3, 0.2) on the long edge of a triangular tile (z = 0.01) whose
    vertices avoid both shadow lines; ``dx`` moves a's edge off the crossing."""
    x = np.array([0.3, 0.2, 0.01])
    if light == "sun":
        lt = DirectionalLight(np.array([0.3, -0.2, -1.0]), 1.0)
        up = lambda z: x + (z - x[2]) * np.array([-0.3, 0.2, 1.0])  # noqa: E731
    else:
        lt = PointLight(np.array([1.0, -1.0, 8.0]), 50.0)
        up = lambda z: x + (z - x[2]) / (8.0 - x[2]) * (lt.position - x)  # noqa: E731
    pa, pb = up(3.0), up(2.0)  # the light's ray from X at the plates' heights
    tile = Polygon(vertices=np.array([[-0.3, -0.15, 0.01], [0.9, 0.55, 0.01],
                                      [-0.3, 1.0, 0.01]]))  # fmt: skip
    a = plate("a", pa[0] - 1.0, pa[0] + dx, pa[1] - 0.6, pa[1] + 0.7, 3.0)
    b = plate("b", pb[0] - 0.8, pb[0] + 0.7, pb[1] - 1.0, pb[1], 2.0)
    return scene_of([floor(6.0), SceneObject("tile", "floor", (tile,)), a, b], lt)


def reference_lit(scene, obj: int, x: np.ndarray) -> np.ndarray:
    """The reference path's lit areas (N, K) with object ``obj`` moved by x = (t, w)."""
    moved = scene.with_motion(obj, translation=x[:3], rotation=x[3:])
    return lit_areas(moved, compute_shadows(moved))


def one_sided_differences(scene, obj: int) -> tuple[np.ndarray, np.ndarray]:
    """(from below, from above) (N, K, 6): Richardson one-sided differences of the reference
    lit areas along each motion component of object ``obj``."""
    f0 = reference_lit(scene, obj, np.zeros(6))
    below, above = [], []
    for a in range(6):
        e = np.zeros(6)
        e[a] = H
        up1, up2 = reference_lit(scene, obj, e), reference_lit(scene, obj, 2 * e)
        dn1, dn2 = reference_lit(scene, obj, -e), reference_lit(scene, obj, -2 * e)
        above.append((4 * up1 - up2 - 3 * f0) / (2 * H))
        below.append(-(4 * dn1 - dn2 - 3 * f0) / (2 * H))
    return np.stack(below, axis=-1), np.stack(above, axis=-1)


def check_against_reference(scene, name: str):
    """Every derivative w.r.t. object ``name``'s motion: the derivative where no event makes
    it one-sided, both sides where one does (against the reference's differences). Returns
    the result."""
    res = lit_area_derivatives(scene, obj=name)
    oi = [o.name for o in scene.objects].index(name)
    below, above = one_sided_differences(scene, oi)
    sided = {(e.polygon, e.light, MOTION_AXES.index(e.axis)): e for e in res.one_sided
             if e.wrt == "object"}  # fmt: skip
    for g, k, a in np.ndindex(*below.shape):
        lo, hi = below[g, k, a], above[g, k, a]
        if (g, k, a) in sided:
            e = sided[(g, k, a)]
            assert abs(e.left - lo) <= RTOL * max(1.0, abs(lo)), (g, k, a, e, lo)
            assert abs(e.right - hi) <= RTOL * max(1.0, abs(hi)), (g, k, a, e, hi)
            assert abs(lo - hi) > 1e-4  # a real kink, not round-off
        else:
            d = res.d_object[g, k, a]
            assert abs(d - lo) <= RTOL * max(1.0, abs(lo)), (g, k, a, d, lo, hi)
            assert abs(d - hi) <= RTOL * max(1.0, abs(hi)), (g, k, a, d, lo, hi)
    return res


def test_resting_box_in_the_middle_gets_both_sides():
    res = check_against_reference(resting_box(0.0), "box")
    assert res.on_event and [e.kind for e in res.events] == ["contact"]
    assert res.events[0].objects == ("box", "floor") and 0 in res.events[0].polygons
    tz = {e.polygon: e for e in res.one_sided if e.axis == "tz"}
    # raising keeps the floor's shadow (0), sinking shortens it: −0.9 (the 1 × 0.6 × 1.5 ...)
    assert abs(tz[0].right) < 1e-9 and abs(tz[0].left + 0.9) < 1e-6
    assert tz[0].plain_side == "right"
    assert {e.axis for e in res.one_sided} == {"tz", "rx", "ry"}  # sliding and spinning: smooth


@pytest.mark.slow
def test_resting_box_near_the_floor_edge_gets_both_sides():
    res = check_against_reference(resting_box(2.3), "box")
    tz = {e.polygon: e for e in res.one_sided if e.axis == "tz"}
    assert abs(tz[0].right - 0.72) < 1e-6 and abs(tz[0].left + 0.18) < 1e-6


@pytest.mark.slow
def test_box_touching_a_wall_gets_both_sides():
    res = check_against_reference(box_on_wall(), "box")
    assert [(e.kind, e.objects) for e in res.events] == [("contact", ("box", "wall"))]
    assert any(e.axis == "tx" and e.polygon == 0 for e in res.one_sided)


@pytest.mark.slow
def test_overhang_flush_with_its_wall_gets_both_sides():
    res = check_against_reference(flush_overhang(), "overhang")
    assert [(e.kind, e.objects) for e in res.events] == [("contact", ("overhang", "wall"))]
    ty = {e.polygon: e for e in res.one_sided if e.axis == "ty"}
    # pushed into the wall (+y) the plate's part behind it is cut: the wall's shadow shrinks
    assert ty[0].right > 0.1 and abs(ty[0].left) < 1e-9


@pytest.mark.slow
def test_shadow_edge_through_a_receiver_corner_is_named_and_first_order_smooth():
    res = check_against_reference(shadow_through_corner(), "box")
    assert [(e.kind, e.objects) for e in res.events] == [
        ("shadow-through-vertex", ("tile", "box"))]
    assert not res.events[0].kink
    assert res.one_sided == ()  # the swept triangle is O(δ²): both sides agree (checked above)


@pytest.mark.parametrize("light", ["sun", "point"])
def test_detection_names_two_shadow_edges_crossing_on_a_receiver_edge(light):
    ev = detect_events(shadows_crossing_on_an_edge(light))
    assert [(e.kind, e.objects, e.polygons, e.light, e.kink) for e in ev] == [
        ("shadows-cross-on-edge", ("tile", "a"), (1, 2), 0, False),
        ("shadows-cross-on-edge", ("tile", "b"), (1, 3), 0, False)]
    assert "crossing of shadow edges of 'a'" in ev[0].describe()
    for dx in (1e-4, -1e-4):  # the crossing slides along the tile's edge or off it: no event
        assert detect_events(shadows_crossing_on_an_edge(light, dx)) == ()


@pytest.mark.slow
def test_shadow_edges_crossing_on_a_receiver_edge_are_first_order_smooth():
    res = check_against_reference(shadows_crossing_on_an_edge(), "a")
    assert {e.kind for e in res.events} == {"shadows-cross-on-edge"}
    assert res.one_sided == ()  # the swept corner is O(δ²): both sides agree (checked above)


def test_detection_names_contacts_only_for_moving_objects():
    scene = resting_box(0.0)
    ev = detect_events(scene)
    assert [(e.kind, e.objects, e.light) for e in ev] == [("contact", ("box", "floor"), -1)]
    assert detect_events(scene, moving=()) == ()  # lights alone: the contact stays put
    assert detect_events(scene, moving=(0,))[0].objects == ("box", "floor")
    assert detect_events(scene, moving=("box",)) == ev
    with pytest.raises(ValueError, match="no object 'chair'"):
        detect_events(scene, moving=("chair",))
    lifted = scene.with_motion("box", translation=(0.0, 0.0, 1e-6))
    assert detect_events(lifted) == ()
    sunk = scene.with_motion("box", translation=(0.0, 0.0, -1e-6))
    assert detect_events(sunk) == ()  # crossing the floor is no contact


def test_detection_names_grazing_and_coincident_shadows():
    grazed = scene_of([floor(6.0), box((0.1, 0.2, 0.7), 1.0, name="box")],
                      DirectionalLight(np.array([0.0, 0.3, -1.0]), 1.0))  # fmt: skip
    assert [(e.kind, e.objects) for e in detect_events(grazed, moving=())] == [
        ("grazing", ("box",))]
    ev = detect_events(shadow_through_corner(), moving=())
    assert "shadow-through-vertex" in {e.kind for e in ev}
    assert all(e.light == 0 for e in ev)


@pytest.mark.parametrize("seed", range(6))
def test_random_non_degenerate_scenes_report_no_event(seed):
    rng = np.random.default_rng(seed)
    objs = [floor(8.0)]
    for i in range(3):
        c = rng.uniform([-2.5, -2.5, 0.8], [2.5, 2.5, 2.5])
        objs.append(box(c, rng.uniform(0.3, 1.2, 3), name=f"box{i}"))
    if seed % 2:
        light = PointLight(rng.uniform([-3, -3, 6], [3, 3, 9]), 20.0)
    else:
        light = DirectionalLight(rng.uniform([-0.6, -0.6, -1.0], [0.6, 0.6, -0.8]), 1.0)
    scene = scene_of(objs, light)
    assert detect_events(scene) == ()
    with warnings.catch_warnings():
        warnings.simplefilter("error", TopologyEventWarning)
        areas = LitAreas(scene, params=params_from_scene(scene, motions=True))
    assert not areas.on_event


def test_lit_areas_warns_on_an_event_and_light_gradients_do_not():
    from jaxshade.rendering.lit_area import lit_area_gradients

    scene = resting_box(0.0)
    with warnings.catch_warnings(record=True) as got:
        warnings.simplefilter("always")
        areas = LitAreas(scene)  # the README's recipe: built so, then motions differentiated
        lit_area_gradients(scene)  # light derivatives only: the contact does not move
    msgs = [str(w.message) for w in got if issubclass(w.category, TopologyEventWarning)]
    assert len(msgs) == 1 and "contact: 'box' touches 'floor'" in msgs[0]
    assert "\n" not in msgs[0] and "jax.grad" in msgs[0]
    assert areas.on_event and areas.events[0].kind == "contact"


def test_renderer_warns_on_an_event():
    from jaxshade.rendering.renderer import Renderer

    scene = resting_box(0.0)
    with pytest.warns(TopologyEventWarning, match="Renderer: .*contact"):
        r = Renderer(scene, params=params_from_scene(scene, motions=True))
    assert r.events[0].objects == ("box", "floor")


def test_a_fit_that_ends_on_an_event_says_so():
    import optimistix as optx

    from jaxshade.fitting.refresh import FitResult
    from jaxshade.rendering.renderer import Renderer

    scene = resting_box(0.0)
    p = params_from_scene(scene, motions=True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TopologyEventWarning)
        model = Renderer(scene, params=p)
    done = FitResult(params=p, value=None, loss=0.0, iterations=1, topology_updates=0,
                     result=optx.RESULTS.successful, topology_stable=True, history=(),
                     seconds=0.0, compile_seconds=0.0, model=model, solver=None)  # fmt: skip
    assert [e.kind for e in done.events] == ["contact"]
    assert "on_event=\"contact: 'box' touches 'floor'" in repr(done)
    lifted = eqx.tree_at(lambda q: q.motions[1].translation, p, jnp.array([0.0, 0.0, 0.1]))
    away = dataclasses.replace(done, params=lifted)  # the box 0.1 above the floor
    assert away.events == () and "on_event" not in repr(away)


def test_cli_areas_object_gives_both_sides_in_json(tmp_path, capsys):
    path = tmp_path / "resting.json"
    save_scene(resting_box(0.0), path)
    assert main(["areas", "--gradient", "--object", "box", "--json", str(path)]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["object"] == "box" and doc["events"][0]["kind"] == "contact"
    floor_row = doc["polygons"][0]
    assert len(floor_row["d_lit"]) == 1 and len(floor_row["d_object"][0]) == 6
    tz = [e for e in floor_row["one_sided"] if e["axis"] == "tz"][0]
    assert tz["wrt"] == "object" and tz["events"] == [0] and tz["plain_side"] == "right"
    ref = one_sided_differences(resting_box(0.0), 1)
    assert abs(tz["left"] - ref[0][0, 0, 2]) <= RTOL and abs(tz["right"] - ref[1][0, 0, 2]) <= RTOL


def test_cli_areas_object_bad_inputs(tmp_path, capsys):
    path = tmp_path / "resting.json"
    save_scene(resting_box(0.0), path)
    assert main(["areas", "--object", "box", str(path)]) == 2
    assert main(["areas", "--gradient", "--object", "nope", str(path)]) == 2
    assert "'nope'" in capsys.readouterr().err
