"""Area lights through the command line: check, areas, shadows, render and fit-light.

The slab scene (``jaxshade.scene.penumbra.slab_scene``) has closed-form answers: a 1.4 × 1.4
emitter at z = 2.2 over a 1.2 × 0.8 slab whose top is at z = 1.2, over a 6 × 6 floor at
z = 0. A floor point sees the whole emitter unless some emitter point's shadow of the slab's
top covers it; that shadow is the top scaled by 2.2 / (2.2 − 1.2) = 2.2 about the emitter
point, so the union over the emitter is |x| ≤ 2.2·0.6 + 1.2·0.7 = 2.16, |y| ≤ 2.2·0.4 +
1.2·0.7 = 1.72 (the slab's bottom, at z = 1.0, casts a smaller one). The floor's fully lit
area is 36 − 4.32 · 3.44 = 21.1392 and the slab's top, facing the emitter with nothing
above it, is lit whole (0.96).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import jaxshade as js
from jaxshade import cli
from jaxshade.scene import penumbra

FLOOR_FULLY_LIT = 36.0 - 4.32 * 3.44


def _run(capsys, *argv):
    rc = cli.main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


@pytest.fixture
def slab(tmp_path):
    path = tmp_path / "slab.json"
    js.save_scene(penumbra.slab_scene(24), path)
    return path


def test_check_counts_the_area_light(capsys, slab):
    rc, out, err = _run(capsys, "check", slab)
    assert rc == 0 and err == ""
    assert "lights:    1 (0 point, 0 directional, 1 area)" in out
    rc, out, _ = _run(capsys, "check", slab, "--json")
    assert rc == 0 and json.loads(out)["area_lights"] == 1


def test_check_warns_of_an_emitter_facing_away(capsys, tmp_path):
    doc = js.scene_to_dict(penumbra.slab_scene(24))
    doc["lights"][0]["vertices"] = doc["lights"][0]["vertices"][::-1]  # now it faces up
    path = tmp_path / "up.json"
    path.write_text(json.dumps(doc))
    rc, out, err = _run(capsys, "check", path)
    assert rc == 0 and "valid" in out  # valid, but likely a mistake
    assert "warning" in err and "light 0" in err and "faces away from every polygon" in err


def test_areas_report_the_part_that_sees_the_whole_emitter(capsys, slab):
    rc, out, err = _run(capsys, "areas", slab, "--json")
    assert rc == 0, err
    rows = json.loads(out)["polygons"]
    floor = next(r for r in rows if r["object"] == "floor")
    top = next(r for r in rows if r["object"] == "slab" and abs(r["area"] - 0.96) < 1e-12
               and r["lit"][0] > 0)  # fmt: skip
    assert floor["lit"][0] == pytest.approx(FLOOR_FULLY_LIT, rel=1e-12, abs=0)
    assert top["lit"][0] == pytest.approx(0.96, rel=1e-12)
    # the slab's sides and bottom do not see all of it (the emitter is wider than the slab)
    assert sum(r["lit"][0] > 0 for r in rows if r["object"] == "slab") == 1


def test_shadows_write_the_fully_lit_polygons_exactly(capsys, slab, tmp_path):
    out_path = tmp_path / "shadowed.json"
    rc, _, err = _run(capsys, "shadows", slab, "-o", out_path)
    assert rc == 0, err
    doc = json.loads(out_path.read_text())
    floor = doc["objects"][0]["polygons"][0]["lit"]
    assert floor[0]["light"] == 0 and len(floor[0]["polygons"]) == 1
    part = floor[0]["polygons"][0]
    (hole,) = part["holes"]
    hole = np.asarray(hole)
    # four corners, at the closed-form ±2.16, ±1.72 (to rounding: recomputed from their lines)
    assert hole.shape == (4, 3)
    assert np.allclose(np.sort(np.abs(hole[:, 0])), 2.16, atol=1e-12, rtol=0)
    assert np.allclose(np.sort(np.abs(hole[:, 1])), 1.72, atol=1e-12, rtol=0)
    assert np.asarray(part["vertices"]).shape == (4, 3)  # the floor's own corners
    back = js.load_scene(out_path)  # a shadowed scene is still a scene
    assert len(back.lights) == 1


def test_areas_gradient_refuses_an_area_light(capsys, slab):
    rc, out, err = _run(capsys, "areas", slab, "--gradient")
    assert rc == 2 and out == ""
    assert "light 0 is an area light" in err


def test_render_light_position_refuses_an_area_light(capsys, slab):
    rc, _, err = _run(capsys, "render", slab, "--light-position", "0=0,0,3")
    assert rc == 2 and "light 0 is an area light" in err


@pytest.mark.slow
def test_render_jax_is_render_reference(capsys, slab, tmp_path):
    a, b = tmp_path / "jax.npy", tmp_path / "ref.npy"
    assert _run(capsys, "render", slab, "-o", a)[0] == 0
    assert _run(capsys, "render", slab, "--path", "reference", "-o", b)[0] == 0
    ja, rb = np.load(a), np.load(b)
    assert ja.shape == (24, 24, 3) and np.max(rb) > 1.0  # unclipped: the lit floor is bright
    assert np.max(np.abs(ja - rb)) <= 1e-12 * np.max(rb)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--fit", "direction"], "light 0 is an area light"),
        (["--fit", "size", "--search", "global"], "can only be fitted locally"),
        (["--fit", "rotation,position", "--search", "global"], "can only be fitted locally"),
        (["--fit", "glow"], "--fit"),
        (["--init", "1,2"], "--init"),
    ],
)
def test_fit_light_refuses_what_an_area_light_has_not(capsys, slab, tmp_path, argv, message):
    target = tmp_path / "t.npy"
    np.save(target, np.zeros((24, 24, 3)))
    rc, out, err = _run(capsys, "fit-light", slab, target, *argv)
    assert rc == 2 and out == "", err
    assert message in err, err


@pytest.mark.slow
def test_fit_light_recovers_an_area_lights_position_and_radiance(capsys, slab, tmp_path):
    scene = js.load_scene(slab)
    shift = np.array([0.25, -0.15, 0.1])
    light = scene.lights[0]
    moved = scene.with_light(0, vertices=np.asarray(light.vertices) + shift, radiance=7.5)
    target = tmp_path / "target.npy"
    np.save(target, js.render_reference(moved))
    rc, out, err = _run(capsys, "fit-light", slab, target, "--fit", "position,radiance",
                        "--json")  # fmt: skip
    assert rc == 0, err
    d = json.loads(out)
    assert d["verdict"] == "converged"
    centre = np.asarray(light.vertices).mean(axis=0) + shift
    assert np.allclose(d["position"], centre, atol=1e-8, rtol=0)
    assert np.allclose(d["translation"], shift, atol=1e-8, rtol=0)
    assert d["radiance"] == pytest.approx(7.5, rel=1e-8)
    assert np.allclose(d["vertices"], np.asarray(light.vertices) + shift, atol=1e-8, rtol=0)
    ident = d["identifiability"]
    assert ident["unknowns"] == 4 and ident["determined"] == 4 and ident["undetermined"] == 0
