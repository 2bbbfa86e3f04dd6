"""Compile time per stage of the traced image and the fit (issue 15, deliverable 4).

For each scene, the stages are jitted and lowered on their own (``jax.jit(f).lower(...)``,
then ``.compile()``), each in a fresh JAX trace cache, and JAX's own ``jax.monitoring``
durations give the split into tracing (Python → jaxpr), lowering (jaxpr → MLIR) and the
backend compile (XLA):

- ``geometry``: parameters → image positions of every vertex (planes, vertex solve, project);
- ``coverage``: exact coverage of the visible layer and of every light layer (``lax.map``);
- ``image, no bump``: the whole image with the bump tables left out of the spec;
- ``image``: the whole image (``render_image``); its excess over the previous row is bump;
- ``loss+grad``: value and gradient of the squared image error in light 0's position;
- ``solver init+step``: the fit's compiled Levenberg–Marquardt init and step (what
  ``fit-light`` compiles), with its slot-overflow test (``split_flagged``).

*run ms*: the compiled program's mean run time (for the solver, per step of a solve from a
start 0.3 units off, including the Python loop around the steps).

The persistent cache is off (``jax_compilation_cache_dir`` unset), so every compile is real.
Each stage is compiled with jaxshade's XLA options (:mod:`jaxshade.compilation.options`;
``JAXSHADE_XLA=default`` for XLA's own), as the renderer and the fit compile theirs.

    nice .venv/bin/python experiments/compile_stages.py                  # demo and site, 64²
    nice .venv/bin/python experiments/compile_stages.py --scenes demo --size 128
    nice .venv/bin/python experiments/compile_stages.py --quick           # a smoke run
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

jax.config.update("jax_enable_x64", True)

from jaxshade import Renderer  # noqa: E402
from jaxshade.compilation import options as xla_options  # noqa: E402
from jaxshade.fitting.select import select_light_position  # noqa: E402
from jaxshade.fitting.solvers import run_solve  # noqa: E402
from jaxshade.rendering.image import image_xy, render_image, slot_overflow  # noqa: E402
from jaxshade.rendering.params import RenderParams  # noqa: E402
from jaxshade.scene.document import load_scene  # noqa: E402

DATA = Path(__file__).resolve().parents[1] / "data"
EVENTS = {"/jax/core/compile/jaxpr_trace_duration": "trace",
          "/jax/core/compile/jaxpr_to_mlir_module_duration": "lower",
          "/jax/core/compile/backend_compile_duration": "compile"}  # fmt: skip
_acc = {"trace": 0.0, "lower": 0.0, "compile": 0.0}


def _on_duration(name, secs, **kw):
    if name in EVENTS:
        _acc[EVENTS[name]] += secs


jax.monitoring.register_event_duration_secs_listener(_on_duration)


def measure(fn, *args, static=()) -> dict:
    """Trace, lower and compile ``fn(*args)`` from a cleared trace cache; the seconds each."""
    jax.clear_caches()
    for k in _acc:
        _acc[k] = 0.0
    t = time.perf_counter()
    compiled = jax.jit(fn, static_argnums=static,
                       compiler_options=xla_options.compiler_options()).lower(*args).compile()
    wall = time.perf_counter() - t
    dyn = [a for i, a in enumerate(args) if i not in static]
    jax.block_until_ready(compiled(*dyn))
    t, n = time.perf_counter(), 0
    while n < 3 or time.perf_counter() - t < 0.5:  # the run time: mean of >= 0.5 s of runs
        jax.block_until_ready(compiled(*dyn))
        n += 1
    return {**_acc, "wall": wall, "run_ms": 1e3 * (time.perf_counter() - t) / n}


def _coverage(spec, arrays, params):
    xy = image_xy(spec, arrays, params)
    vis = arrays.visible
    total = spec.coverage.layer_coverage(vis.layer(vis.edges[0], vis.edge_frag[0]), xy).image()
    if arrays.lit is not None:
        lit = arrays.lit

        def one(ef):
            return spec.coverage.layer_coverage(lit.layer(*ef), xy).image()

        total = total.sum() + jax.lax.map(one, (lit.edges, lit.edge_frag)).sum()
    return total


def _solver(r: Renderer, target):
    """The fit's init+step compile, as ``fit`` builds it (one light position, LM)."""
    import optimistix as optx

    from jaxshade.fitting.residuals import residual_data

    select = select_light_position(0)
    key, dyn, apply, overflow = r.split_flagged()
    data = residual_data(target)
    p0 = r.params0

    def residual(z, a):
        d, dd = a
        return d(apply(dd, _with(p0, select, z)))

    def over(z, a):
        return overflow(a[1], _with(p0, select, z))

    jax.clear_caches()
    for k in _acc:
        _acc[k] = 0.0
    t = time.perf_counter()
    solver, ck = optx.LevenbergMarquardt(1e-8, 1e-8), ("compile_stages", id(r))
    out = run_solve(residual, solver, select(p0), (data, dyn), max_steps=1, overflow_fn=over,
                    cache_key=ck, keep_alive=r)  # fmt: skip
    m = {**_acc, "wall": time.perf_counter() - t, "fit_compile": out.compile_seconds}
    # the run time of a step: steps from a start 0.3 units off, with the compiled steps
    y0 = jax.tree_util.tree_map(lambda x: x + 0.3, select(p0))
    t = time.perf_counter()
    out = run_solve(residual, solver, y0, (data, dyn), max_steps=8, overflow_fn=over,
                    cache_key=ck, keep_alive=r)  # fmt: skip
    if out.steps and not out.overflowed:
        m["run_ms"] = 1e3 * (time.perf_counter() - t) / out.steps
    return m


def _with(params, select, z):
    import equinox as eqx

    return eqx.tree_at(select, params, z)


def _print(label: str, m: dict) -> tuple[str, dict]:
    run = f"{m['run_ms']:.1f}" if "run_ms" in m else "—"
    print(f"| {label} | {m['trace']:.2f} | {m['lower']:.2f} | {m['compile']:.2f} "
          f"| {m['wall']:.2f} | {run} |", flush=True)
    return label, m


def stages(name: str, size: int, quick: bool = False) -> list[tuple[str, dict]]:
    scene = load_scene(DATA / f"{name}.json").with_size(size)
    t = time.perf_counter()
    r = Renderer(scene, dtype=jnp.float64)
    prep = time.perf_counter() - t
    spec, (arrays, surf), _ = r.split()
    print(f"\n{name} {size}², JAXSHADE_XLA={xla_options.setting()}, {len(scene.lights)} lights, "
          f"spec layers {spec.layers}, "
          f"{spec.n_planes} planes, {spec.n_vertices} vertices, {len(spec.bumps)} bumps; "
          f"Renderer() {prep:.2f} s\n\n"
          "| stage | trace s | lower s | compile s | wall s | run ms |\n"
          "| --- | ---: | ---: | ---: | ---: | ---: |", flush=True)
    quiet = dataclasses.replace(spec, coverage=spec.coverage.quiet())
    p = r.params0
    rows = [_print("geometry", measure(image_xy, spec, arrays, p, static=(0,))),
            _print("slot overflow test", measure(slot_overflow, quiet, arrays, p, static=(0,)))]
    if quick:
        return rows
    rows.append(_print("coverage", measure(_coverage, quiet, arrays, p, static=(0,))))
    target = np.asarray(jax.jit(r)(p))
    if spec.bumps:
        nobump = dataclasses.replace(quiet, bumps=())
        q = RenderParams(p.lights, p.camera, p.ambient, p.background, ())
        rows.append(_print("image, no bump", measure(render_image, nobump, arrays, surf, q,
                                                     static=(0,))))  # fmt: skip
    rows.append(_print("image", measure(render_image, quiet, arrays, surf, p, static=(0,))))

    select = select_light_position(0)

    def loss(pos, arrays, surf, params):
        img = render_image(quiet, arrays, surf, _with(params, select, pos))
        return jnp.sum((img - target) ** 2)

    rows.append(_print("loss+grad", measure(jax.value_and_grad(loss), p.lights[0].position,
                                            arrays, surf, p)))  # fmt: skip
    rows.append(_print("solver init+step", _solver(r, target)))
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenes", default="demo,site")
    ap.add_argument("--size", type=int, default=64)
    ap.add_argument("--quick", action="store_true",
                    help="a smoke run: cube-on-floor at 16², geometry and the overflow test only")
    args = ap.parse_args(argv)
    if args.quick:
        args.scenes, args.size = "cube-on-floor", 16
    print(f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, load average "
          f"{os.getloadavg()[0]:.2f}; `experiments/compile_stages.py {' '.join(sys.argv[1:])}`")
    for name in args.scenes.split(","):
        stages(name, args.size, args.quick)
    print(f"\nload average after: {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
