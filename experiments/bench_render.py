"""How fast is the JAX renderer, forward and with its gradient, against the reference path?

Question: after compilation, what do one forward render and one ``jax.value_and_grad`` of a
sum-of-squares loss with respect to light 0 cost at 128², 256² and 512², for the demo scene
(19 polygons, a bump-mapped floor, a point and a directional light) and the site scene
(``data/site.json``, 721 polygons, one directional light); how much faster is that than the
numpy + shapely reference path (``render_reference``) on the same scene in the same run
(target ≥ 100x); and what does float32 save against float64? Targets on this CPU after
compilation: 256² demo forward ≤ 50 ms, value_and_grad ≤ 150 ms (issue 5 item 5).

Command:  .venv/bin/python experiments/bench_render.py [--quick] [--sizes 128 256 512]
          [--scenes demo site] [--repeat 7] [--ref-repeat 3] [--ref-max-size 512]
          [--profile | --profile-only] [--out experiments/out]

Measures, per (scene, size, dtype): setup (clipper + renderer build, numpy), compile time of
the forward pass and of value_and_grad (first call minus a steady call), steady time (median of
``--repeat`` calls, each ended by ``jax.block_until_ready``), the reference render (median of
``--ref-repeat``) and the reference gradient (central differences of the reference: 6 renders,
timed once), and max |JAX − reference| as a sanity check. "Light 0's position" is the position
of a point light, the travel direction of a directional light (the site's only light).
``--profile`` times the stages of the 256² demo render separately (geometry, raster per layer,
the rest: shading and compositing), forward and value_and_grad, by jitting each piece on its own.

Writes ``<out>/bench_render.csv`` (and ``bench_render_profile.csv``) and prints markdown tables.

Last result: ``experiments/README_render.md`` (2026-12-14, jax 0.10.2, 2 shared Xeon cores):
256² demo forward 42 ms, value_and_grad 70 ms (float64, quiet machine); 6–18x faster than the
reference forward, 23–62x for the gradient against its finite differences (target 100x missed);
shading and compositing are ~85 % of the frame, exact rasterization ~13 %.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import datetime
import os
import platform
import time
from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "data"


# ---- environment ---------------------------------------------------------------------------
def machine_header() -> list[str]:
    """Lines naming the machine (cores, CPU model), the library versions and the date."""
    import jaxlib
    import shapely

    model = platform.processor() or "unknown"
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    model = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    ncpu = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    try:
        load = "load average {:.2f} {:.2f} {:.2f}".format(*os.getloadavg())
    except OSError:
        load = "load average unknown"
    return [
        f"date: {datetime.datetime.now().isoformat(timespec='seconds')}",
        f"machine: nproc {ncpu}, {model}, {load}, backend {jax.default_backend()}",
        f"versions: jax {jax.__version__}, jaxlib {jaxlib.__version__}, numpy {np.__version__}, "
        f"shapely {shapely.__version__}, GEOS {shapely.geos_version_string}",
    ]


# ---- scenes and parameters -----------------------------------------------------------------
def load_bench_scene(name: str):
    """``demo`` (the embedded demo, with its bump), or a data scene by file stem (``site``)."""
    from jaxshade.scene.document import load_scene
    from jaxshade.scene.generators import demo_scene

    if name == "demo":
        return demo_scene()
    path = DATA / f"{name}.json"
    if not path.exists():
        raise ValueError(f"bench scene {name!r}: expected 'demo' or a file {path}")
    return load_scene(path)


def resized(scene, size: int):
    """The scene with a size x size camera (same view): ``scene.with_size(size)``, kept for the
    experiments that import it."""
    return scene.with_size(size)


def _light0_leaf(p):
    """Light 0's position (point light) or travel direction (directional light)."""
    light = p.lights[0]
    return light.position if hasattr(light, "position") else light.direction


def light0(params):
    """The (3,) array the benchmarks differentiate: see :func:`_light0_leaf`."""
    return _light0_leaf(params)


def with_light0(params, value):
    """``params`` with light 0's position / direction replaced by ``value``."""
    return eqx.tree_at(_light0_leaf, params, value)


def reference_light0_override(scene, value):
    """The ``lights=`` override of ``render_reference`` that moves light 0 to ``value``."""
    return {0: np.asarray(value, dtype=np.float64)}


# ---- timing ---------------------------------------------------------------------------------
def timed(fn, *args, repeat: int) -> tuple[float, float]:
    """(compile seconds, steady seconds): first call minus a steady call, and the median of
    ``repeat`` further calls, each ended by ``jax.block_until_ready``."""
    t0 = time.perf_counter()
    jax.block_until_ready(fn(*args))
    first = time.perf_counter() - t0
    ts = []
    for _ in range(max(1, repeat)):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(*args))
        ts.append(time.perf_counter() - t0)
    med = float(np.median(ts))
    return max(first - med, 0.0), med


def timed_numpy(fn, *args, repeat: int) -> tuple[float, object]:
    """(median seconds over ``repeat`` calls, last result) of a plain (numpy) function."""
    ts, out = [], None
    for _ in range(max(1, repeat)):
        t0 = time.perf_counter()
        out = fn(*args)
        ts.append(time.perf_counter() - t0)
    return float(np.median(ts)), out


def sum_squares_loss(renderer):
    """``v -> Σ_p |I(p)|²`` with light 0 at ``v`` (v: (3,) array), for value_and_grad."""
    p0 = renderer.params0

    def loss(v):
        return jnp.sum(renderer(with_light0(p0, v)) ** 2)

    return loss


def reference_fd_gradient(scene, topo, v, h: float) -> np.ndarray:
    """Central differences of Σ_p |I_ref(p)|² in light 0 (6 reference renders), step h."""
    from jaxshade.reference import render_reference

    g = np.zeros(3)
    for i in range(3):
        e = np.zeros(3)
        e[i] = h
        lp = np.sum(render_reference(scene, topo, lights=reference_light0_override(scene, v + e))
                    ** 2)
        lm = np.sum(render_reference(scene, topo, lights=reference_light0_override(scene, v - e))
                    ** 2)
        g[i] = (lp - lm) / (2 * h)
    return g


# ---- the benchmark --------------------------------------------------------------------------
def bench_case(scene, name: str, size: int, dtype, repeat: int, ref_repeat: int,
               with_reference: bool) -> dict:
    """One row: the timings of ``scene`` at ``size``² in ``dtype`` (see the module docstring)."""
    from jaxshade import Renderer
    from jaxshade.reference import render_reference
    from jaxshade.topology import compute_topology

    scene = scene.with_size(size)
    t0 = time.perf_counter()
    topo = compute_topology(scene)
    t_topo = time.perf_counter() - t0
    t0 = time.perf_counter()
    r = Renderer(scene, topo, dtype=dtype)
    t_build = time.perf_counter() - t0
    p = r.params0
    fwd_c, fwd = timed(r, p, repeat=repeat)
    vg = jax.jit(jax.value_and_grad(sum_squares_loss(r)))
    v0 = light0(p)
    vg_c, vgt = timed(vg, v0, repeat=repeat)
    row = {
        "scene": name,
        "size": size,
        "polygons": len(scene.flat_polygons()),
        "dtype": jnp.dtype(dtype).name,
        "topology_s": t_topo,
        "build_s": t_build,
        "fwd_compile_s": fwd_c,
        "fwd_ms": 1e3 * fwd,
        "vg_compile_s": vg_c,
        "vg_ms": 1e3 * vgt,
        "ref_ms": float("nan"),
        "ref_grad_ms": float("nan"),
        "fwd_speedup": float("nan"),
        "grad_speedup": float("nan"),
        "max_abs_vs_ref": float("nan"),
        "grad_rel_vs_ref_fd": float("nan"),
    }
    if with_reference:
        t_ref, ref = timed_numpy(render_reference, scene, topo, repeat=ref_repeat)
        img = np.asarray(r(p), dtype=np.float64)
        vnp = np.asarray(v0, dtype=np.float64)
        t0 = time.perf_counter()
        # step: 1e-4 of the light vector's scale keeps the topology fixed for these scenes
        g_ref = reference_fd_gradient(scene, topo, vnp, 1e-4 * max(1.0, np.linalg.norm(vnp)))
        t_ref_g = time.perf_counter() - t0
        _, g_jax = vg(v0)
        g_jax = np.asarray(g_jax, dtype=np.float64)
        row.update(
            ref_ms=1e3 * t_ref,
            ref_grad_ms=1e3 * t_ref_g,
            fwd_speedup=t_ref / fwd,
            grad_speedup=t_ref_g / vgt,
            max_abs_vs_ref=float(np.max(np.abs(img - ref))),
            grad_rel_vs_ref_fd=float(np.linalg.norm(g_jax - g_ref) / np.linalg.norm(g_ref)),
        )
    return row


COLUMNS = (
    ("scene", "scene", "{}"),
    ("size", "size", "{}²"),
    ("dtype", "dtype", "{}"),
    ("topology_s", "clipper s", "{:.2f}"),
    ("fwd_compile_s", "fwd compile s", "{:.1f}"),
    ("fwd_ms", "fwd ms", "{:.1f}"),
    ("vg_compile_s", "v&g compile s", "{:.1f}"),
    ("vg_ms", "v&g ms", "{:.1f}"),
    ("ref_ms", "ref ms", "{:.0f}"),
    ("ref_grad_ms", "ref FD grad ms", "{:.0f}"),
    ("fwd_speedup", "fwd speed-up", "{:.1f}x"),
    ("grad_speedup", "grad speed-up", "{:.1f}x"),
    ("max_abs_vs_ref", "max abs vs ref", "{:.1e}"),
    ("grad_rel_vs_ref_fd", "grad rel vs ref FD", "{:.1e}"),
)


def markdown_table(rows: list[dict], columns=COLUMNS) -> str:
    """A markdown table of ``rows`` with ``columns`` = (key, header, format); NaN prints '—'."""
    lines = [
        "| " + " | ".join(h for _, h, _ in columns) + " |",
        "|" + "|".join("---" for _ in columns) + "|",
    ]
    for row in rows:
        cells = []
        for key, _, fmt in columns:
            v = row.get(key, "")
            if isinstance(v, float) and not np.isfinite(v):
                cells.append("—")
            else:
                cells.append(fmt.format(v))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def write_csv(rows: list[dict], path: Path, header: list[str]) -> None:
    """``rows`` as CSV at ``path``, preceded by ``# header`` comment lines."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as f:
        for line in header:
            f.write(f"# {line}\n")
        w = csv.DictWriter(f, fieldnames=list(rows[0].keys()))
        w.writeheader()
        for row in rows:
            w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in row.items()})


# ---- stage profile ----------------------------------------------------------------------------
def profile_stages(scene, size: int, dtype, repeat: int) -> list[dict]:
    """Forward and value_and_grad time of each stage of one render, each jitted on its own.

    Stages, built from public pieces only: ``geometry`` (plane equations, vertex solves and
    projection, light 0 -> image xy: ``Renderer.vertices`` + ``geometry.project``), ``raster``
    of each layer (``Renderer.layers()`` and ``coverage.layer_coverage``, the renderer's own
    layers and call: the VISIBLE fragments, then each light's VISLIT fragments: xy -> sparse
    coverage, padded as the renderer pads them), and ``total`` (the renderer). ``shading + rest``
    is total minus the others: shading at pixel centres, scatter of boundary cells, compositing.
    Each stage's gradient is of Σ(output · fixed random cotangent) w.r.t. its input.
    """
    from jaxshade import Renderer
    from jaxshade.rendering.camera import project
    from jaxshade.topology import compute_topology

    scene = scene.with_size(size)
    topo = compute_topology(scene)
    r = Renderer(scene, topo, dtype=dtype)
    p0 = r.params0
    h, w = scene.camera.height, scene.camera.width
    rng = np.random.default_rng(0)
    rows: list[dict] = []

    def stage(name, f, x):
        out = jax.eval_shape(f, x)
        cot = jax.tree.map(lambda s: jnp.asarray(rng.standard_normal(s.shape), s.dtype), out)

        def scalar(x):
            return sum(jnp.sum(a * c) for a, c in zip(jax.tree.leaves(f(x)), jax.tree.leaves(cot),
                                                        strict=True))

        fc, ft = timed(jax.jit(f), x, repeat=repeat)
        gc, gt = timed(jax.jit(jax.value_and_grad(scalar)), x, repeat=repeat)
        rows.append({"stage": name, "fwd_compile_s": fc, "fwd_ms": 1e3 * ft,
                     "vg_compile_s": gc, "vg_ms": 1e3 * gt})
        return rows[-1]

    def geometry(v):
        p = with_light0(p0, v)
        return project(r.vertices(p), p.camera, w, h)[0]

    v0 = light0(p0)
    parts = [stage("geometry", geometry, v0)]
    xy = jax.jit(geometry)(v0)
    labels = ["visible"] + [f"light {k} vislit" for k in range(len(scene.lights))]
    for label, lay in zip(labels, r.layers(), strict=True):  # the renderer's own layers

        def cov(xy, lay=lay):
            return r.coverage.layer_coverage(lay, xy).cell_cov  # the renderer's own call

        n_e = int(np.sum(np.asarray(lay.edge_frag) >= 0))
        parts.append(stage(f"raster {label} ({lay.n_frag} frags, {n_e} edges, "
                           f"{lay.n_slots} slots)", cov, xy))

    tot = stage("total (renderer)", lambda v: r(with_light0(p0, v)), v0)
    rest = {"stage": "shading + rest (total − above)", "fwd_compile_s": float("nan"),
            "vg_compile_s": float("nan")}
    for key in ("fwd_ms", "vg_ms"):
        rest[key] = tot[key] - sum(q[key] for q in parts)
    rows.insert(len(rows) - 1, rest)
    if any(m.bump is not None for m in scene.materials.values()):
        # the same scene with its bump tables removed: what the bump lookups cost
        flat = dataclasses.replace(scene, materials={
            k: dataclasses.replace(m, bump=None) for k, m in scene.materials.items()})
        rf = Renderer(flat, topo, dtype=dtype)
        stage("total, same scene without bump maps", lambda v: rf(with_light0(rf.params0, v)),
              light0(rf.params0))
    return rows


PROFILE_COLUMNS = (
    ("stage", "stage", "{}"),
    ("fwd_compile_s", "fwd compile s", "{:.1f}"),
    ("fwd_ms", "fwd ms", "{:.1f}"),
    ("vg_compile_s", "v&g compile s", "{:.1f}"),
    ("vg_ms", "v&g ms", "{:.1f}"),
)


def main(argv=None) -> list[dict]:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sizes", type=int, nargs="+", default=[128, 256, 512])
    p.add_argument("--scenes", nargs="+", default=["demo", "site"])
    p.add_argument("--dtypes", nargs="+", default=["float64", "float32"],
                   choices=["float64", "float32"])
    p.add_argument("--repeat", type=int, default=7, help="steady-state calls (median)")
    p.add_argument("--ref-repeat", type=int, default=3, help="reference renders (median)")
    p.add_argument("--ref-max-size", type=int, default=512,
                   help="skip the reference above this size (reported as —)")
    p.add_argument("--profile", action="store_true", help="stage profile of the 256² demo")
    p.add_argument("--profile-only", action="store_true", help="only the stage profile")
    p.add_argument("--quick", action="store_true",
                   help="smoke run: demo at 32², float64, 2 repeats")
    p.add_argument("--out", type=Path, default=ROOT / "experiments" / "out")
    a = p.parse_args(argv)
    if a.quick:
        a.sizes, a.scenes, a.dtypes, a.repeat, a.ref_repeat = [32], ["demo"], ["float64"], 2, 1
    jax.config.update("jax_enable_x64", True)  # float32 cases pass dtype= explicitly

    header = machine_header()
    print("\n".join(header))
    rows = []
    for name in [] if a.profile_only else a.scenes:
        base = load_bench_scene(name)
        for size in a.sizes:
            for dt in a.dtypes:
                # the reference is float64 whatever the JAX dtype: measure it once per size
                with_ref = size <= a.ref_max_size and dt == a.dtypes[0]
                row = bench_case(base, name, size, jnp.dtype(dt), a.repeat, a.ref_repeat,
                                 with_ref)
                rows.append(row)
                print(markdown_table([row]).splitlines()[-1], flush=True)
    if rows:
        print("\n" + markdown_table(rows))
        write_csv(rows, a.out / "bench_render.csv", header)
    if a.profile or a.profile_only:
        size = a.sizes[0] if len(a.sizes) == 1 else 256
        prof = profile_stages(load_bench_scene("demo"), size, jnp.float64, a.repeat)
        print(f"\nstage profile, demo {size}², float64 (each stage jitted on its own):\n")
        print(markdown_table(prof, PROFILE_COLUMNS))
        write_csv(prof, a.out / "bench_render_profile.csv", header)
    return rows


if __name__ == "__main__":
    main()
