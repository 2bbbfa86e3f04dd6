"""Fitting area lights: selections, recovered parts, what the targets determine.

Targets are rendered by the reference path (numpy + shapely, its own visible parts) from a
moved emitter; the fits start from the scene's and run the JAX renderer, so a recovered
value to 1e-8 means the JAX image and its derivatives are right where the fit went.
"""

from __future__ import annotations

import jax
import numpy as np
import pytest

import jaxshade as js
from jaxshade.fitting.trade_offs import trade_offs
from jaxshade.scene import generators as g
from jaxshade.scene import penumbra

jax.config.update("jax_enable_x64", True)


def _far_scene(width: int = 24):
    """A small emitter (0.4 × 0.4) 6 units over a bare floor: no occluder, so no penumbra."""
    return g.make_scene("far", [g.floor(4.0, name="floor", material="floor")],
                        {"floor": g.material((0.8, 0.8, 0.8))},
                        [penumbra.square_emitter((0.0, 0.0, 6.0), 0.2, 50.0)],
                        width=width, height=width)  # fmt: skip


def test_area_light_selections_name_what_is_wrong():
    scene = penumbra.slab_scene(16)
    p = js.params_from_scene(scene)
    with pytest.raises(ValueError, match="part must be one of position, size, rotation"):
        js.select_area_light(0, "direction")
    with pytest.raises(ValueError, match="light 0 is an area light"):
        js.select_lights(scene, [0], ["direction"])
    point = js.params_from_scene(js.demo_scene())
    with pytest.raises((TypeError, ValueError), match="select_area_light"):
        js.select_area_light(0, "position")(point)
    with pytest.raises(TypeError, match=r"light 0 is a AreaLightParams.*select_area_light\(0"):
        js.select_light_position(0)(p)
    sel = js.select_lights(scene, [0], ["position", "size", "rotation", "radiance"])
    got = sel(p)
    assert [np.shape(v) for v in got] == [(3,), (), (3,), ()]


@pytest.mark.slow
def test_size_trades_off_with_radiance_without_a_penumbra():
    """E ∝ L · area = L e^{2 log_scale} in the far field: the weakest direction of (size,
    radiance) is (1, −2)/√5 in (log-scale, log-radiance) and nearly flat with no penumbra;
    the slab's penumbra (its width grows with the emitter) determines it 1000× better."""
    ratios = {}
    for scene in (_far_scene(), penumbra.slab_scene(24)):
        r = js.Renderer(scene)
        sel = js.select_lights(scene, [0], ["size", "radiance"])
        t = trade_offs(r, r.params0, sel, ["size", "radiance"])
        assert t.unknowns == 2
        w = t.weakest
        assert w["size"] * w["radiance"] < 0  # bigger and dimmer
        assert abs(w["size"]) == pytest.approx(1 / np.sqrt(5), abs=0.03)
        ratios[scene.name] = t.ratio
    assert ratios["far"] < 1e-3 < 1e-2 < ratios["slab"]
    assert ratios["slab"] > 300 * ratios["far"]


@pytest.mark.slow
def test_fit_recovers_an_area_lights_size_and_rotation():
    scene = penumbra.slab_scene(24)
    light = scene.lights[0]
    ring = np.asarray(light.vertices)
    c = ring.mean(axis=0)
    angle = np.radians(12.0)  # about z
    rot = np.array([[np.cos(angle), -np.sin(angle), 0], [np.sin(angle), np.cos(angle), 0],
                    [0, 0, 1.0]])  # fmt: skip
    moved = scene.with_light(0, vertices=c + 1.15 * (ring - c) @ rot.T)
    target = js.render_reference(moved)
    r = js.Renderer(scene)
    res = js.fit(r, r.params0, target, select=js.select_lights(scene, [0], ["size", "rotation"]))
    log_scale, rotation = res.value
    assert float(log_scale) == pytest.approx(np.log(1.15), abs=1e-8)
    assert np.allclose(rotation, [0.0, 0.0, angle], atol=1e-8)
    assert res.verdict == "converged"


@pytest.mark.slow
def test_fit_recovers_a_tilted_emitters_position_past_the_horizon():
    """The tilted scene's emitter reaches below the floor's plane (the horizon cuts it at
    every floor point): moving it moves that cut, and the fit follows it exactly."""
    scene = penumbra.tilted_scene(24)
    k = next(i for i, lt in enumerate(scene.lights) if lt.type == "area")
    shift = np.array([-0.12, 0.08, 0.05])
    light = scene.lights[k]
    moved = scene.with_light(k, vertices=np.asarray(light.vertices) + shift)
    r = js.Renderer(scene)
    target = js.render_reference(moved)
    res = js.fit(r, r.params0, target, select=js.select_area_light(k, "position"))
    assert np.allclose(res.value, shift, atol=1e-8)
