"""Area lights: how exact are the JAX image and its derivatives, scene by scene?

Question: on the penumbra scenes (``jaxshade.scene.penumbra``: slab, frame with a holed
emitter, tilted emitter cut by the horizon, bumped floor, grazing light, mixed light types),
how far is (1) the JAX float64 image from the reference path's, (2) the float32 image, and
(3) each derivative — the emitter's translation, rotation, scale and radiance, an occluder's
motion, the bump table — from central differences of the reference path (which recomputes
every visible part at the moved parameters)? Errors are relative to the largest entry of the
reference image or of the finite-difference derivative; the issue's bounds are 1e-12 (image)
and 1e-6 (derivatives).

    .venv/bin/python experiments/area_light_accuracy.py [--size 32] [--scenes slab frame]
    .venv/bin/python experiments/area_light_accuracy.py --quick     # 16², slab only

Directions are fixed (translation (0.6, −0.3, 0.74), rotation (0.2, 0.5, −0.3) rad, unit
log-scale and radiance, the slab's motion (0.2, 0.7, 0.3), a seeded random bump direction);
the step h = 1e-5 (radiance: 1e-3, the image is linear in it). Writes
``experiments/out/area_light_accuracy.csv`` and prints a markdown table.

Last result: ``docs/results.md`` ("Area lights").
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import equinox as eqx  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import jaxshade as js  # noqa: E402
from jaxshade.scene import penumbra  # noqa: E402
from jaxshade.testing.area_lights import moved_area_light  # noqa: E402

OUT = Path(__file__).resolve().parent / "out"
SCENES = ("slab", "frame", "tilted", "bumped", "grazing", "mixed")


def jvp_error(renderer, select, direction, reference_at, h):
    """max |JVP − central difference| / max |central difference|, and that max."""
    p0 = renderer.params0
    x0 = select(p0)
    f = lambda v: renderer(eqx.tree_at(select, p0, v))  # noqa: E731
    jvp = np.asarray(jax.jvp(f, (x0,), (jnp.asarray(direction, dtype=x0.dtype),))[1])
    fd = (reference_at(+h) - reference_at(-h)) / (2 * h)
    scale = float(np.max(np.abs(fd)))
    return float(np.max(np.abs(jvp - fd)) / scale), scale


def measure(name: str, size: int) -> list[dict]:
    scene = getattr(penumbra, f"{name}_scene")(size)
    k = next(i for i, lt in enumerate(scene.lights) if lt.type == "area")
    rows = []

    def row(quantity, err, scale, seconds):
        rows.append({"scene": name, "size": size, "quantity": quantity, "error": err,
                     "scale": scale, "seconds": seconds})  # fmt: skip

    t = time.perf_counter()
    ref = js.render_reference(scene)
    t_ref = time.perf_counter() - t
    r = js.Renderer(scene)
    img = np.asarray(r(r.params0))
    row("image, float64", float(np.max(np.abs(img - ref)) / ref.max()), float(ref.max()), t_ref)
    r32 = js.Renderer(scene, dtype=jnp.float32)
    img32 = np.asarray(r32(r32.params0), dtype=np.float64)
    finite = bool(np.all(np.isfinite(img32)))
    row("image, float32", float(np.max(np.abs(img32 - ref)) / ref.max()) if finite else np.inf,
        float(ref.max()), float("nan"))  # fmt: skip

    d_t, d_w = np.array([0.6, -0.3, 0.74]), np.array([0.2, 0.5, -0.3])
    cases = [
        ("d/d translation", lambda p: p.lights[k].translation, d_t,
         lambda e: js.render_reference(moved_area_light(scene, k, t=e * d_t)), 1e-5),
        ("d/d rotation", lambda p: p.lights[k].rotation, d_w,
         lambda e: js.render_reference(moved_area_light(scene, k, w=e * d_w)), 1e-5),
        ("d/d log-scale", lambda p: p.lights[k].log_scale, 1.0,
         lambda e: js.render_reference(moved_area_light(scene, k, log_s=e)), 1e-5),
        ("d/d radiance", lambda p: p.lights[k].radiance, 1.0,
         lambda e: js.render_reference(
             moved_area_light(scene, k, radiance=scene.lights[k].radiance + e)),
         1e-3),
    ]  # fmt: skip
    for label, select, direction, at, h in cases:
        t = time.perf_counter()
        err, scale = jvp_error(r, select, direction, at, h)
        row(label, err, scale, time.perf_counter() - t)
    if name == "slab":  # an occluder's motion moves the penumbra
        d = np.array([0.2, 0.7, 0.3])
        rm = js.Renderer(scene, params=js.params_from_scene(scene, motions=True))
        t = time.perf_counter()
        err, scale = jvp_error(rm, lambda p: p.motions[1].translation, d,
                               lambda e: js.render_reference(
                                   scene.with_motion("slab", translation=e * d)), 1e-5)  # fmt: skip
        row("d/d slab translation", err, scale, time.perf_counter() - t)
    if name == "bumped":
        table = np.asarray(r.params0.bump_tables[0])
        direction = np.random.default_rng(2).normal(size=table.shape)

        def at(e):
            m = scene.materials["floor"]
            bump = dataclasses.replace(m.bump, table=table + e * direction, source=None)
            mats = {**scene.materials, "floor": dataclasses.replace(m, bump=bump)}
            return js.render_reference(dataclasses.replace(scene, materials=mats))

        t = time.perf_counter()
        err, scale = jvp_error(r, lambda p: p.bump_tables[0], direction, at, 1e-5)
        row("d/d bump table", err, scale, time.perf_counter() - t)
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=32)
    ap.add_argument("--scenes", nargs="+", default=list(SCENES), choices=SCENES)
    ap.add_argument("--quick", action="store_true", help="16², the slab only")
    ap.add_argument("--out", type=Path, default=OUT / "area_light_accuracy.csv")
    a = ap.parse_args(argv)
    if a.quick:
        a.size, a.scenes = 16, ["slab"]
    rows = [x for name in a.scenes for x in measure(name, a.size)]
    a.out.parent.mkdir(parents=True, exist_ok=True)
    with open(a.out, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    quantities = list(dict.fromkeys(x["quantity"] for x in rows))
    print("| scene | " + " | ".join(quantities) + " |")
    print("| --- |" + " ---: |" * len(quantities))
    for name in a.scenes:
        got = {x["quantity"]: x["error"] for x in rows if x["scene"] == name}
        print(f"| {name} | " + " | ".join(f"{got[q]:.1e}" if q in got else "—"
                                          for q in quantities) + " |")  # fmt: skip
    worst = max(x["error"] for x in rows if x["quantity"].startswith("d/d"))
    print(f"\nworst derivative error: {worst:.2e} of the largest entry; wrote {a.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
