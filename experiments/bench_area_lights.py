"""Area lights: how long the exact soft shadows take, stage by stage.

Question: for a 256 × 256 image of a scene with one area light and a handful of occluders,
how long do (1) the clipper's per-pixel visible parts (numpy + shapely), (2) a warm JAX
forward render and (3) a warm value-and-gradient take, and are point-light scenes as fast as
before? The targets (issue "area lights"): per-pixel topology ≤ 2 s on 2 CPUs, forward
≤ 0.1 s warm, value-and-gradient ≤ 0.3 s warm.

    .venv/bin/python experiments/bench_area_lights.py [--size 256] [--scenes slab frame mixed]
    .venv/bin/python experiments/bench_area_lights.py --quick      # 32², one scene (a smoke)

Each stage is timed in this process: the topology (``jaxshade.rendering.area.area_topology``
for every area light, the camera topology given), the renderer's construction, the first
render (trace + compile), then the median of ``--repeat`` warm forward renders and warm
``jax.value_and_grad`` of the image's sum of squares with respect to every area light's
translation and radiance (what a fit of the emitter differentiates). ``--point`` adds the
point-light scene ``data/cube-on-floor.json`` (forward and value-and-grad with respect to the
light's position) so that its times can be compared with an older checkout run the same way
(``--point-only``). Writes ``experiments/out/bench_area_lights.csv`` and prints a markdown
table.

Last result: ``experiments/README.md`` ("Area lights: speed").
"""

from __future__ import annotations

import argparse
import csv
import statistics
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import jaxshade as js  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "experiments" / "out"


def _median_time(fn, repeat: int) -> float:
    ts = []
    for _ in range(repeat):
        t = time.perf_counter()
        jax.block_until_ready(fn())
        ts.append(time.perf_counter() - t)
    return statistics.median(ts)


def _renderer(scene, **kw):
    """(renderer, its params0, a jitted render, build s, first render s)."""
    t = time.perf_counter()
    r = js.Renderer(scene, **kw)
    t_build = time.perf_counter() - t
    p0 = r.params0
    t = time.perf_counter()
    jax.block_until_ready(r(p0))
    t_first = time.perf_counter() - t
    render = jax.jit(lambda p: r(p))
    jax.block_until_ready(render(p0))
    return r, p0, render, t_build, t_first


def bench_area(name: str, size: int, repeat: int) -> dict:
    from jaxshade.rendering.area import area_lights, area_topology
    from jaxshade.scene import penumbra

    scene = getattr(penumbra, f"{name}_scene")(size)
    topo = js.compute_topology(scene)
    t = time.perf_counter()
    tops = [area_topology(scene, topo, k) for k in area_lights(scene)]
    t_topo = time.perf_counter() - t
    r, p0, render, t_build, t_first = _renderer(scene, topology=topo)
    ks = area_lights(scene)

    import equinox as eqx

    def pick(p):
        return tuple(x for k in ks for x in (p.lights[k].translation, p.lights[k].radiance))

    def loss(v):
        return jnp.sum(r(eqx.tree_at(pick, p0, v)) ** 2)

    v0 = pick(p0)
    vg = jax.jit(jax.value_and_grad(loss))
    jax.block_until_ready(vg(v0))
    status = np.concatenate([a.parts.status for a in tops])
    return {
        "scene": name, "size": size, "samples": int(status.size),
        "clipped": int(np.sum(status == 2)), "topology_s": t_topo, "build_s": t_build,
        "first_s": t_first, "forward_s": _median_time(lambda: render(p0), repeat),
        "value_and_grad_s": _median_time(lambda: vg(v0), repeat),
    }  # fmt: skip


def bench_point(size: int, repeat: int) -> dict:
    """The point-light scene, with only public names (so an older checkout runs it too)."""
    import equinox as eqx

    scene = js.load_scene(ROOT / "data" / "cube-on-floor.json").with_size(size)
    r, p0, render, t_build, t_first = _renderer(scene)

    def loss(pos):
        return jnp.sum(r(eqx.tree_at(lambda q: q.lights[0].position, p0, pos)) ** 2)

    vg = jax.jit(jax.value_and_grad(loss))
    x0 = p0.lights[0].position
    jax.block_until_ready(vg(x0))
    return {"scene": "cube-on-floor (point)", "size": size, "samples": 0, "clipped": 0,
            "topology_s": float("nan"), "build_s": t_build, "first_s": t_first,
            "forward_s": _median_time(lambda: render(p0), repeat),
            "value_and_grad_s": _median_time(lambda: vg(x0), repeat)}  # fmt: skip


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=256)
    ap.add_argument("--scenes", nargs="+", default=["slab", "frame", "mixed"])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--point", action="store_true", help="also the point-light scene")
    ap.add_argument("--point-only", action="store_true", help="only the point-light scene")
    ap.add_argument("--quick", action="store_true", help="32², one scene, 2 repeats")
    ap.add_argument("--out", type=Path, default=OUT / "bench_area_lights.csv")
    a = ap.parse_args(argv)
    if a.quick:
        a.size, a.scenes, a.repeat = 32, ["slab"], 2
    rows = [] if a.point_only else [bench_area(n, a.size, a.repeat) for n in a.scenes]
    if a.point or a.point_only:
        rows.append(bench_point(a.size, a.repeat))
    a.out.parent.mkdir(parents=True, exist_ok=True)
    with open(a.out, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    print("| scene | size | samples (clipped) | topology s | build s | first s | forward s | "
          "value+grad s |\n| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    for r in rows:
        print(f"| {r['scene']} | {r['size']}² | {r['samples']} ({r['clipped']}) | "
              f"{r['topology_s']:.2f} | {r['build_s']:.2f} | {r['first_s']:.2f} | "
              f"{r['forward_s']:.3f} | {r['value_and_grad_s']:.3f} |")
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
