"""Light recovery: jaxshade against Mitsuba 3 on the same task, side by side in one run.

Question: a point light over ``data/cube-on-floor.json`` is moved by 25 % of the scene
diagonal and recovered from a 64² image of the moved scene. How does the recovered-position
error fall with wall time for jaxshade (exact coverage, analytic gradients, Levenberg–Marquardt
through ``jaxshade.fitting``) and for Mitsuba 3 (``llvm_ad_rgb``, a Monte Carlo differentiable
renderer: ``direct_projective`` integrator, 16 spp per gradient, Adam on the light's
translation)? And across renderers: what does jaxshade recover from a target *Mitsuba*
rendered (an independent renderer, so the model mismatch is real: a sphere light of finite
size, Monte Carlo noise)?

The task, made the same for both renderers:

- the scene's ambient and specular terms are set to 0 (Mitsuba has neither a constant ambient
  term nor our Phong lobe); albedos, camera (eye, target, up, vertical fov, 64 × 64, box pixel
  filter = exact area coverage in expectation) and geometry are the scene's;
- Mitsuba gives zero gradient for a point light's position (its position is not an edge the
  projective integrator can see), so its light is a small emissive icosphere (radius
  ``--radius``, 2 subdivisions) whose translation is differentiated; its radiance is set to
  I / (A / π) with A the icosphere's mean projected area, so that with Mitsuba's ρ/π diffuse
  BSDF it lights the scene like our point light of intensity I (image model: ρ · I cos / d²);
- the sphere is hidden from the camera (``hide_emitters``): it lights the scene but is not
  seen, as a point light is not (a visible bright blob dominates the loss and its landscape);
- each renderer fits a target it rendered itself (jaxshade: exact; Mitsuba: 512 spp), from the
  scene's own light position;
- Mitsuba's discontinuity sampling runs with ``guiding none`` by default: with its default
  octree guiding one gradient took ~145 s on the shared 2-core CPU (grid: ~1.5 s; none:
  ~0.3 s at 16 spp), which makes a fit of hundreds of Adam steps unaffordable.

Setup (an experiment only; the tests and CI never need it)::

    apt-get install libllvm19                 # Debian 12: LLVM for Dr.Jit's CPU backend
    .venv/bin/pip install mitsuba             # 3.9.1 with drjit 1.5.0 when this was written
    DRJIT_LIBLLVM_PATH=/usr/lib/x86_64-linux-gnu/libLLVM-19.so \\
        .venv/bin/python experiments/peer_mitsuba.py [--iters 200] [--size 64] [--spp 16 64]

Writes ``experiments/out/peer_mitsuba.csv`` (one row per iteration and renderer: wall time,
error / diagonal), ``peer_mitsuba.md`` (machine header, summary table) and
``peer_mitsuba.png`` (error against wall time, both renderers).

Last result: see ``experiments/README.md`` ("Peer comparison: Mitsuba 3").
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import os
import sys
import tempfile
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
from bench_render import machine_header  # noqa: E402  (a sibling script: its folder is on sys.path)

from jaxshade import Renderer  # noqa: E402
from jaxshade.fitting import fit, select_light_position  # noqa: E402
from jaxshade.scene.document import load_scene  # noqa: E402
from jaxshade.scene.model import PointLight, Scene  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent


# ---- the common task ------------------------------------------------------------------------
def task_scene(size: int) -> Scene:
    """cube-on-floor at size², with ambient and specular off (see the module docstring)."""
    scene = load_scene(ROOT / "data" / "cube-on-floor.json")
    mats = {k: dataclasses.replace(m, specular=0.0) for k, m in scene.materials.items()}
    scene = dataclasses.replace(scene, materials=mats, ambient=0.0, background=0.0)
    return scene.with_size(size)


def with_light(scene: Scene, position) -> Scene:
    """The one-light task scene with its point light at ``position``."""
    assert len(scene.lights) == 1 and isinstance(scene.lights[0], PointLight)
    return scene.with_light(0, position=position)


def true_position(scene: Scene) -> np.ndarray:
    """The scene's light moved by 25 % of the diagonal, toward +x, −y and up (fixed)."""
    u = np.array([1.0, -0.6, 0.5])
    return scene.lights[0].position + 0.25 * scene.diagonal * u / np.linalg.norm(u)


# ---- jaxshade -----------------------------------------------------------------------------
def run_jaxshade(scene: Scene, truth: np.ndarray, target: np.ndarray | None = None) -> dict:
    """Fit light 0's position to ``target`` (default: jaxshade's own exact render at truth)."""
    if target is None:
        rt = Renderer(with_light(scene, truth), dtype=jnp.float64)
        target = np.asarray(rt(rt.params0))
    res, rows = traced_fit(Renderer(scene, dtype=jnp.float64), target,
                           select_light_position(0), truth, scene.diagonal)  # fmt: skip
    diag = scene.diagonal
    return dict(rows=rows, seconds=res.seconds, compile_seconds=res.compile_seconds,
                iterations=res.iterations, error=float(np.linalg.norm(
                    np.asarray(res.value) - truth) / diag), value=np.asarray(res.value),
                converged=res.succeeded)


def traced_fit(model, target, select, truth: np.ndarray, diag: float, **options):
    """``fit`` from ``model.params0`` with every step recorded: (the result, one row per step
    with its seconds since the start and error = |value − truth| / diag)."""
    trace: list[tuple[float, np.ndarray]] = []
    t0 = time.perf_counter()

    def on_step(info):
        if info.event == "step":
            trace.append((time.perf_counter() - t0, np.asarray(info.value)))

    res = fit(model, model.params0, target, select=select, callback=on_step, throw=False,
              **options)
    rows = [dict(renderer="jaxshade", iteration=i + 1, seconds=t,
                 error=float(np.linalg.norm(v - truth) / diag)) for i, (t, v) in enumerate(trace)]
    return res, rows


# ---- Mitsuba 3 ----------------------------------------------------------------------------
def icosphere(subdivisions: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """Unit icosphere: vertices (V, 3) on the unit sphere, faces (F, 3) counter-clockwise."""
    t = (1 + 5**0.5) / 2
    v = [[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t], [0, -1, -t],
         [0, 1, -t], [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]]
    f = [[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4],
         [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8],
         [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]]
    verts = [np.array(p, float) / np.linalg.norm(p) for p in v]
    for _ in range(subdivisions):
        cache: dict[tuple[int, int], int] = {}

        def mid(a: int, b: int) -> int:
            key = (min(a, b), max(a, b))
            if key not in cache:
                m = verts[a] + verts[b]
                verts.append(m / np.linalg.norm(m))
                cache[key] = len(verts) - 1
            return cache[key]

        nf = []
        for a, b, c in f:
            ab, bc, ca = mid(a, b), mid(b, c), mid(c, a)
            nf += [[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]
        f = nf
    return np.array(verts), np.array(f)


def mean_projected_area(v: np.ndarray, f: np.ndarray) -> float:
    """Mean over directions of a closed convex mesh's projected area: a quarter of its surface
    (Cauchy's formula); π for the unit sphere."""
    a = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    return float(0.5 * np.linalg.norm(a, axis=1).sum() / 4.0)


def write_obj(path: Path, v: np.ndarray, f: np.ndarray) -> None:
    with open(path, "w") as out:
        for p in v:
            out.write(f"v {p[0]:.17g} {p[1]:.17g} {p[2]:.17g}\n")
        for a, b, c in f:
            out.write(f"f {a + 1} {b + 1} {c + 1}\n")


def sensor(mi, cam) -> dict:
    """The scene's pinhole camera as a Mitsuba sensor: the same field of view (vertical), a
    box pixel filter, linear RGB."""
    return {
        "type": "perspective", "fov": float(cam.fov_y_deg), "fov_axis": "y",
        "to_world": mi.ScalarTransform4f().look_at(
            origin=[float(x) for x in cam.eye], target=[float(x) for x in cam.target],
            up=[float(x) for x in cam.up]),
        "film": {"type": "hdrfilm", "width": cam.width, "height": cam.height,
                 "rfilter": {"type": "box"}, "pixel_format": "rgb", "sample_border": True},
        "sampler": {"type": "independent", "sample_count": 16},
    }  # fmt: skip


def mitsuba_scene(mi, scene: Scene, light_at: np.ndarray, radius: float, folder: Path,
                  guiding: str = "none"):
    """The task scene in Mitsuba: one OBJ per object (convex polygons, fan-triangulated),
    diffuse BSDFs, a perspective camera with a box filter, an emissive icosphere light."""
    folder.mkdir(parents=True, exist_ok=True)
    cam = scene.camera
    d: dict = {
        "type": "scene",
        "integrator": {"type": "direct_projective", "guiding": guiding,
                       "hide_emitters": True},  # the light lights, is not seen
        "sensor": sensor(mi, cam),
    }
    for obj in scene.objects:
        verts, faces = [], []
        for poly in obj.polygons:
            if poly.holes:
                raise ValueError(f"{obj.name}: polygons with holes are not exported")
            base = len(verts)
            verts += [np.asarray(p, float) for p in poly.vertices]
            n = len(poly.vertices)
            faces += [[base, base + i, base + i + 1] for i in range(1, n - 1)]
        path = folder / f"{obj.name}.obj"
        write_obj(path, np.array(verts), np.array(faces))
        rho = [float(x) for x in scene.materials[obj.material].albedo]
        d[obj.name] = {"type": "obj", "filename": str(path), "face_normals": True,
                       "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": rho}}}
    v, f = icosphere(2)
    radiance = scene.lights[0].intensity / (radius**2 * mean_projected_area(v, f) / np.pi)
    write_obj(folder / "light.obj", v * radius + light_at, f)
    d["light"] = {"type": "obj", "filename": str(folder / "light.obj"),
                  "emitter": {"type": "area", "radiance": {"type": "rgb",
                                                           "value": [float(radiance)] * 3}}}
    return mi.load_dict(d)


def run_mitsuba(scene: Scene, truth: np.ndarray, *, iters: int, spp: int, lr: float,
                radius: float, target_spp: int, guiding: str, lr_final: float) -> dict:
    """Adam on the light's translation; the step decays geometrically from ``lr`` to
    ``lr_final`` (a constant step leaves Adam wandering at the Monte Carlo noise level)."""
    import drjit as dr
    import mitsuba as mi

    mi.set_variant("llvm_ad_rgb")
    start = scene.lights[0].position
    with tempfile.TemporaryDirectory() as tmp:
        t_load = time.perf_counter()
        m_truth = mitsuba_scene(mi, scene, truth, radius, Path(tmp) / "truth_")
        target = mi.render(m_truth, spp=target_spp, seed=12345)
        target_np = np.array(target, dtype=np.float64)
        msc = mitsuba_scene(mi, scene, start, radius, Path(tmp) / "fit_", guiding)
        t_target = time.perf_counter() - t_load
    adam = adam_translation(mi, dr, msc, "light.vertex_positions", target, start=start,
                           truth=truth, diag=scene.diagonal, iters=iters, spp=spp, lr=lr,
                           lr_final=lr_final)  # fmt: skip
    return dict(adam, target_seconds=t_target, target=target_np)


def adam_translation(mi, dr, msc, key: str, target, *, start, truth, diag: float, iters: int,
                     spp: int, lr: float, lr_final: float, report_every: int = 1) -> dict:
    """Adam on a rigid translation t of the mesh ``key`` of Mitsuba scene ``msc`` (its
    vertices moved by t), minimising the mean squared difference to ``target``; the step
    decays geometrically from ``lr`` to ``lr_final``. Returns ``rows`` (one per iteration:
    seconds since the first, error = |start + t − truth| / diag), ``seconds``,
    ``first_seconds``, ``error`` (the last) and ``value`` (start + t)."""
    params = mi.traverse(msc)
    v0 = dr.unravel(mi.Point3f, params[key])
    opt = mi.ad.Adam(lr=lr)
    opt["t"] = mi.Vector3f(0.0, 0.0, 0.0)
    rows, first, value = [], None, np.asarray(start, dtype=np.float64)
    t0 = time.perf_counter()
    for it in range(iters):
        opt.set_learning_rate(lr * (lr_final / lr) ** (it / max(iters - 1, 1)))
        params[key] = dr.ravel(mi.Transform4f().translate(opt["t"]) @ v0)
        params.update()
        img = mi.render(msc, params, spp=spp, seed=it)
        dr.backward(dr.mean(dr.square(img - target)))
        opt.step()
        value = start + np.array(opt["t"], dtype=np.float64).reshape(-1)
        t = time.perf_counter() - t0
        first = t if first is None else first
        rows.append(dict(renderer=f"mitsuba-{spp}spp", iteration=it + 1, seconds=t,
                         error=float(np.linalg.norm(value - truth) / diag)))
        if (it + 1) % report_every == 0 or it == 0:
            print(f"  mitsuba it {it + 1}: {t:.1f} s, error {rows[-1]['error']:.3e} x diag",
                  flush=True)
    return dict(rows=rows, seconds=time.perf_counter() - t0, first_seconds=first,
                error=rows[-1]["error"] if rows else float("nan"), value=value)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=64)
    ap.add_argument("--iters", type=int, default=200, help="Mitsuba Adam iterations")
    ap.add_argument("--spp", type=int, nargs="+", default=[16, 64],
                    help="Mitsuba samples per pixel per gradient (one fit per value)")
    ap.add_argument("--target-spp", type=int, default=512)
    ap.add_argument("--lr", type=float, default=0.1, help="Mitsuba Adam step (scene units)")
    ap.add_argument("--lr-final", type=float, default=0.02, help="Mitsuba's last Adam step")
    ap.add_argument("--radius", type=float, default=0.05, help="Mitsuba sphere light radius")
    ap.add_argument("--guiding", default="none", choices=("octree", "grid", "none"),
                    help="direct_projective's guiding of the discontinuity sampling")
    ap.add_argument("--out", default=str(ROOT / "experiments" / "out"))
    a = ap.parse_args()
    if "DRJIT_LIBLLVM_PATH" not in os.environ:
        sys.exit("peer_mitsuba: set DRJIT_LIBLLVM_PATH to libLLVM (see the docstring)")
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    header = machine_header()
    import drjit
    import mitsuba

    header.append(f"peer: mitsuba {mitsuba.__version__}, drjit {drjit.__version__}, llvm_ad_rgb")
    print("\n".join(header), flush=True)

    scene = task_scene(a.size)
    truth = true_position(scene)
    print(f"start {scene.lights[0].position}, truth {truth}, diagonal {scene.diagonal:.3f}")
    js = run_jaxshade(scene, truth)
    print(f"jaxshade: error {js['error']:.2e} x diag, {js['iterations']} iterations, "
          f"{js['seconds']:.1f} s ({js['compile_seconds']:.1f} s compiling)", flush=True)
    mts = {spp: run_mitsuba(scene, truth, iters=a.iters, spp=spp, lr=a.lr, radius=a.radius,
                            target_spp=a.target_spp, guiding=a.guiding, lr_final=a.lr_final)
           for spp in a.spp}
    mt = mts[a.spp[0]]
    # across renderers: jaxshade fits Mitsuba's target; and the two images at the truth
    rt = Renderer(with_light(scene, truth), dtype=jnp.float64)
    ours = np.asarray(rt(rt.params0))
    img_diff = float(np.mean(np.abs(ours - mt["target"])) / max(np.mean(ours), 1e-300))
    cross = run_jaxshade(scene, truth, target=mt["target"])
    print(f"cross: jaxshade on Mitsuba's target: error {cross['error']:.2e} x diag; "
          f"mean |jaxshade - mitsuba| / mean = {img_diff:.3f}", flush=True)

    rows = js["rows"] + [r for m in mts.values() for r in m["rows"]]
    with open(out / "peer_mitsuba.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=["renderer", "iteration", "seconds", "error"])
        w.writeheader()
        w.writerows(rows)

    def reach(rs, level):
        """Wall seconds (compile included) until the error first fell to ``level``."""
        hit = [r["seconds"] for r in rs if r["error"] <= level]
        return f"{hit[0]:.1f}" if hit else "never"

    levels = (1e-1, 1e-2, 1e-3, 1e-6)
    md = ["# Peer comparison: light recovery, jaxshade vs Mitsuba 3", "", *[
        f"- {h}" for h in header], "",
        f"Task: cube-on-floor, {a.size}², light moved {0.25 * scene.diagonal:.3f} "
        f"(25 % of the diagonal {scene.diagonal:.3f}), ambient and specular off.", "",
        "| renderer | method | iterations | wall s | of it: compile (jaxshade) / first "
        "iteration (Mitsuba) | final error / diag | "
        + " | ".join(f"s to ≤ {lv:g}" for lv in levels) + " |",
        "| --- | --- | ---: | ---: | ---: | ---: |" + " ---: |" * len(levels),
        f"| jaxshade | exact coverage, analytic gradient, LM | {js['iterations']} | "
        f"{js['seconds']:.1f} | {js['compile_seconds']:.1f} | {js['error']:.1e} | "
        + " | ".join(reach(js["rows"], lv) for lv in levels) + " |",
        *[f"| Mitsuba 3 | direct_projective (guiding {a.guiding}), {spp} spp, Adam "
          f"{a.lr}→{a.lr_final} | {a.iters} | {m['seconds']:.1f} | {m['first_seconds']:.1f} | "
          f"{m['error']:.1e} | " + " | ".join(reach(m["rows"], lv) for lv in levels) + " |"
          for spp, m in mts.items()],
        "",
        f"Across renderers: jaxshade fitted to Mitsuba's {a.target_spp}-spp target "
        f"(sphere light r = {a.radius}): error {cross['error']:.2e} × diagonal "
        f"({cross['iterations']} iterations); mean |jaxshade − Mitsuba| / mean image at the "
        f"truth: {img_diff:.3f}. Mitsuba's target took {mt['target_seconds']:.1f} s.",
    ]
    (out / "peer_mitsuba.md").write_text("\n".join(md) + "\n")
    print("\n".join(md))

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    curves = [("jaxshade (LM, exact)", js)] + [
        (f"Mitsuba 3 (Adam, {spp} spp)", m) for spp, m in mts.items()]
    for name, res in curves:
        ax.loglog([r["seconds"] for r in res["rows"]],
                  [max(r["error"], 1e-17) for r in res["rows"]], "o-", ms=3, label=name)
    ax.set_xlabel("wall time since the fit started (s), compile included")
    ax.set_ylabel("light position error / scene diagonal")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "peer_mitsuba.png", dpi=120)
    print(f"wrote {out / 'peer_mitsuba.csv'}, .md, .png")


if __name__ == "__main__":
    main()
