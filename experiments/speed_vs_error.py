"""What does point sampling (``ssK``) buy in speed, and what does it cost in image and gradient
error, against exact coverage; and what does float32 cost against float64?

Question: on the demo scene and on cube-on-floor at 128², for ``exact`` and ``ss1, ss2, ss4,
ss8, ss16`` (float64), and ``exact`` in float32: how far is each image from the exact float64
image (max and mean |diff|, PSNR with peak 1), how far is each gradient of a fitting loss with
respect to light 0 from the exact gradient (relative error, cosine, magnitude ratio), and what
do the forward pass and ``value_and_grad`` cost? Point sampling has zero coverage gradient, so
its gradient keeps only the shading term and misses everything the moving shadow edges
contribute; this shows by how much (issue 5 item 5, issue 8 item 5).

The loss is a fit to a target made from known parameters: the exact float64 image with light
0 moved by ``--offset`` (scene units, along +x then normalised scale), L(v) = Σ_p |I(v) − T|²,
differentiated at the scene's own light 0 (position of a point light, travel direction of a
directional light). The exact gradient is checked against central differences of the
reference path (``render_reference``), so the yardstick itself is independent.

Command:  .venv/bin/python experiments/speed_vs_error.py [--quick] [--size 128]
          [--scenes demo cube-on-floor] [--modes exact ss1 ss2 ss4 ss8 ss16] [--repeat 7]
          [--out experiments/out]

Writes ``<out>/speed_vs_error.csv`` and ``<out>/speed_vs_error.png`` (error against time,
log-log, one marker per mode) and prints a markdown table.

Last result: ``experiments/README_render.md`` (2026-12-14, jax 0.10.2, 2 shared Xeon cores):
exact (13 ms at 128² on the demo) beats every ssK but ss1 in time; ssK image error falls
~x0.3 per doubling of K, but its gradient error stays at 0.3–0.56 for every K (too short by the
shadow edges' share); float32 exact is ~1e-5 off.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_render import (  # noqa: E402  (a sibling script, not a package)
    ROOT,
    light0,
    load_bench_scene,
    machine_header,
    markdown_table,
    reference_light0_override,
    resized,
    timed,
    with_light0,
    write_csv,
)


# ---- metrics (plain numpy; tested on their own) -----------------------------------------------
def image_errors(img, ref, peak: float = 1.0) -> dict:
    """max and mean |img − ref| and PSNR = 10 log10(peak² / MSE) in dB (inf when equal)."""
    d = np.asarray(img, np.float64) - np.asarray(ref, np.float64)
    mse = float(np.mean(d * d))
    psnr = float("inf") if mse == 0.0 else 10.0 * np.log10(peak * peak / mse)
    return {"img_max_abs": float(np.max(np.abs(d))), "img_mean_abs": float(np.mean(np.abs(d))),
            "psnr_db": psnr}


def gradient_errors(g, g_ref) -> dict:
    """|g − g_ref| / |g_ref|, cos(g, g_ref) and |g| / |g_ref| (g_ref must be non-zero)."""
    g = np.asarray(g, np.float64)
    g_ref = np.asarray(g_ref, np.float64)
    n_ref = float(np.linalg.norm(g_ref))
    if not n_ref > 0:
        raise ValueError(f"gradient_errors: reference gradient must be non-zero, got {g_ref}")
    n = float(np.linalg.norm(g))
    cos = float(np.dot(g, g_ref) / (n * n_ref)) if n > 0 else 0.0
    return {"grad_rel_err": float(np.linalg.norm(g - g_ref)) / n_ref, "grad_cos": cos,
            "grad_mag_ratio": n / n_ref}


# ---- the study ------------------------------------------------------------------------------
def fit_loss(renderer, target):
    """``v -> Σ_p |I(v) − target|²`` with light 0 at ``v``."""
    p0 = renderer.params0
    t = jnp.asarray(target, renderer.dtype)

    def loss(v):
        return jnp.sum((renderer(with_light0(p0, v)) - t) ** 2)

    return loss


def reference_fd_fit_gradient(scene, topo, v, target, h: float) -> np.ndarray:
    """Central differences of Σ_p |I_ref(v) − target|² in light 0 (6 reference renders)."""
    from jaxshade.reference import render_reference

    def loss(u):
        img = render_reference(scene, topo, lights=reference_light0_override(scene, u))
        return float(np.sum((img - target) ** 2))

    g = np.zeros(3)
    for i in range(3):
        e = np.zeros(3)
        e[i] = h
        g[i] = (loss(v + e) - loss(v - e)) / (2 * h)
    return g


def prepare_scene(name: str, size: int, offset: float, repeat: int) -> dict:
    """The yardsticks of one scene: the exact float64 renderer (its forward timed first), its
    image, the fitting target and the reference-FD gradient of the loss."""
    from jaxshade.params import scene_with_params
    from jaxshade.render import Renderer
    from jaxshade.topology import compute_topology

    scene = resized(load_bench_scene(name), size)
    topo = compute_topology(scene)
    exact = Renderer(scene, topo, dtype=jnp.float64)
    p0 = exact.params0
    # time the exact forward first: every later renderer of the same size bucket shares its
    # compiled function, so this is the only honest place to see its compile time
    exact_fwd = timed(exact, p0, repeat=repeat)
    v0 = np.asarray(light0(p0), np.float64)
    # target from known parameters: light 0 moved by `offset` x its scale along a fixed axis
    v_true = v0 + offset * max(1.0, float(np.linalg.norm(v0))) * np.array([1.0, 0.5, 0.0])
    p_true = with_light0(p0, jnp.asarray(v_true))
    target = np.asarray(Renderer(scene, compute_topology(scene_with_params(scene, p_true)))(p_true))
    h = 1e-4 * max(1.0, float(np.linalg.norm(v0)))
    return {"name": name, "size": size, "scene": scene, "topo": topo, "exact": exact,
            "exact_fwd": exact_fwd, "img_ex": np.asarray(exact(p0)), "target": target,
            "g_fd": reference_fd_fit_gradient(scene, topo, v0, target, h), "g_ex": None}


def measure(ctx: dict, mode: str, dt: str, repeat: int) -> dict:
    """One row: ``mode`` (``exact`` or ``ssK``) in dtype ``dt`` on the prepared scene ``ctx``.

    The exact float64 row of a scene must come first: it sets the scene's exact gradient.
    """
    from jaxshade.raster import SupersampledCoverage
    from jaxshade.render import Renderer

    dtype = jnp.dtype(dt)
    scene, topo, exact = ctx["scene"], ctx["topo"], ctx["exact"]
    if mode == "exact":
        r = exact if dt == "float64" else Renderer(scene, topo, dtype=dtype)
    else:
        r = Renderer(scene, topo, coverage=SupersampledCoverage(int(mode[2:])), dtype=dtype)
    p = r.params0
    fwd_c, fwd = ctx["exact_fwd"] if r is exact else timed(r, p, repeat=repeat)
    vg = jax.jit(jax.value_and_grad(fit_loss(r, ctx["target"])))
    vg_c, vgt = timed(vg, light0(p), repeat=repeat)
    img = np.asarray(r(p), np.float64)
    g = np.asarray(vg(light0(p))[1], np.float64)
    if r is exact:
        ctx["g_ex"] = g
    if ctx["g_ex"] is None:
        raise ValueError(f"measure: run ('exact', 'float64') on {ctx['name']!r} before {mode!r}")
    row = {"scene": ctx["name"], "size": ctx["size"], "mode": mode, "dtype": dt,
           "fwd_compile_s": fwd_c, "fwd_ms": 1e3 * fwd, "vg_compile_s": vg_c, "vg_ms": 1e3 * vgt}
    row.update(image_errors(img, ctx["img_ex"]))
    row.update(gradient_errors(g, ctx["g_ex"]))
    row["grad_rel_vs_ref_fd"] = gradient_errors(g, ctx["g_fd"])["grad_rel_err"]
    row["grad"] = " ".join(f"{x:.5g}" for x in g)
    return row


COLUMNS = (
    ("scene", "scene", "{}"),
    ("mode", "mode", "{}"),
    ("dtype", "dtype", "{}"),
    ("fwd_ms", "fwd ms", "{:.1f}"),
    ("vg_ms", "v&g ms", "{:.1f}"),
    ("fwd_compile_s", "fwd compile s", "{:.1f}"),
    ("vg_compile_s", "v&g compile s", "{:.1f}"),
    ("img_max_abs", "img max abs", "{:.1e}"),
    ("img_mean_abs", "img mean abs", "{:.1e}"),
    ("psnr_db", "PSNR dB", "{:.1f}"),
    ("grad_rel_err", "grad rel err", "{:.1e}"),
    ("grad_cos", "grad cos", "{:.3f}"),
    ("grad_mag_ratio", "grad |g|/|g_ex|", "{:.3f}"),
    ("grad_rel_vs_ref_fd", "grad rel vs ref FD", "{:.1e}"),
)


def plot(rows: list[dict], path: Path) -> None:
    """Two log-log panels: image mean |diff| vs forward time, gradient relative error vs
    value_and_grad time; one marker per mode, one colour per scene; exact float64 (error 0)
    as a dashed vertical line at its time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    markers = {"exact": "*", "ss1": "o", "ss2": "s", "ss4": "^", "ss8": "D", "ss16": "v"}
    scenes = list(dict.fromkeys(r["scene"] for r in rows))
    colours = dict(zip(scenes, plt.rcParams["axes.prop_cycle"].by_key()["color"], strict=False))
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5))
    panels = (("fwd_ms", "img_mean_abs", "forward time (ms)", "image mean |diff| vs exact"),
              ("vg_ms", "grad_rel_err", "value_and_grad time (ms)",
               "gradient relative error vs exact"))
    for ax, (tx, ey, xl, yl) in zip(axes, panels, strict=True):
        for r in rows:
            c = colours[r["scene"]]
            if r["mode"] == "exact" and r["dtype"] == "float64":
                ax.axvline(r[tx], color=c, ls="--", lw=1)
                continue
            label = f"{r['scene']} {r['mode']}" + (" f32" if r["dtype"] == "float32" else "")
            mk = "P" if r["dtype"] == "float32" else markers.get(r["mode"], "x")
            ax.loglog(r[tx], max(r[ey], 1e-17), mk, color=c, ms=8, label=label)
            ax.annotate(r["mode"] + (" f32" if r["dtype"] == "float32" else ""),
                        (r[tx], max(r[ey], 1e-17)), fontsize=7, xytext=(4, 3),
                        textcoords="offset points")
        ax.set_xlabel(xl)
        ax.set_ylabel(yl)
        ax.grid(True, which="both", alpha=0.3)
    if axes[1].get_legend_handles_labels()[0]:  # the first rows are all exact float64
        axes[1].legend(fontsize=6, ncol=2, loc="best")
    fig.suptitle(f"coverage modes at {rows[0]['size']}² (dashed: exact float64, error 0)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None) -> list[dict]:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--size", type=int, default=128)
    p.add_argument("--scenes", nargs="+", default=["demo", "cube-on-floor"])
    p.add_argument("--modes", nargs="+", default=["exact", "ss1", "ss2", "ss4", "ss8", "ss16"])
    p.add_argument("--offset", type=float, default=0.05,
                   help="target light offset, as a fraction of |light 0| (at least 1 unit)")
    p.add_argument("--repeat", type=int, default=7)
    p.add_argument("--no-float32", action="store_true", help="leave out exact float32")
    p.add_argument("--quick", action="store_true",
                   help="smoke run: demo at 24², exact and ss2, float64 only, 2 repeats")
    p.add_argument("--out", type=Path, default=ROOT / "experiments" / "out")
    a = p.parse_args(argv)
    if a.quick:
        a.size, a.scenes, a.modes, a.repeat = 24, ["demo"], ["exact", "ss2"], 2
        a.no_float32 = True
    if a.modes[0] != "exact":
        raise ValueError(f"--modes must start with 'exact' (the yardstick), got {a.modes}")
    jax.config.update("jax_enable_x64", True)

    header = machine_header()
    print("\n".join(header))
    ctxs = [prepare_scene(name, a.size, a.offset, a.repeat) for name in a.scenes]
    # cheap cases first, the largest K last, so an interrupted run keeps most of its rows
    cases = [("exact", "float64")] + ([] if a.no_float32 else [("exact", "float32")])
    cases += [(m, "float64") for m in a.modes[1:]]
    rows = []
    for mode, dt in cases:
        for ctx in ctxs:
            rows.append(measure(ctx, mode, dt, a.repeat))
            print(markdown_table(rows[-1:], COLUMNS).splitlines()[-1], flush=True)
            write_csv(rows, a.out / "speed_vs_error.csv", header)
            plot(rows, a.out / "speed_vs_error.png")
    print("\n" + markdown_table(rows, COLUMNS))
    return rows


if __name__ == "__main__":
    main()
