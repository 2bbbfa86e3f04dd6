"""What do images of a bump-mapped plane tell us about its bump table?

Question: (1) Identifiability — with one light, which table components does the image see?
We take the Jacobian J of the image w.r.t. the table (8 × 8, at the true table) and count its
(near-)zero singular values, for one directional light, one point light and three directional
lights. Blinn's bilinear lookup sees F only through central differences one cell apart, so
even three lights leave a 4-dimensional null space (the constant and the three alternating
patterns (−1)^c, (−1)^r, (−1)^(r+c)); with one directional light, to first order only the
derivative along the light's tangent direction is seen. (2) Recovery — from three per-light
noise-free targets (photometric-stereo style, ``jaxshade fit-bump`` with three TARGETs), is
the table recovered up to the null space (RMS error ≤ 1e-3 of its range)? One light's fit is
shown for contrast, with its error split into the parts inside / outside the span of the
well-observed singular vectors of J at the flat start table (first order). (3) Regularisation
— error vs noise σ ∈ {0, 0.003, 0.01, 0.03} × smoothness W ∈ {0, small, larger}.

The scene is ``data/bump-plane.json``'s bump wall alone (no block, so no shadows), the table
mapped once over the wall (repeat 1) with scale 0.1, lights at 45° elevation. The true table
is a random smooth periodic one (Fourier modes up to 2 per axis) with the null space removed,
scaled to range 1.

Command::

    .venv/bin/python experiments/fit_bump.py            # 16x16 table at 64², SVD and noise at 48²
    .venv/bin/python experiments/fit_bump.py --quick    # smoke test
    .venv/bin/python experiments/fit_bump.py --recover-only --table 64 --size 256   # 4,096 unknowns

The 64 × 64 table (4,096 unknowns) from 256² targets uses the default solver for that size:
Levenberg–Marquardt whose normal equations are solved matrix-free by lineax CG (no Jacobian
is formed: each CG step is one JVP and one VJP of the three renders). Writes
``experiments/out/fit_bump.csv`` (one row per measurement) and ``fit_bump.png``;
``--recover-only`` writes ``fit_bump_recover_<table>.csv``.

Last result (2026-12-14; jax 0.10.2, optimistix 0.1.0, lineax 0.1.1, numpy 2.4.6; shared
2-core x86_64): ``--recover-only --table 64 --size 256`` (load 5-10): RMS error 8.1e-14 of the
range after 11 LM iterations, 679 s (28 s compiling). ``--table 16 --size 48 --small-size 48``
(load 9-15, 927 s): exact null space of J is 4 for three lights (smallest/largest singular value
0.24) and, at the flat start table, 16 for one directional light (the first-order "derivative
along the light" null space; lifted to 0.5 % at the true table); three-light noise-free
recovery of a 16 x 16 table: RMS error 2.1e-14 of the range in 12 iterations; σ = 0.03 error
11 % → 6.9 % with W = 0.011. Tables in ``experiments/README.md``.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from jaxshade import Renderer  # noqa: E402
from jaxshade.fitting import (  # noqa: E402
    StackedModel,
    build_problem,
    default_solver,
    fit,
    null_modes,
    select_bump_table,
)
from jaxshade.scene.document import load_scene  # noqa: E402
from jaxshade.scene.model import Bump, DirectionalLight, PointLight  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent


def directional(azimuth_deg, elevation_deg=45.0, irradiance=1.0):
    a, e = np.radians(azimuth_deg), np.radians(elevation_deg)
    towards_light = np.array([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)])
    return DirectionalLight(-towards_light, irradiance)


def make_scene(lights, table_shape, size):
    scene = load_scene(ROOT / "data" / "bump-plane.json")
    mats = dict(scene.materials)
    b = mats["bricks"].bump
    z = np.zeros(table_shape)
    mats["bricks"] = dataclasses.replace(
        mats["bricks"], bump=Bump(z, repeat=(1.0, 1.0), scale=0.1, mode=b.mode, source=z.tolist())
    )
    return dataclasses.replace(
        scene,
        materials=mats,
        objects=scene.objects[:1],
        lights=tuple(lights),
        camera=dataclasses.replace(scene.camera, width=size, height=size),
    )


def true_table(shape, seed=3):
    h, w = shape
    rng = np.random.default_rng(seed)
    r, c = np.mgrid[0:h, 0:w]
    t = np.zeros(shape)
    for ky in range(3):
        for kx in range(3):
            ph = 2 * np.pi * (kx * c / w + ky * r / h)
            a, b = rng.normal(size=2)
            t += a * np.cos(ph) + b * np.sin(ph)
    m = null_modes(shape).reshape(-1, h * w)
    t = t.reshape(-1) - m.T @ (m @ t.reshape(-1))
    t = t.reshape(shape)
    return t / np.ptp(t)


def render_targets(scene, table, per_light=True):
    """One target per light (each light alone plus ambient), rendered with ``table``."""
    mats = dict(scene.materials)
    mats["bricks"] = dataclasses.replace(
        mats["bricks"], bump=dataclasses.replace(mats["bricks"].bump, table=table)
    )
    s = dataclasses.replace(scene, materials=mats)
    scenes = [dataclasses.replace(s, lights=(lt,)) for lt in s.lights] if per_light else [s]
    out = []
    for one in scenes:
        r = Renderer(one, dtype=jnp.float64)
        out.append(np.asarray(r(r.params0)))
    return out


def jacobian_svd(scene, tables):
    """Singular values (and right singular vectors) of d(stacked per-light images)/d(table)
    at each of ``tables`` (one compile for all)."""
    cam = scene.camera
    shapes_only = [np.zeros((cam.height, cam.width, 3))] * len(scene.lights)
    model, params0, _, _ = build_problem(scene, 0, shapes_only, 0.0)
    bare = StackedModel(model.parts)  # images only: no pinning rows

    def img(t):
        p = dataclasses.replace(params0, bump_tables=(t,))
        return jnp.ravel(bare.image(p))

    jac_fn = jax.jit(jax.jacfwd(img))
    out = []
    for table in tables:
        jac = np.asarray(jac_fn(jnp.asarray(table))).reshape(-1, table.size)
        _, s, vt = np.linalg.svd(jac, full_matrices=False)
        out.append((s, vt))
    return out


def rel_rms(table, truth, shape):
    m = null_modes(shape).reshape(-1, truth.size)

    def strip(t):
        v = np.asarray(t).reshape(-1)
        return v - m.T @ (m @ v)

    return float(np.sqrt(np.mean((strip(table) - strip(truth)) ** 2)) / np.ptp(truth))


def fit_table(scene, targets, smoothness, max_steps, model_cache=None):
    model, params0, target, modes = build_problem(scene, 0, targets, smoothness)
    if model_cache is not None:  # reuse one model (and its compiled steps) across noise draws
        model = model_cache.setdefault(smoothness, model)
    n = int(np.prod(params0.bump_tables[0].shape))
    res = fit(model, params0, target, select=select_bump_table(0),
              solver=default_solver(n, int(target.size)), max_steps=max_steps, throw=False)
    return np.asarray(res.value), res


def recover_three(three, n, size):
    """Study (2): an n x n table from three per-light noise-free targets at size²."""
    shape = (n, n)
    truth = true_table(shape)
    scene3 = make_scene(three, shape, size)
    tab, res = fit_table(scene3, render_targets(scene3, truth), 0.0, 64)
    row = dict(study="recover", case="3 directional", table=n, size=size,
               rel_rms=rel_rms(tab, truth, shape), iterations=res.iterations,
               seconds=round(res.seconds, 2), compile_seconds=round(res.compile_seconds, 2),
               converged=res.succeeded, solver=type(res.solver).__name__)
    print(row, flush=True)
    return row


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--table", type=int, default=16, help="recovery table size (square)")
    ap.add_argument("--size", type=int, default=64, help="recovery image size")
    ap.add_argument("--small-size", type=int, default=48, help="image size for SVD / noise")
    ap.add_argument("--out", default=str(ROOT / "experiments" / "out"))
    ap.add_argument("--recover-only", action="store_true",
                    help="only study (2), three lights: writes fit_bump_recover_<table>.csv")
    a = ap.parse_args()
    if a.quick:
        a.table, a.size, a.small_size = 8, 24, 24
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    t0 = time.perf_counter()
    three = [directional(0), directional(120), directional(240)]
    if a.recover_only:
        row = recover_three(three, a.table, a.size)
        with open(out / f"fit_bump_recover_{a.table}.csv", "w", newline="") as f:
            wr = csv.DictWriter(f, fieldnames=list(row))
            wr.writeheader()
            wr.writerow(row)
        print(f"wrote {out}/fit_bump_recover_{a.table}.csv in {time.perf_counter() - t0:.0f} s")
        return
    small = (8, 8)
    truth8 = true_table(small)

    # (1) identifiability: singular values of J at the truth, 8x8 table
    sv, vts = {}, {}
    flat = np.zeros(small)
    for label, lights, at in (
        ("1 directional", three[:1], {"truth": truth8, "flat": flat}),
        ("1 point", [PointLight(np.array([-3.0, -1.5, 2.5]), 8.0)], {"truth": truth8}),
        ("3 directional", three, {"truth": truth8, "flat": flat}),
    ):
        svds = jacobian_svd(make_scene(lights, small, a.small_size), list(at.values()))
        for where, (s, vt) in zip(at, svds, strict=True):
            sv[f"{label} at {where}"], vts[f"{label} at {where}"] = s, vt
            rows.append(dict(study="svd", case=f"{label} at {where} table", table=8,
                             size=a.small_size, null_1e_10=int(np.sum(s < 1e-10 * s[0])),
                             weak_1e_3=int(np.sum(s < 1e-3 * s[0])),
                             smallest_nonnull=float(s[s >= 1e-10 * s[0]][-1] / s[0])))
            print(rows[-1], flush=True)

    # (2) recovery: three per-light targets vs one light, noise-free
    rows.append(recover_three(three, a.table, a.size))
    scene1 = make_scene(three[:1], small, a.small_size)
    tab1, res1 = fit_table(scene1, render_targets(scene1, truth8), 0.0, 64)
    # split the one-light error into the well-observed span of J and the rest
    vt, s1 = vts["1 directional at flat"], sv["1 directional at flat"]
    obs = vt[s1 >= 1e-3 * s1[0]]
    m = null_modes(small).reshape(-1, 64)
    e = (tab1 - truth8).reshape(-1)
    e = e - m.T @ (m @ e)
    e_obs = obs.T @ (obs @ e)
    rows.append(dict(study="recover", case="1 directional", table=8, size=a.small_size,
                     rel_rms=rel_rms(tab1, truth8, small),
                     rel_rms_observed=float(np.sqrt(np.mean(e_obs**2)) / np.ptp(truth8)),
                     rel_rms_unobserved=float(np.sqrt(np.mean((e - e_obs) ** 2)) / np.ptp(truth8)),
                     iterations=res1.iterations, seconds=round(res1.seconds, 2),
                     converged=res1.succeeded))
    print(rows[-1], flush=True)

    # (3) error vs noise x smoothness (8x8, three lights)
    scene3s = make_scene(three, small, a.small_size)
    clean = render_targets(scene3s, truth8)
    s3 = sv["3 directional at truth"]
    s_med2 = float(np.median(s3[s3 > 1e-10 * s3[0]]) ** 2)
    rng = np.random.default_rng(11)
    weights = {"0": 0.0, "small": 0.01 * s_med2, "larger": 0.1 * s_med2}
    sigmas = (0.0, 0.003, 0.01) if a.quick else (0.0, 0.003, 0.01, 0.03)
    cache: dict = {}
    for wname, w in weights.items():
        for sigma in sigmas:
            noisy = [t + sigma * rng.normal(size=t.shape) for t in clean]
            tab, res = fit_table(scene3s, noisy, w, 64, cache)
            rows.append(dict(study="noise", case=f"W={wname}", table=8, size=a.small_size,
                             sigma=sigma, smoothness=w, rel_rms=rel_rms(tab, truth8, small),
                             iterations=res.iterations, seconds=round(res.seconds, 2)))
            print(rows[-1], flush=True)

    keys = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    with open(out / "fit_bump.csv", "w", newline="") as f:
        wr = csv.DictWriter(f, fieldnames=keys)
        wr.writeheader()
        wr.writerows(rows)

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 2, figsize=(10, 3.8))
    for label, s in sv.items():
        ax[0].semilogy(np.maximum(s / s[0], 1e-17), ".-", label=label)
    ax[0].set_xlabel("index")
    ax[0].set_ylabel("singular value / largest")
    ax[0].set_title("J = d image / d table (8x8)")
    ax[0].legend()
    for wname in weights:
        rs = [r for r in rows if r["study"] == "noise" and r["case"] == f"W={wname}"]
        ax[1].plot([r["sigma"] for r in rs], [r["rel_rms"] for r in rs], "o-", label=f"W {wname}")
    ax[1].set_xlabel("noise σ")
    ax[1].set_ylabel("RMS table error / range")
    ax[1].legend()
    fig.tight_layout()
    fig.savefig(out / "fit_bump.png", dpi=120)
    print(f"wrote {out / 'fit_bump.csv'} in {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
