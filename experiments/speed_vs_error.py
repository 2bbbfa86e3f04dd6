"""Speed against error, one report: coverage modes, precisions, bump interpolants, solvers.

Studies (``study`` column of the one CSV; one panel each in the PNG; one table each in the .md):

* ``coverage``: exact vs ``ss1 … ss8`` (float64), as described below;
* ``precision``: the same modes in float32 (image and gradient error against exact float64);
* ``bump``: bilinear vs bicubic tables of the analytic height F = A sin 2πs sin 2πt (s, t the
  table coordinates, repeat 4 on a plane seen face on) sampled n x n, n = 8 … 128: max angle of
  the perturbed normal and max |image − analytic image| against Blinn's normal computed in numpy
  from the analytic derivatives (no jaxshade code), vs time per frame; and shading_samples
  m = 1, 2, 4 against the analytic pixel average (8 x 8 midpoint rule per pixel, numpy);
* ``solvers``: light-0 recovery on cube-on-floor at 64², noise-free, from the scene's own light
  to a target with light 0 moved: LM (dense QR), LM + CG (matrix-free), Gauss–Newton + CG,
  BFGS, all float64; and Gauss–Newton in float32: recovered
  position error / diagonal vs solve time (compile time separately), iterations.

Command:  .venv/bin/python experiments/speed_vs_error.py [--quick]
          [--studies coverage precision bump solvers]
writes ``experiments/out/speed_vs_error.{csv,md,png}`` with the machine header (date, CPU,
cores, load average at the start, versions) at the top.

Coverage study: what does point sampling (``ssK``) buy in speed, and what does it cost in image
and gradient error, against exact coverage; and what does float32 cost against float64?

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

Prints a markdown table per study.

Last result: ``experiments/README_render.md`` (2026-12-14, jax 0.10.2, 2 shared Xeon cores):
exact (13 ms at 128² on the demo) beats every ssK but ss1 in time; ssK image error falls
~x0.3 per doubling of K, but its gradient error stays at 0.3–0.56 for every K (too short by the
shadow edges' share); float32 exact is ~1e-5 off.
"""

from __future__ import annotations

import argparse
import csv
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from bench_render import (  # a sibling script (its folder is on sys.path)
    ROOT,
    light0,
    load_bench_scene,
    machine_header,
    markdown_table,
    reference_light0_override,
    resized,
    timed,
    with_light0,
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
    from jaxshade import Renderer
    from jaxshade.rendering.params import scene_with_params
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
    from jaxshade import Renderer
    from jaxshade.rendering.raster import SupersampledCoverage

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
    row = {"study": "coverage" if dt == "float64" else "precision",
           "scene": ctx["name"], "size": ctx["size"], "mode": mode, "dtype": dt,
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


# ---- study (c): bump interpolants against an analytic height field ---------------------------
BUMP_REPEAT, BUMP_SCALE = 4, 0.04  # 4 periods across the plane; max bump angle ~ 27 degrees


def analytic_bump_scene(n: int, size: int):
    """A 2 x 2 plane at z = 0 seen face on (filling the view: every pixel interior), uv = [0, 1]²,
    bump table T[r, c] = sin(2π c/n) sin(2π r/n) (one period), repeat 4, scale 0.04, one
    directional light; returns the Scene."""
    from jaxshade.scene.document import scene_from_dict

    g = np.arange(n) / n
    table = (np.sin(2 * np.pi * g)[:, None] * np.sin(2 * np.pi * g)[None, :]).tolist()
    return scene_from_dict({
        "format": "jaxshade.scene/1", "name": f"analytic-bump-{n}", "ambient": 0.1,
        "background": 0.0,
        "materials": {"m": {"albedo": [0.8, 0.8, 0.8],
                            "bump": {"table": table, "repeat": [BUMP_REPEAT, BUMP_REPEAT],
                                     "scale": BUMP_SCALE, "mode": "blinn"}}},
        "objects": [{"name": "plane", "material": "m", "polygons": [{
            "vertices": [[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]],
            "uv": [[0, 0], [1, 0], [1, 1], [0, 1]]}]}],
        "lights": [{"type": "directional", "direction": [-0.3, -0.2, -1.0], "irradiance": 1.0}],
        "camera": {"eye": [0, 0, 3], "target": [0, 0, 0], "up": [0, 1, 0], "fov_y_deg": 30,
                   "width": size, "height": size},
    })


def analytic_bump_points(size: int, sub: int = 1):
    """numpy only: the points where the rays through ``sub`` x ``sub`` midpoints of every pixel
    meet the plane z = 0 of :func:`analytic_bump_scene`, their uv, and Blinn's perturbed unit
    normal there from the analytic derivatives of F(u, v) = A sin(2π R u) sin(2π R v).

    Returns (uv (size, size, sub², 2), n' (size, size, sub², 3))."""
    eye = np.array([0.0, 0.0, 3.0])
    f = np.array([0.0, 0.0, -1.0])
    r = np.cross(f, [0.0, 1.0, 0.0])
    r /= np.linalg.norm(r)
    up = np.cross(r, f)
    foc = (size / 2) / np.tan(np.deg2rad(30.0) / 2)
    o = (np.arange(sub) + 0.5) / sub
    cols = (np.arange(size)[:, None] + o[None, :]).reshape(-1)
    rows = cols.copy()
    cc = np.broadcast_to(cols[None, :], (size * sub, size * sub))
    rr = np.broadcast_to(rows[:, None], (size * sub, size * sub))
    ray = foc * f + (cc - size / 2)[..., None] * r - (rr - size / 2)[..., None] * up
    x = eye + (-eye[2] / ray[..., 2])[..., None] * ray
    uv = (x[..., :2] + 1.0) / 2.0
    a, rep = BUMP_SCALE, BUMP_REPEAT
    su, sv = 2 * np.pi * rep * uv[..., 0], 2 * np.pi * rep * uv[..., 1]
    fu = a * 2 * np.pi * rep * np.cos(su) * np.sin(sv)
    fv = a * 2 * np.pi * rep * np.sin(su) * np.cos(sv)
    pu, pv = np.array([2.0, 0.0, 0.0]), np.array([0.0, 2.0, 0.0])
    big_n = np.cross(pu, pv)
    d = (fu[..., None] * np.cross(big_n, pv) - fv[..., None] * np.cross(big_n, pu))
    d /= np.linalg.norm(big_n)
    nn = big_n + d
    nn /= np.linalg.norm(nn, axis=-1, keepdims=True)

    def blocks(a_):  # (size·sub, size·sub, k) -> (size, size, sub², k)
        k = a_.shape[-1]
        return a_.reshape(size, sub, size, sub, k).transpose(0, 2, 1, 3, 4).reshape(
            size, size, sub * sub, k)

    return blocks(uv), blocks(nn)


def analytic_bump_image(size: int, sub: int = 1) -> np.ndarray:
    """numpy: ρ(a + E max(0, n'·ω)) averaged over ``sub`` x ``sub`` points per pixel."""
    _, nn = analytic_bump_points(size, sub)
    w = -np.array([-0.3, -0.2, -1.0])
    w /= np.linalg.norm(w)
    val = 0.8 * (0.1 + np.maximum(0.0, nn @ w))
    return np.repeat(val.mean(axis=-1)[..., None], 3, axis=-1)


def bump_rows(ns, size: int, repeat: int, samples=(1, 2, 4), sample_n: int = 64) -> list[dict]:
    """Study (c): one row per (interpolant, n), then per shading_samples m at n = ``sample_n``."""
    from jaxshade import Renderer
    from jaxshade.rendering.bump import bump_normal

    uv1, n_exact = analytic_bump_points(size, 1)
    uv1, n_exact = uv1[:, :, 0], n_exact[:, :, 0]
    img_exact = analytic_bump_image(size, 1)
    refs = {m: analytic_bump_image(size, 8) for m in samples if m > 1}
    rows = []
    cases = [(ip, n, 1) for ip in ("bilinear", "bicubic") for n in ns]
    cases += [(ip, sample_n, m) for ip in ("bilinear", "bicubic") for m in samples if m > 1]
    for ip, n, m in cases:
        scene = analytic_bump_scene(n, size)
        r = Renderer(scene, interpolant=ip, shading_samples=m, dtype=jnp.float64)
        fwd_c, fwd = timed(r, r.params0, repeat=repeat)
        img = np.asarray(r(r.params0))
        nb = np.asarray(jax.jit(lambda t, uv, ip=ip: bump_normal(
            t, uv, jnp.array([0.0, 0.0, 1.0]), jnp.array([2.0, 0.0, 0.0]),
            jnp.array([0.0, 2.0, 0.0]), repeat=(float(BUMP_REPEAT), float(BUMP_REPEAT)),
            scale=BUMP_SCALE, interpolant=ip))(r.params0.bump_tables[0], jnp.asarray(uv1)))
        ang = np.arccos(np.clip(np.sum(nb * n_exact, -1), -1.0, 1.0))
        ref = img_exact if m == 1 else refs[m]
        rows.append({"study": "bump", "scene": "analytic-bump", "size": size, "mode": ip,
                     "dtype": "float64", "table_n": n, "shading_samples": m,
                     "fwd_compile_s": fwd_c, "fwd_ms": 1e3 * fwd,
                     "normal_max_angle": float(ang.max()) if m == 1 else float("nan"),
                     "vs": "analytic centre" if m == 1 else "analytic pixel mean (8x8)",
                     **image_errors(img, ref)})
        print(markdown_table(rows[-1:], BUMP_COLUMNS).splitlines()[-1], flush=True)
    return rows


BUMP_COLUMNS = (
    ("mode", "interpolant", "{}"), ("table_n", "table n", "{}"),
    ("shading_samples", "m", "{}"), ("fwd_ms", "fwd ms", "{:.1f}"),
    ("fwd_compile_s", "fwd compile s", "{:.1f}"), ("normal_max_angle", "normal max angle rad",
                                                    "{:.2e}"),
    ("img_max_abs", "img max abs", "{:.2e}"), ("img_mean_abs", "img mean abs", "{:.2e}"),
    ("vs", "image against", "{}"),
)


# ---- study (d), (e): solvers and float32 fits -------------------------------------------------
def solver_rows(scenes, size: int, offset: float, max_steps: int) -> list[dict]:
    """Light-0 recovery with several optimistix solvers from one start (module docstring)."""
    import lineax as lx
    import optimistix as optx
    from float32_stages import _light0_selection

    from jaxshade import Renderer
    from jaxshade.fitting import fit, matrix_free_linear_solver
    from jaxshade.rendering.params import scene_with_params
    from jaxshade.topology import compute_topology

    del lx  # (imported for its version in the header only)
    solvers = (
        ("LM (dense QR)", "float64", optx.LevenbergMarquardt(rtol=1e-8, atol=1e-8)),
        ("LM + CG", "float64", optx.LevenbergMarquardt(
            rtol=1e-8, atol=1e-8, linear_solver=matrix_free_linear_solver())),
        ("GN + CG", "float64", optx.GaussNewton(
            rtol=1e-8, atol=1e-8, linear_solver=matrix_free_linear_solver())),
        ("BFGS", "float64", optx.BFGS(rtol=1e-8, atol=1e-8)),
        ("GN (dense)", "float32", optx.GaussNewton(rtol=1e-5, atol=1e-5)),
    )
    rows = []
    for name in scenes:
        scene = resized(load_bench_scene(name), size)
        diag = scene.diagonal
        r64 = Renderer(scene, dtype=jnp.float64)
        v0 = np.asarray(light0(r64.params0), np.float64)
        truth = v0 + offset * max(1.0, float(np.linalg.norm(v0))) * np.array([1.0, 0.5, 0.0])
        p_true = with_light0(r64.params0, jnp.asarray(truth))
        target = np.asarray(Renderer(scene, compute_topology(scene_with_params(scene, p_true)),
                                     params=p_true)(p_true))
        sel = _light0_selection(scene)
        for label, dt, solver in solvers:
            r = Renderer(scene, dtype=jnp.dtype(dt))
            model = r
            t0 = time.perf_counter()
            try:
                res = fit(model, r.params0, jnp.asarray(target, r.dtype), select=sel,
                          solver=solver, max_steps=max_steps, throw=False)
            except Exception as e:  # noqa: BLE001 -- a solver that cannot run is a result
                print(f"  {name} {label} {dt}: {type(e).__name__}: {e}", flush=True)
                continue
            wall = time.perf_counter() - t0
            v = np.asarray(res.value, np.float64)
            rows.append({"study": "solvers", "scene": name, "size": size, "mode": label,
                         "dtype": dt, "pos_err_over_diag": float(np.linalg.norm(v - truth) / diag),
                         "start_err_over_diag": float(np.linalg.norm(v0 - truth) / diag),
                         "iterations": res.iterations, "topology_updates": res.topology_updates,
                         "succeeded": res.succeeded, "solve_s": wall - res.compile_seconds,
                         "compile_s": res.compile_seconds, "wall_s": wall})
            print(markdown_table(rows[-1:], SOLVER_COLUMNS).splitlines()[-1], flush=True)
    return rows


SOLVER_COLUMNS = (
    ("scene", "scene", "{}"), ("mode", "solver", "{}"), ("dtype", "dtype", "{}"),
    ("pos_err_over_diag", "|v − truth| / diag", "{:.2e}"),
    ("start_err_over_diag", "start err / diag", "{:.2e}"), ("iterations", "iterations", "{}"),
    ("topology_updates", "topology updates", "{}"), ("succeeded", "succeeded", "{}"),
    ("solve_s", "solve s", "{:.2f}"), ("compile_s", "compile s", "{:.1f}"),
)


# ---- the report -------------------------------------------------------------------------------
def report_header() -> list[str]:
    """``machine_header`` plus the solver stack's versions."""
    import equinox
    import lineax
    import optimistix

    return machine_header() + [
        f"versions (fit): optimistix {optimistix.__version__}, lineax {lineax.__version__}, "
        f"equinox {equinox.__version__}, Python {sys.version.split()[0]}"]


def write_report_csv(rows: list[dict], path: Path, header: list[str]) -> None:
    """One CSV for every study: the union of the rows' keys (first seen first), blanks elsewhere."""
    keys = list(dict.fromkeys(k for r in rows for k in r))
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as f:
        for line in header:
            f.write(f"# {line}\n")
        w = csv.DictWriter(f, fieldnames=keys, restval="")
        w.writeheader()
        for row in rows:
            w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in row.items()})


STUDY_TABLES = {"coverage": COLUMNS, "precision": COLUMNS, "bump": BUMP_COLUMNS,
                "solvers": SOLVER_COLUMNS}


def write_report_md(rows: list[dict], path: Path, header: list[str]) -> None:
    lines = ["# Speed against error", ""] + [f"- {h}" for h in header]
    for study, cols in STUDY_TABLES.items():
        sub = [r for r in rows if r["study"] == study]
        if sub:
            lines += ["", f"## {study}", "", markdown_table(sub, cols)]
    path.write_text("\n".join(lines) + "\n")


def plot_report(rows: list[dict], path: Path) -> None:
    """One log-log panel per study: error against time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = [
        ("coverage", "fwd_ms", "img_mean_abs", "forward ms", "image mean |diff| vs exact f64"),
        ("precision", "fwd_ms", "img_max_abs", "forward ms", "image max |diff| vs exact f64"),
        ("bump", "fwd_ms", "img_max_abs", "forward ms", "image max |diff| vs analytic"),
        ("solvers", "solve_s", "pos_err_over_diag", "solve s (compile excluded)",
         "|v − truth| / diagonal"),
    ]
    panels = [pn for pn in panels if any(r["study"] == pn[0] for r in rows)]
    fig, axes = plt.subplots(1, len(panels), figsize=(5 * len(panels), 4.5), squeeze=False)
    for ax, (study, tx, ey, xl, yl) in zip(axes[0], panels, strict=True):
        for r in (r for r in rows if r["study"] == study):
            y = r.get(ey, float("nan"))
            if not np.isfinite(y):
                continue
            lab = f"{r['scene']} {r['mode']}" + (f" n={r['table_n']} m={r['shading_samples']}"
                                                 if study == "bump" else "")
            lab += " f32" if r.get("dtype") == "float32" else ""
            ax.loglog(r[tx], max(y, 1e-17), "o", ms=5)
            ax.annotate(lab, (r[tx], max(y, 1e-17)), fontsize=6, xytext=(3, 2),
                        textcoords="offset points")
        ax.set_title(study)
        ax.set_xlabel(xl)
        ax.set_ylabel(yl)
        ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None) -> list[dict]:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--studies", nargs="+", default=["coverage", "precision", "bump", "solvers"])
    p.add_argument("--size", type=int, default=128)
    p.add_argument("--scenes", nargs="+", default=["demo", "cube-on-floor"])
    p.add_argument("--modes", nargs="+", default=["exact", "ss1", "ss2", "ss4", "ss8"])
    p.add_argument("--f32-modes", nargs="+", default=["exact", "ss1", "ss2", "ss4"],
                   help="modes of the precision study (ss8 in float32 adds ~1 min of compile)")
    p.add_argument("--offset", type=float, default=0.05,
                   help="target light offset, as a fraction of |light 0| (at least 1 unit)")
    p.add_argument("--repeat", type=int, default=7)
    p.add_argument("--bump-ns", nargs="+", type=int, default=[8, 16, 32, 64, 128])
    p.add_argument("--bump-size", type=int, default=128)
    p.add_argument("--solver-scenes", nargs="+", default=["cube-on-floor"])
    p.add_argument("--solver-size", type=int, default=64)
    p.add_argument("--max-steps", type=int, default=100)
    p.add_argument("--quick", action="store_true",
                   help="smoke run: demo at 24² (exact, ss2; exact f32), bump n = 8, 32 at 24², "
                        "no solvers, 2 repeats")
    p.add_argument("--out", type=Path, default=ROOT / "experiments" / "out")
    a = p.parse_args(argv)
    if a.quick:
        a.size, a.scenes, a.modes, a.repeat = 24, ["demo"], ["exact", "ss2"], 2
        a.f32_modes, a.bump_ns, a.bump_size = ["exact"], [8, 32], 24
        a.studies = [s_ for s_ in a.studies if s_ != "solvers"]
    if a.modes[0] != "exact":
        raise ValueError(f"--modes must start with 'exact' (the yardstick), got {a.modes}")
    jax.config.update("jax_enable_x64", True)

    header = report_header()
    print("\n".join(header))
    t_start = time.perf_counter()
    rows: list[dict] = []

    def save():
        write_report_csv(rows, a.out / "speed_vs_error.csv", header)
        write_report_md(rows, a.out / "speed_vs_error.md", header)
        plot_report(rows, a.out / "speed_vs_error.png")

    if "coverage" in a.studies or "precision" in a.studies:
        ctxs = [prepare_scene(name, a.size, a.offset, a.repeat) for name in a.scenes]
        # cheap cases first, the largest K last, so an interrupted run keeps most of its rows;
        # the exact float64 row of each scene always runs first (it is the yardstick)
        cases = [("exact", "float64")]
        if "precision" in a.studies:
            cases += [(m, "float32") for m in a.f32_modes if m == "exact"]
        cases += [(m, "float64") for m in a.modes[1:] if "coverage" in a.studies]
        if "precision" in a.studies:
            cases += [(m, "float32") for m in a.f32_modes if m != "exact"]
        for mode, dt in cases:
            for ctx in ctxs:
                rows.append(measure(ctx, mode, dt, a.repeat))
                print(markdown_table(rows[-1:], COLUMNS).splitlines()[-1], flush=True)
                save()
    if "bump" in a.studies:
        rows += bump_rows(a.bump_ns, a.bump_size, a.repeat,
                          sample_n=max(n for n in a.bump_ns if n <= 64))
        save()
    if "solvers" in a.studies:
        rows += solver_rows(a.solver_scenes, a.solver_size, a.offset, a.max_steps)
        save()
    header.append(f"total run time {time.perf_counter() - t_start:.0f} s")
    save()
    for study, cols in STUDY_TABLES.items():
        sub = [r for r in rows if r["study"] == study]
        if sub:
            print(f"\n{study}:\n" + markdown_table(sub, cols))
    return rows


if __name__ == "__main__":
    main()
