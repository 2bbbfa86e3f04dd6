"""``jaxshade fit-bump`` on tables the targets determine fully or only in part (issue 14).

Targets are rendered at a known table on the bump plane of ``jaxshade.scene.bump_plane``. A
frontal view determines every direction but the lookup's null modes, so the fit must find
the table (null modes removed) and each texel's determination is exactly 1 − k/n (each of
the k orthonormal null modes has entries ±1/√n). A grazing view leaves texels that no pixel
sees: their determination is 0, their value stays at the start (0), and ``determined``
equals an independent count (numpy's SVD of the ``jax.jacfwd`` Jacobian). Each fit compiles
its renders (minutes on a loaded machine), so those two are ``long``.
"""

from __future__ import annotations

import dataclasses
import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxshade import null_modes
from jaxshade.cli import main
from jaxshade.scene.bump_plane import bump_plane_scene, frontal_bump_scene, smooth_table
from jaxshade.scene.document import save_scene
from jaxshade.testing.bump_targets import one_light_targets

jax.config.update("jax_enable_x64", True)


def run_cli(capsys, *argv):
    rc = main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


def write_case(d, scene, truth):
    save_scene(scene, d / "scene.json")
    paths = []
    for k, img in enumerate(one_light_targets(scene, truth)):
        np.save(d / f"t{k}.npy", img)
        paths.append(str(d / f"t{k}.npy"))
    return str(d / "scene.json"), paths


def test_fit_bump_rank_options_checked(tmp_path, capsys):
    scene = frontal_bump_scene((4, 4), size=(8, 8))
    save_scene(scene, tmp_path / "s.json")
    paths = [str(tmp_path / f"none{k}.npy") for k in range(3)]
    for opt, val in (("--rank-tolerance", "0"), ("--rank-tolerance", "1e-9"),
                     ("--noise-sigma", "-1")):  # fmt: skip
        rc, out, err = run_cli(capsys, "fit-bump", str(tmp_path / "s.json"), *paths,
                               "--material", "bumps", opt, val)  # fmt: skip
        assert rc == 2 and opt in err and err.count("\n") == 1, err


@pytest.mark.long
def test_frontal_fit_recovers_the_table_and_reports_full_rank(tmp_path, capsys):
    shape = (6, 6)
    scene = frontal_bump_scene(shape, size=(18, 18))
    truth = smooth_table(shape, seed=5)
    m = null_modes(shape).reshape(-1, truth.size)
    truth = (truth.ravel() - m.T @ (m @ truth.ravel())).reshape(shape)
    sc, paths = write_case(tmp_path, scene, truth)
    rc, out, err = run_cli(capsys, "fit-bump", sc, *paths, "--material", "bumps", "--json",
                           "-o", str(tmp_path / "t.npy"), "--uncertainty", str(tmp_path / "u.npy"))
    assert rc == 0, err
    res = json.loads(out)
    assert res["unknowns"] == 36 and res["determined"] == 32 and res["undetermined"] == 4
    assert res["rank_tolerance"] == 1e-6 and res["verdict"] == "converged"
    table = np.load(tmp_path / "t.npy")
    assert np.sqrt(np.mean((table - truth) ** 2)) <= 1e-6 * np.ptp(truth)
    np.testing.assert_allclose(np.load(tmp_path / "u.npy"), 1 - 4 / 36, atol=1e-8)


@pytest.mark.long
def test_grazing_fit_leaves_unseen_texels_at_the_start(tmp_path, capsys):
    shape = (8, 12)
    scene = bump_plane_scene(shape, repeat=(2.0, 2.0), size=(16, 12), elevation_deg=5.0)
    truth = smooth_table(shape, seed=6)
    sc, paths = write_case(tmp_path, scene, truth)
    rc, out, err = run_cli(capsys, "fit-bump", sc, *paths, "--material", "bumps", "--json",
                           "-o", str(tmp_path / "t.npy"), "--uncertainty", str(tmp_path / "u.npy"))
    assert rc == 0, err
    res = json.loads(out)
    assert res["verdict"] == "converged" and res["undetermined"] > 4

    # independent count: numpy's SVD of the jax.jacfwd Jacobian of the three images
    from jaxshade.rendering import Renderer
    from jaxshade.rendering.params import params_from_scene

    parts = []
    for light in scene.lights:
        one = dataclasses.replace(scene, lights=(light,))
        parts.append((Renderer(one, dtype=jnp.float64), params_from_scene(one, jnp.float64)))

    def images(x):
        t = x.reshape(shape)
        return jnp.concatenate(
            [jnp.ravel(r(dataclasses.replace(p, bump_tables=(t,)))) for r, p in parts])

    jac = np.asarray(jax.jit(jax.jacfwd(images))(jnp.asarray(np.load(tmp_path / "t.npy").ravel())))
    s = np.linalg.svd(jac, compute_uv=False)
    assert res["determined"] == int(np.sum(s > 1e-6 * s[0]))
    u = np.load(tmp_path / "u.npy").ravel()
    unseen = np.all(jac == 0, axis=0)
    assert unseen.any() and np.all(u[unseen] < 1e-12) and np.all(u[~unseen] > 0)
    table = np.load(tmp_path / "t.npy").ravel()
    np.testing.assert_allclose(table[unseen], 0.0, atol=1e-10)
