"""How fast is exact sparse coverage compared with K x K point sampling (ssK)?

Question: what do the exact rasterizer's forward pass and gradient cost per frame, against
``ssK`` for K = 1, 2, 4, 8, 16, at 128², 256² and 512², for a layer of a few hundred edges; and
how large is the ssK error (mean and max absolute coverage error per pixel, against exact)?

Command:  .venv/bin/python experiments/bench_raster.py [--sizes 128 256 512] [--x64]
          [--repeat 5] [--edges 320]

Each mode is timed on the path the renderer takes: ``strategy.sized(layer, xy)`` for the static
slot bucket (numpy), then ``strategy.layer_coverage(layer, xy).shade(values, dtype)`` inside
``jit`` with a per-fragment RGB value (the renderer's shading callback, here a constant per
fragment), and its gradient. Compile time is reported separately from the steady-state time per
call (median of ``--repeat`` calls, each ended by ``jax.block_until_ready``). The layer: a 4 x 4
grid of random star-shaped (concave) polygons, scaled with the image, so the edge count is fixed
and the edge lengths grow with the image size.

Last result: see the report of the session that added this file (CPU, 2 shared cores).
"""

from __future__ import annotations

import argparse
import time

import jax
import numpy as np


def make_layer(size: int, n_edges: int, seed: int = 0):
    from jaxshade.rendering.raster import layer_from_rings

    rng = np.random.default_rng(seed)
    per = max(3, n_edges // 16)
    xs, rings = [], []
    off = 0
    cell = size / 4
    for gy in range(4):
        for gx in range(4):
            c = np.array([(gx + 0.5) * cell, (gy + 0.5) * cell])
            ang = np.sort(rng.uniform(0, 2 * np.pi, per))
            rad = rng.uniform(0.2, 0.48, per) * cell
            xs.append(c + rad[:, None] * np.stack([np.cos(ang), np.sin(ang)], 1))
            rings.append([list(range(off, off + per))])
            off += per
    lay = layer_from_rings(rings, size, size)
    return np.concatenate(xs), lay


def timed(fn, *args, repeat: int):
    t0 = time.perf_counter()
    jax.block_until_ready(fn(*args))
    first = time.perf_counter() - t0
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(*args))
        ts.append(time.perf_counter() - t0)
    med = float(np.median(ts))
    return first - med, med  # compile (first call minus a steady call), steady


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sizes", type=int, nargs="+", default=[128, 256, 512])
    p.add_argument("--ks", type=int, nargs="+", default=[1, 2, 4, 8, 16])
    p.add_argument("--edges", type=int, default=320)
    p.add_argument("--repeat", type=int, default=5)
    p.add_argument("--x64", action="store_true", help="float64 (default float32)")
    a = p.parse_args(argv)
    if a.x64:
        jax.config.update("jax_enable_x64", True)
    import jax.numpy as jnp

    from jaxshade.rendering.raster import ExactCoverage, SupersampledCoverage

    dtype = jnp.float64 if a.x64 else jnp.float32
    print(f"jax {jax.__version__}, backend {jax.default_backend()}, dtype {jnp.dtype(dtype).name}")
    hdr = (
        f"{'size':>5} {'mode':>6} {'slots':>8} {'compile_f':>9} {'fwd_ms':>8} "
        f"{'compile_g':>9} {'grad_ms':>8} {'mean_err':>9} {'max_err':>8}"
    )
    print(hdr)
    for size in a.sizes:
        xy_np, lay = make_layer(size, a.edges)
        xy = jnp.asarray(xy_np, dtype)
        colours = jnp.asarray(np.random.default_rng(2).uniform(size=(lay.n_frag, 3)), dtype)
        wts = jnp.asarray(np.random.default_rng(1).uniform(size=(size, size, 3)), dtype)
        exact_img = None
        for name, strat in [("exact", ExactCoverage())] + [
            (f"ss{k}", SupersampledCoverage(k)) for k in a.ks
        ]:
            sized = strat.sized(lay, xy_np)  # the renderer's own sizing call

            def image(p, strat=strat, sized=sized):
                cov = strat.layer_coverage(sized, p)  # the renderer's own coverage call
                return cov.shade(lambda f, c, r: colours[f], p.dtype)[0]

            fwd = jax.jit(image)
            grad = jax.jit(jax.grad(lambda p, image=image: jnp.sum(image(p) * wts)))
            cf, tf = timed(fwd, xy, repeat=a.repeat)
            cg, tg = timed(grad, xy, repeat=a.repeat)
            img = np.asarray(fwd(xy), np.float64)
            if exact_img is None:
                exact_img = img
            err = np.abs(img - exact_img)
            print(
                f"{size:>5} {name:>6} {sized.n_slots:>8} {cf:>9.2f} {tf * 1e3:>8.1f} {cg:>9.2f} "
                f"{tg * 1e3:>8.1f} {err.mean():>9.2e} {err.max():>8.2e}",
                flush=True,
            )


if __name__ == "__main__":
    main()
