"""``jaxshade fit-object`` (issue 16, deliverable 3): an object's pose from its image.

Targets are reference renders (numpy, ``render_reference``) of the numpy-moved scene
(``Scene.with_motion``); the fit starts at the identity and must put every vertex of the object
within 1e-6 of the scene diagonal of where the target has it.
"""

from __future__ import annotations

import contextlib
import io
import json

import numpy as np
import pytest
from builders import box, make_scene, poly, quad

from jaxshade.cli import main
from jaxshade.reference import render_reference
from jaxshade.scene.document import load_scene, save_scene

FLOOR = [quad((-3.0, -3.0, 0.0), (6.0, 0.0, 0.0), (0.0, 6.0, 0.0))]
LIGHTS = [("point", (1.3, 0.7, 5.0), 20.0), ("dir", (0.3, 0.2, -1.0), 1.0)]


def box_scene(size):
    return make_scene([FLOOR, box((-0.5, -0.5, 0.3), (0.5, 0.5, 1.3))], LIGHTS, size=size,
                      eye=(0.5, -6.0, 5.0))  # fmt: skip


def holed_scene(size):
    sq = [[-1.0, -1.0, 1.2], [1.0, -1.0, 1.2], [1.0, 1.0, 1.2], [-1.0, 1.0, 1.2]]
    hole = [[-0.3, -0.4, 1.2], [-0.3, 0.4, 1.2], [0.5, 0.4, 1.2], [0.5, -0.4, 1.2]]
    return make_scene([FLOOR, [poly(sq, [hole], two_sided=True)]], LIGHTS, size=size,
                      eye=(0.5, -6.0, 5.0))  # fmt: skip


def run_cli(argv) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(argv)
    return rc, out.getvalue(), err.getvalue()


def vertex_error(a, b, name) -> float:
    oa = next(o for o in a.objects if o.name == name)
    ob = next(o for o in b.objects if o.name == name)
    return max(float(np.max(np.abs(ra - rb))) for pa, pb in zip(oa.polygons, ob.polygons)
               for ra, rb in zip(pa.rings, pb.rings))  # fmt: skip


def _fit_case(tmp_path, scene, motion, fit):
    moved = scene.with_motion("o1", **motion)
    save_scene(scene, tmp_path / "scene.json")
    np.save(tmp_path / "target.npy", render_reference(moved))
    argv = ["fit-object", str(tmp_path / "scene.json"), str(tmp_path / "target.npy"),
            "--object", "o1", "-o", str(tmp_path / "fitted.json"), "--json"]  # fmt: skip
    if fit:
        argv += ["--fit", fit]
    rc, out, err = run_cli(argv)
    assert rc == 0, err
    doc = json.loads(out)
    for key in ("object", "translation", "rotation", "scale", "loss", "residual_rms",
                "verdict", "iterations", "topology_updates", "seconds"):  # fmt: skip
        assert key in doc, key
    assert doc["object"] == "o1" and doc["verdict"] == "converged", doc
    fitted = load_scene(tmp_path / "fitted.json")
    assert vertex_error(fitted, moved, "o1") <= 1e-6 * scene.diagonal
    assert vertex_error(scene, moved, "o1") > 1e-2  # the start was really elsewhere
    return doc


# each recovery compiles the fit's solver step once (minutes on a loaded 2-core machine)
@pytest.mark.long
def test_fit_object_recovers_a_moved_box(tmp_path):
    t, w = (0.05, -0.04, 0.03), (0.04, -0.03, 0.06)
    doc = _fit_case(tmp_path, box_scene(48), dict(translation=t, rotation=w), None)
    np.testing.assert_allclose(doc["translation"], t, atol=1e-6)
    np.testing.assert_allclose(doc["rotation"], w, atol=1e-6)
    assert doc["scale"] == 1.0


@pytest.mark.long
def test_fit_object_recovers_a_box_resting_on_the_floor(tmp_path):
    """The box's bottom lies in the floor's plane: that plane row is shared by two objects
    (``SHARED_OBJ``) and does not move with the box; the fit still gets every vertex (measured
    2026-12-20 with the library call: 3.1e-10 of the diagonal, ``converged``)."""
    scene = make_scene([FLOOR, box((-0.5, -0.5, 0.0), (0.5, 0.5, 1.0))], LIGHTS, size=48,
                       eye=(0.5, -6.0, 5.0))  # fmt: skip
    doc = _fit_case(tmp_path, scene, dict(translation=(0.05, -0.04, 0.0),
                                          rotation=(0.0, 0.0, 0.06)), None)  # fmt: skip
    np.testing.assert_allclose(doc["translation"], (0.05, -0.04, 0.0), atol=1e-6)


@pytest.mark.long
def test_fit_object_recovers_a_moved_occluder_with_a_hole(tmp_path):
    t = (0.06, 0.05, -0.04)
    doc = _fit_case(tmp_path, holed_scene(48), dict(translation=t), "translation")
    np.testing.assert_allclose(doc["translation"], t, atol=1e-6)
    assert doc["rotation"] == [0.0, 0.0, 0.0]


@pytest.mark.parametrize("argv, words", [
    (["--object", "nope"], "no object 'nope'"),
    (["--object", "o1", "--fit", "translation,spin"], "--fit"),
    (["--object", "o1", "--noise-sigma", "-1"], "--noise-sigma"),
])  # fmt: skip
def test_fit_object_bad_input_exits_2_with_one_line(tmp_path, argv, words):
    scene = box_scene(16)
    save_scene(scene, tmp_path / "scene.json")
    np.save(tmp_path / "target.npy", np.zeros((16, 16, 3)))
    rc, out, err = run_cli(["fit-object", str(tmp_path / "scene.json"),
                            str(tmp_path / "target.npy"), *argv])  # fmt: skip
    assert rc == 2
    assert words in err and len(err.strip().splitlines()) == 1, err


def test_fit_parts_and_pose_starts():
    from jaxshade.fitting.object_fit import fit_parts, pose_starts

    assert fit_parts(None) == ("translation", "rotation")
    assert fit_parts("scale,translation") == ("translation", "scale")
    for bad in ("", "translation,translation", "spin"):
        with pytest.raises(ValueError):
            fit_parts(bad)
    scene = box_scene(16)
    starts = pose_starts(scene, 1, ("translation",), 5)
    assert len(starts) == 5
    for s in starts:
        assert np.all(s["rotation"] == 0) and s["scale"] == 0
        assert 0 < np.max(np.abs(s["translation"])) <= 0.5 * np.sqrt(3.0)
    assert len({tuple(s["translation"]) for s in starts}) == 5


@pytest.mark.long
def test_global_pose_search_fits_every_start_and_keeps_the_best():
    """``search="global"``: the identity's fit plus one local fit per start (pose_starts), all
    kept as minima, lowest loss first; the best recovers the truth."""
    from jaxshade.fitting.object_fit import fit_object

    scene = holed_scene(32)
    t = (0.06, 0.05, -0.04)
    truth = scene.with_motion("o1", translation=t)
    got = fit_object(scene, render_reference(truth), "o1", parts=("translation",),
                     search="global", starts=3)  # fmt: skip
    res = got.search
    assert res.mode == "global" and res.ran_global and res.starts == 3
    fitted = [m for m in res.minima if m.fit is not None]
    assert len(res.minima) >= 4  # the identity's minimum and one per start
    assert [m.loss for m in fitted] == sorted(m.loss for m in fitted)
    assert res.best is fitted[0].fit and res.verdict.verdict == "converged"
    assert vertex_error(got.scene, truth, "o1") <= 1e-6 * scene.diagonal
    np.testing.assert_allclose(got.translation, t, atol=1e-6)
