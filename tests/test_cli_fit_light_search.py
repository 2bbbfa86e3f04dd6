"""``jaxshade fit-light`` with ``--search``, ``--fit``, ``--light all``, ``--init`` negatives,
``--bounds`` and the verdict (run in-process via ``main``, small images).

Targets are rendered here at known parameters. The default run holds the input checks (no
JAX) and one searched fit on a 32² pergola from the issue's aliasing start: ``--search
local`` must not say ``converged`` there, ``--search auto`` must find the sun to 1e-6 rad
(both fits share one compiled solver step). Joint fits, ``--light all`` and the far-start
point-light fit are ``long``.
"""

from __future__ import annotations

import dataclasses
import json

import jax
import numpy as np
import pytest

from jaxshade import Renderer
from jaxshade.cli import main
from jaxshade.scene.document import save_scene
from jaxshade.scene.model import PointLight
from jaxshade.scene.periodic import pergola_scene, picket_fence_scene

jax.config.update("jax_enable_x64", True)

SIZE = 32
SUN = np.array([0.35, 0.15, -1.0]) / np.linalg.norm([0.35, 0.15, -1.0])


def _aliasing_start() -> np.ndarray:
    a = 0.23  # the start: the sun rotated 0.23 rad about y (about one slat period)
    c, s = np.cos(a), np.sin(a)
    return np.array([c * SUN[0] + s * SUN[2], SUN[1], -s * SUN[0] + c * SUN[2]])


def _render(scene) -> np.ndarray:
    r = Renderer(scene)
    return np.asarray(r(r.params0), dtype=np.float64)


def _run(capsys, *argv):
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


def _angle(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.arccos(np.clip(a @ b / np.linalg.norm(a) / np.linalg.norm(b), -1, 1)))


@pytest.fixture(scope="module")
def pergola(tmp_path_factory):
    """A 32² pergola saved with its sun at the aliasing start; the target has the truth."""
    d = tmp_path_factory.mktemp("pergola")
    truth = pergola_scene(width=SIZE)
    np.save(d / "target.npy", _render(truth))
    save_scene(truth.with_light(0, direction=_aliasing_start()), d / "scene.json")
    return d


@pytest.fixture(scope="module")
def fence(tmp_path_factory):
    d = tmp_path_factory.mktemp("fence")
    truth = picket_fence_scene(width=SIZE)
    np.save(d / "target.npy", _render(truth))
    save_scene(truth, d / "truth.json")
    return d, truth


# -- input checks (no JAX, no fit) ---------------------------------------------------------

def test_negative_init_is_read_as_a_value(pergola, capsys):
    # argparse would read "-1,2,3" as an option; the bad --light is what must be reported
    rc, out, err = _run(capsys, "fit-light", pergola / "scene.json", pergola / "target.npy",
                        "--init", "-1,2,-3", "--light", "5")
    assert rc == 2 and "--light 5" in err and "expected one argument" not in err


@pytest.mark.parametrize("argv, message", [
    (("--fit", "position"), "directional"),
    (("--fit", "colour"), "--fit"),
    (("--bounds", "1,2,3"), "--bounds"),
    (("--bounds", "0,0,0,1,-1,1"), "--bounds"),
    (("--light", "all", "--init", "0,0,-1"), "--init"),
    (("--noise-sigma", "-1"), "--noise-sigma"),
])
def test_bad_options_are_input_errors(pergola, capsys, argv, message):
    rc, _, err = _run(capsys, "fit-light", pergola / "scene.json", pergola / "target.npy",
                      *argv)
    assert rc == 2 and message in err


# -- searched fits --------------------------------------------------------------------------

def test_forced_local_search_from_an_aliasing_start_is_not_converged(pergola, capsys):
    rc, out, err = _run(capsys, "fit-light", pergola / "scene.json", pergola / "target.npy",
                        "--search", "local", "--json")
    assert rc == 0, err
    res = json.loads(out)
    assert _angle(res["direction"], SUN) > 1e-3  # trapped one period away ...
    assert res["verdict"] == "local_minimum"  # ... and it says so
    assert res["residual_rms"] > 1e-4
    assert res["search"]["mode"] == "local" and res["search"]["starts"] == 0
    assert "local minimum" in err  # the warning, in words


def test_auto_search_from_an_aliasing_start_finds_the_sun(pergola, capsys):
    rc, out, err = _run(capsys, "fit-light", pergola / "scene.json", pergola / "target.npy")
    assert rc == 0, err
    assert "converged: the solver met its tolerances" in out  # human output, in words
    rc, out, err = _run(capsys, "fit-light", pergola / "scene.json", pergola / "target.npy",
                        "--json")
    res = json.loads(out)
    assert _angle(res["direction"], SUN) <= 1e-6
    assert res["verdict"] == "converged" and res["residual_rms"] < 1e-8
    s = res["search"]
    assert s["mode"] == "auto" and s["starts"] > 0 and s["seconds"] > 0
    assert s["minima"][0]["verdict"] == "converged"
    assert any(m.get("verdict") == "local_minimum" for m in s["minima"])  # the local answer


@pytest.mark.long
def test_joint_fit_of_position_intensity_and_ambient(fence, capsys):
    d, truth = fence
    pos = np.asarray(truth.lights[0].position)
    start = truth.with_light(0, position=pos + [0.1, -0.05, 0.08], intensity=9.0)
    save_scene(dataclasses.replace(start, ambient=0.2), d / "start.json")
    rc, out, err = _run(capsys, "fit-light", d / "start.json", d / "target.npy",
                        "--fit", "position,intensity,ambient", "--search", "local", "--json")
    assert rc == 0, err
    res = json.loads(out)
    np.testing.assert_allclose(res["position"], pos, atol=1e-8 * truth.diagonal)
    assert res["intensity"] == pytest.approx(truth.lights[0].intensity, rel=1e-8)
    assert res["ambient"] == pytest.approx(truth.ambient, abs=1e-9)
    assert res["verdict"] == "converged"


@pytest.mark.long
def test_light_all_fits_every_light(fence, capsys, tmp_path):
    d, truth = fence
    two = dataclasses.replace(truth, lights=(*truth.lights, PointLight(np.array([-1.5, -2.0,
                                                                                 3.0]), 4.0)))
    np.save(tmp_path / "target.npy", _render(two))
    moved = two.with_light(0, position=np.asarray(truth.lights[0].position) + 0.05)
    moved = moved.with_light(1, position=[-1.45, -2.05, 3.05])
    save_scene(moved, tmp_path / "start.json")
    rc, out, err = _run(capsys, "fit-light", tmp_path / "start.json", tmp_path / "target.npy",
                        "--light", "all", "--search", "local", "--json")
    assert rc == 0, err
    res = json.loads(out)
    assert [lt["light"] for lt in res["lights"]] == [0, 1]
    np.testing.assert_allclose(res["lights"][1]["position"], [-1.5, -2.0, 3.0], atol=1e-8)


@pytest.mark.long
def test_a_long_move_from_a_far_start_does_not_crash(fence, capsys):
    d, truth = fence
    far = np.asarray(truth.lights[0].position) + np.array([-4.0, -3.0, 3.0])
    rc, out, err = _run(capsys, "fit-light", d / "truth.json", d / "target.npy",
                        "--init", ",".join(f"{x:.6g}" for x in far), "--json")
    assert rc == 0, err  # never "internal error" (exit 1), whatever the start
    res = json.loads(out)
    assert res["verdict"] in ("converged", "local_minimum", "not_converged")
