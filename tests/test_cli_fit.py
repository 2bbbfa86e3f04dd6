"""Tests for ``jaxshade fit-light`` and ``jaxshade fit-bump`` (run in-process via ``main``).

Targets are rendered here at *known* parameters (a moved light, a chosen bump table) on a small
camera; the CLI must recover those parameters. Each fit compiles its solver once (~10-20 s on a
loaded 2-core machine, up to a minute when it is shared), so the default run holds one fit
(point light) and the input checks; the Cramér-Rao, directional-light, PNG-target and bump
fits are ``long`` (run them with ``pytest -m long tests/test_cli_fit.py``).
"""

from __future__ import annotations

import dataclasses
import json

import jax
import numpy as np
import pytest

from jaxshade import Renderer, null_modes
from jaxshade.cli import main
from jaxshade.io.images import write_image
from jaxshade.scene.document import load_scene, save_scene
from jaxshade.scene.model import Bump, PointLight

jax.config.update("jax_enable_x64", True)

SIZE = 32


@pytest.fixture(autouse=True)
def _no_persistent_cache(monkeypatch):
    # the fit verbs run in this process turn the compilation cache on: keep it off, so the
    # suite writes nothing into the user's cache folder (and compiles as it always did)
    monkeypatch.setenv("JAXSHADE_CACHE_DIR", "off")


def render(scene) -> np.ndarray:
    r = Renderer(scene)
    return np.asarray(r(r.params0), dtype=np.float64)


def run_cli(capsys, *argv):
    rc = main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


@pytest.fixture(scope="module")
def cube(tmp_path_factory, data_dir):
    """cube-on-floor at SIZE², its file, and a .npy target with the light moved by ~12 %."""
    d = tmp_path_factory.mktemp("cube")
    scene = load_scene(data_dir / "cube-on-floor.json").with_size(SIZE)
    save_scene(scene, d / "scene.json")
    light = scene.lights[0]
    truth = light.position + np.array([0.45, -0.35, 0.3])
    target = render(scene.with_light(0, position=truth))
    np.save(d / "target.npy", target)
    write_image(d / "target.png", target)
    return scene, d, truth, target


def test_fit_light_point_recovers_position(cube, capsys):
    scene, d, truth, _ = cube
    rc, out, err = run_cli(
        capsys, "fit-light", str(d / "scene.json"), str(d / "target.npy"), "--json"
    )
    assert rc == 0, err
    lines = out.strip().splitlines()
    assert len(lines) == 1
    res = json.loads(lines[0])
    for key in ("light", "position", "loss", "iterations", "topology_updates", "seconds"):
        assert key in res
    assert res["light"] == 0 and res["converged"] is True
    err_pos = np.max(np.abs(np.asarray(res["position"]) - truth))
    assert err_pos <= 1e-6 * scene.diagonal, err_pos
    assert res["loss"] < 1e-12
    assert "crb_std" not in res  # only with --noise-sigma


@pytest.mark.long
def test_fit_light_noise_sigma_reports_cramer_rao(cube, capsys):
    scene, d, truth, target = cube
    rc, out, err = run_cli(
        capsys, "fit-light", str(d / "scene.json"), str(d / "target.npy"), "--json",
        "--noise-sigma", "0.01",
    )  # fmt: skip
    assert rc == 0, err
    res = json.loads(out)
    std = np.asarray(res["crb_std"])
    assert std.shape == (3,) and np.all(std > 0)
    # the bound is σ times a fixed matrix: independently, a central finite-difference
    # Jacobian of the render w.r.t. the position gives the same bound (5 % for FD error)
    h = 1e-4 * scene.diagonal
    cols = []
    for i in range(3):
        e = np.zeros(3)
        e[i] = h
        plus = render(scene.with_light(0, position=truth + e))
        minus = render(scene.with_light(0, position=truth - e))
        cols.append(((plus - minus) / (2 * h)).ravel())
    jac = np.stack(cols, axis=1)
    fd_std = 0.01 * np.sqrt(np.diag(np.linalg.inv(jac.T @ jac)))
    np.testing.assert_allclose(std, fd_std, rtol=0.05)


@pytest.mark.long
def test_fit_light_directional_recovers_direction(tmp_path, data_dir, capsys):
    scene = load_scene(data_dir / "two-lights.json").with_size(SIZE)
    save_scene(scene, tmp_path / "scene.json")
    light = scene.lights[1]
    d0 = light.direction / np.linalg.norm(light.direction)
    # rotate the direction by ~0.2 rad about a horizontal axis
    axis = np.array([1.0, -1.0, 0.0]) / np.sqrt(2.0)
    a = 0.2
    truth = d0 * np.cos(a) + np.cross(axis, d0) * np.sin(a) + axis * (axis @ d0) * (1 - np.cos(a))
    target = render(scene.with_light(1, direction=truth * 1.7))
    np.save(tmp_path / "target.npy", target)
    rc, out, err = run_cli(
        capsys, "fit-light", str(tmp_path / "scene.json"), str(tmp_path / "target.npy"),
        "--light", "1", "--json",
    )  # fmt: skip
    assert rc == 0, err
    res = json.loads(out)
    got = np.asarray(res["direction"])
    assert abs(np.linalg.norm(got) - 1.0) < 1e-12
    angle = np.arccos(np.clip(got @ truth, -1.0, 1.0))
    assert angle <= 1e-6, angle
    assert "position" not in res


@pytest.mark.long
def test_fit_light_png_target(cube, capsys):
    # 16-bit quantisation (step 1/65535) limits the accuracy; the recovered position must
    # still be close, and far better than the start (0.6 away)
    scene, d, truth, _ = cube
    rc, out, err = run_cli(capsys, "fit-light", str(d / "scene.json"), str(d / "target.png"),
                           "--json")
    assert rc == 0, err
    res = json.loads(out)
    assert np.max(np.abs(np.asarray(res["position"]) - truth)) <= 1e-3 * scene.diagonal


def _one_line_error(capsys, *argv, match):
    rc, out, err = run_cli(capsys, *argv)
    assert rc == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert match in lines[0], lines[0]
    return lines[0]


def test_fit_light_bad_inputs(cube, tmp_path, capsys):
    scene, d, _, target = cube
    sc = str(d / "scene.json")
    rgba = tmp_path / "alpha.png"
    import png

    with open(rgba, "wb") as f:
        png.Writer(SIZE, SIZE, greyscale=False, alpha=True, bitdepth=8).write(
            f, np.zeros((SIZE, SIZE * 4), np.uint8).tolist()
        )
    _one_line_error(capsys, "fit-light", sc, str(rgba), match="alpha")
    np.save(tmp_path / "wrong.npy", target[:, :-2])
    line = _one_line_error(capsys, "fit-light", sc, str(tmp_path / "wrong.npy"), match="wrong.npy")
    assert f"{SIZE - 2}x{SIZE}" in line and f"{SIZE}x{SIZE}" in line
    (tmp_path / "junk.npy").write_bytes(b"garbage")
    _one_line_error(capsys, "fit-light", sc, str(tmp_path / "junk.npy"), match="junk.npy")
    _one_line_error(capsys, "fit-light", sc, str(tmp_path / "nope.npy"), match="nope.npy")
    tgt = str(d / "target.npy")
    _one_line_error(capsys, "fit-light", sc, tgt, "--light", "1", match="--light 1")
    _one_line_error(capsys, "fit-light", sc, tgt, "--light", "-1", match="--light -1")
    _one_line_error(capsys, "fit-light", sc, tgt, "--init", "1,2", match="--init")
    _one_line_error(capsys, "fit-light", sc, tgt, "--init", "1,x,2", match="--init")
    _one_line_error(capsys, "fit-light", sc, tgt, "--init", "1,nan,2", match="--init")
    _one_line_error(capsys, "fit-light", sc, tgt, "--noise-sigma", "-1", match="--noise-sigma")
    _one_line_error(capsys, "fit-light", str(tmp_path / "missing.json"), tgt,
                    match="missing.json")


# ------------------------------------------------------------------------------ fit-bump
BUMP_SIZE = 24
TABLE = 8


def smooth_table(rng, shape) -> np.ndarray:
    """A random smooth periodic table (a few low Fourier modes), null modes removed."""
    h, w = shape
    r, c = np.mgrid[0:h, 0:w]
    t = np.zeros(shape)
    for ky in range(0, 3):
        for kx in range(0, 3):
            a, b = rng.normal(size=2)
            t += a * np.cos(2 * np.pi * (kx * c / w + ky * r / h)) + b * np.sin(
                2 * np.pi * (kx * c / w + ky * r / h)
            )
    m = null_modes(shape).reshape(-1, h * w)
    t = t.reshape(-1) - m.T @ (m @ t.reshape(-1))
    return t.reshape(shape) / np.ptp(t)


@pytest.fixture(scope="module")
def bump_scene(tmp_path_factory, data_dir):
    """bump-plane with three point lights and a coarse 8×8 table (zeros in the file)."""
    d = tmp_path_factory.mktemp("bump")
    scene = load_scene(data_dir / "bump-plane.json").with_size(BUMP_SIZE)
    truth = smooth_table(np.random.default_rng(3), (TABLE, TABLE))
    mats = dict(scene.materials)
    b = mats["bricks"].bump
    # repeat 1: about 2-3 pixels per table cell at this size; inline table so the file stands
    # alone; zeros in the file: the fit must not see the true table
    mats["bricks"] = dataclasses.replace(
        mats["bricks"],
        bump=Bump(np.zeros((TABLE, TABLE)), repeat=(1.0, 1.0), scale=0.1, mode=b.mode,
                  source=np.zeros((TABLE, TABLE)).tolist()),
    )  # fmt: skip
    lights = (
        PointLight(np.array([-3.0, -1.5, 2.5]), 8.0),
        PointLight(np.array([3.0, -1.0, 3.0]), 8.0),
        PointLight(np.array([0.0, 3.0, 3.0]), 8.0),
    )
    scene = dataclasses.replace(scene, materials=mats, lights=lights)
    save_scene(scene, d / "scene.json")
    return scene, d, truth


@pytest.fixture(scope="module")
def bump3(bump_scene):
    """The bump scene, the true table, and one target per light rendered with it."""
    scene, d, truth = bump_scene
    mats, lights = scene.materials, scene.lights
    true_mats = dict(mats)
    true_mats["bricks"] = dataclasses.replace(
        mats["bricks"], bump=dataclasses.replace(mats["bricks"].bump, table=truth)
    )
    paths = []
    for k, light in enumerate(lights):
        one = dataclasses.replace(scene, materials=true_mats, lights=(light,))
        np.save(d / f"t{k}.npy", render(one))
        paths.append(str(d / f"t{k}.npy"))
    return scene, d, truth, paths


@pytest.mark.long
def test_fit_bump_three_lights_recovers_table(bump3, capsys):
    scene, d, truth, paths = bump3
    out_path = d / "table.npy"
    rc, out, err = run_cli(
        capsys, "fit-bump", str(d / "scene.json"), *paths, "--material", "bricks",
        "-o", str(out_path), "--json",
    )  # fmt: skip
    assert rc == 0, err
    res = json.loads(out)
    assert res["material"] == "bricks" and res["table_shape"] == [TABLE, TABLE]
    for key in ("loss", "iterations", "seconds"):
        assert key in res
    table = np.load(out_path)
    assert table.shape == (TABLE, TABLE)
    # the truth has no null-space component, so the table must match it outright
    rms = np.sqrt(np.mean((table - truth) ** 2))
    assert rms <= 1e-3 * np.ptp(truth), rms
    assert abs(table.mean()) < 1e-12


def test_fit_bump_bad_inputs(bump_scene, capsys):
    # the options are checked before any target is read: the paths need not exist
    scene, d, _ = bump_scene
    sc = str(d / "scene.json")
    paths = [str(d / f"none{k}.npy") for k in range(3)]
    _one_line_error(capsys, "fit-bump", sc, *paths, "--material", "block", match="block")
    _one_line_error(capsys, "fit-bump", sc, *paths[:2], "--material", "bricks",
                    match="2 targets")
    _one_line_error(capsys, "fit-bump", sc, *paths, "--material", "bricks",
                    "--smoothness", "-1", match="--smoothness")
    _one_line_error(capsys, "fit-bump", sc, *paths, "--material", "bricks", match="none0.npy")


def test_progress_only_on_a_terminal():
    import io

    from jaxshade import Progress
    from jaxshade.fitting import StepInfo

    class Tty(io.StringIO):
        def isatty(self):
            return True

    info = StepInfo("step", outer=0, step=3, iterations=3, max_steps=10, loss=0.5, value=None)
    pipe, tty = io.StringIO(), Tty()
    for stream in (pipe, tty):
        p = Progress("fit-light 0", stream)
        p(info)
        p.close()
    assert pipe.getvalue() == ""
    assert "fit-light 0" in tty.getvalue() and "step 3" in tty.getvalue()


_CACHED_FIT = """
import sys, jax
events = []
jax.monitoring.register_event_listener(lambda name, **kwargs: events.append(name))
from jaxshade.cli import main
rc = main(["fit-light", sys.argv[1], sys.argv[2], "--json"])
print(rc, events.count("/jax/compilation_cache/cache_misses"),
      events.count("/jax/compilation_cache/cache_hits"))
"""


@pytest.mark.long
def test_fit_light_steps_are_kept_in_the_persistent_cache(tmp_path, data_dir, capsys):
    """The compiled fit steps return the slot overflow as a value (no ``eqx.error_if`` host
    callback), so JAX writes them to the persistent compilation cache and a second
    ``fit-light`` process compiles nothing (issue 15: "a second run of the same kind of work
    compiles nothing"). The target comes from the reference path (no JAX)."""
    import os
    import subprocess
    import sys

    scene = load_scene(data_dir / "cube-on-floor.json").with_size(12)
    save_scene(scene, tmp_path / "scene.json")
    truth = scene.lights[0].position + np.array([0.3, -0.2, 0.25])
    rc, _, err = run_cli(capsys, "render", str(tmp_path / "scene.json"), "-o",
                         str(tmp_path / "target.npy"), "--path", "reference",
                         "--light-position", "0=" + ",".join(map(repr, truth.tolist())))
    assert rc == 0, err
    cache = tmp_path / "cache"
    run = [sys.executable, "-c", _CACHED_FIT, str(tmp_path / "scene.json"),
           str(tmp_path / "target.npy")]
    env = {**os.environ, "JAXSHADE_CACHE_DIR": str(cache)}
    first = subprocess.run(run, capture_output=True, text=True, env=env, timeout=1800)
    assert first.returncode == 0, first.stderr
    rc, misses, hits = map(int, first.stdout.split()[-3:])
    assert rc == 0 and misses >= 2  # at least the solver's init and step
    assert list((cache / "programs").glob("fit-step-*"))  # the lowered step: no trace later
    res = json.loads(first.stdout.strip().splitlines()[0])
    assert res["converged"] is True
    assert np.max(np.abs(np.asarray(res["position"]) - truth)) <= 1e-6 * scene.diagonal
    second = subprocess.run(run, capture_output=True, text=True, env=env, timeout=1800)
    assert second.returncode == 0, second.stderr
    rc, misses, hits = map(int, second.stdout.split()[-3:])
    # the step (its QR is a LAPACK call: no stored executable, jaxshade.compilation.store) is read
    # from the cache; the solver's init and postprocess may come as stored executables
    assert rc == 0 and misses == 0 and hits >= 1
