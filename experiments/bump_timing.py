"""How much does Blinn bump mapping cost next to Phong shading and colour texture mapping?

Question
    Blinn (1978): "bump mapping takes about 4 times as long as Phong shading and about 2 times
    as long as color texture mapping". What are those ratios for jaxshade's JAX shading, forward
    and gradient, at 256² and 512²? Target: bump ≤ 1.5× Phong.

    Shading micro-benchmark, on the plane of ``data/bump-plane.json`` (4×4 units, bricks table
    64², repeat 4×8, scale 0.03, one point light), given a specular material (ks 0.3,
    shininess 30) so that "Phong" means Phong. The per-pixel points x (pixel-centre ray ∩ the
    plane), view vectors and uv are generated once (``jaxshade.rendering.shading.pixel_points`` and
    the plane's affine uv map); then, on the same H×W pixels, one jitted function per variant
    computes ambient + Lambert + Phong highlight for the light exactly as
    ``jaxshade.rendering.shading.shade_light`` does (checked against it):

    * ``phong``: the flat normal, constant albedo;
    * ``texture_rgb``: colour texture mapping: albedo = an RGB table (3 × 64², derived from the
      bricks table) looked up at uv with ``jaxshade.rendering.bump.lookup`` (bilinear), one lookup
      per channel; ``texture_gray``: one lookup, albedo = constant × F (an intensity texture);
    * ``bump``: Blinn: ``jaxshade.rendering.bump.bump_normal`` (lookup, central differences, N + D)
      feeding the same Phong shading, constant albedo;
    * ``bump_elementwise``: the same, with the table lookup replaced by
      :func:`lookup_elementwise` (12 single gathers and lerps instead of a (4, 4) patch and
      einsums; equal values): a candidate speed-up for ``jaxshade.rendering.bump.lookup``.

    Forward = the (H, W, 3) image; gradient = ∂ mean(image²) / ∂ (light position, the variant's
    table) (Phong: the light position only).

    Full renderer: ``Renderer`` on ``data/bump-plane.json`` with and without its bump table
    (the material copied with ``bump=None``), exact coverage, at 256² and 512²; forward and
    ∂ mean(image²) / ∂ (all RenderParams, so the bump table's gradient where there is one).

    All variants are timed side by side in one run, interleaved round by round (the CPU is
    shared), and medians are reported; compile time is excluded (one warm-up call each).

Command
    .venv/bin/python experiments/bump_timing.py [--quick] [--sizes 256 512] [--repeat 15]
        [--no-renderer] [--out DIR]

    Writes DIR/bump_timing.{csv,md} and DIR/bump_timing.png (default DIR experiments/out/).
    ``--quick``: 24² pixels, 2 repeats (the smoke test).

Last result (2026-12-14 18:52; jax 0.10.2, numpy 2.4.6, float64; CPU x86_64, 2 cores, quiet;
medians of 9 interleaved rounds; table in experiments/README.md):
    bump / Phong = 1.43× (256²) and 2.95× (512²) forward, 1.37× / 1.89× gradient (Blinn ≈ 4×;
    the ≤ 1.5× target is met at 256², missed at 512²); bump / RGB texture 1.2–2.6× (Blinn ≈
    2×). Full Renderer with / without the bump table: 1.7–2.2×.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import pathlib
import platform
import statistics
import time

import jax

jax.config.update("jax_enable_x64", True)

import equinox as eqx  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from jaxshade import Renderer  # noqa: E402
from jaxshade.rendering.bump import bump_normal, lookup, perturbed_normal  # noqa: E402
from jaxshade.rendering.params import PointLightParams, params_from_scene  # noqa: E402
from jaxshade.rendering.shading import SurfaceTable, light_terms, pixel_points, shade_light  # noqa: E402
from jaxshade.scene.document import load_scene  # noqa: E402
from jaxshade.scene.model import Scene  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parent.parent
OUT = pathlib.Path(__file__).resolve().parent / "out"
SPECULAR, SHININESS = 0.3, 30.0
BLINN = {"bump/phong": 4.0, "bump/texture": 2.0}
TARGET_BUMP_OVER_PHONG = 1.5
VARIANTS = ("phong", "texture_rgb", "texture_gray", "bump", "bump_elementwise")


# ---------------------------------------------------------------------------- scene set-up
def sized(scene: Scene, n: int) -> Scene:
    return scene.with_size(n)


def specular_scene(scene: Scene, material: str) -> Scene:
    """``scene`` with ``material`` given a Phong highlight (ks, shininess), bump kept."""
    mats = dict(scene.materials)
    mats[material] = dataclasses.replace(mats[material], specular=SPECULAR, shininess=SHININESS)
    return dataclasses.replace(scene, materials=mats)


def without_bump(scene: Scene) -> Scene:
    mats = {k: dataclasses.replace(m, bump=None) for k, m in scene.materials.items()}
    return dataclasses.replace(scene, materials=mats)


def bump_polygon(scene: Scene) -> tuple[int, str]:
    """(global index, material name) of the first polygon whose material has a bump table."""
    for g, (oi, _pi, _poly, mat) in enumerate(scene.flat_polygons()):
        if mat.bump is not None:
            return g, scene.objects[oi].material
    raise ValueError(f"bump_timing: scene {scene.name!r} has no bump-mapped polygon")


def colour_texture(table: np.ndarray) -> np.ndarray:
    """An RGB colour texture (3, h, w) from a bump table in [0, 1]: brick red on the raised
    parts, mortar grey in the joints (the colour a bricks photograph would give)."""
    brick = np.array([0.75, 0.4, 0.3])[:, None, None]
    mortar = np.array([0.6, 0.6, 0.58])[:, None, None]
    f = np.asarray(table, dtype=np.float64)[None]
    return f * brick + (1.0 - f) * mortar


@dataclasses.dataclass(frozen=True)
class Pixels:
    """Per-pixel inputs shared by every shading variant (all (H, W, ·) float64)."""

    x: jax.Array  # (H, W, 3) point on the plane
    view: jax.Array  # (H, W, 3) unit vector toward the eye
    uv: jax.Array  # (H, W, 2)
    poly: jax.Array  # (H, W) int: the plane's polygon index everywhere


def make_pixels(scene: Scene, g: int):
    """Pixel-centre points on polygon g's plane, their view vectors and uv; plus the params and
    surface arrays (the shading constants) of ``scene``."""
    cam = scene.camera
    params = params_from_scene(scene, jnp.float64)
    table = SurfaceTable.from_scene(scene)
    surf = table.to_jax(jnp.float64)
    rows, cols = jnp.meshgrid(
        jnp.arange(cam.height, dtype=jnp.float64) + 0.5,
        jnp.arange(cam.width, dtype=jnp.float64) + 0.5,
        indexing="ij",
    )
    poly = jnp.full((cam.height, cam.width), g, dtype=jnp.int32)
    x, view = pixel_points(params, surf, poly, cols, rows, cam.width, cam.height)
    uv = jnp.einsum("ij,...j->...i", surf.uv_grad[g], x - surf.p0[g]) + surf.uv0[g]
    return Pixels(x, view, uv, poly), params, surf


# ---------------------------------------------------------------------------- the variants
def phong(params, surf, px: Pixels, albedo, normal):
    """ambient·ρ + ρ·E·max(0, n·ω) + ks·E·max(0, r·v)^shininess for light 0 (as shade_light,
    but with a per-pixel albedo ρ (H, W, 3))."""
    w, e = light_terms(light0(params), px.x)
    ndotl = jnp.sum(normal * w, -1)
    refl = 2.0 * ndotl[..., None] * normal - w
    rv = jnp.sum(refl * px.view, -1)
    pos = rv > 0
    shin = surf.shininess[px.poly]
    lobe = jnp.where(pos, jnp.power(jnp.where(pos, rv, 1.0), shin), 0.0)
    spec = surf.specular[px.poly] * e * lobe
    diffuse = albedo * (params.ambient + e * jnp.maximum(ndotl, 0.0))[..., None]
    return diffuse + spec[..., None]


def light0(params):
    """Light 0 in the renderer's (source, is_point, strength) form (``render._render``)."""
    lt = params.lights[0]
    if isinstance(lt, PointLightParams):
        return (lt.position, jnp.asarray(True), lt.intensity)
    return (lt.direction, jnp.asarray(False), lt.irradiance)


def with_light(params, pos):
    return eqx.tree_at(lambda p: p.lights[0].position, params, pos)


def make_variants(params, surf, px: Pixels, bump):
    """{name: (fn(pos, table) -> image (H, W, 3), table or None)} for the four variants."""
    ru, rv = (float(r) for r in bump.repeat)
    flat_n = surf.normal[px.poly]
    albedo = surf.albedo[px.poly]
    rgb = jnp.asarray(colour_texture(bump.table))
    gray = jnp.asarray(bump.table, dtype=jnp.float64)

    def f_phong(pos, _table):
        return phong(with_light(params, pos), surf, px, albedo, flat_n)

    def f_texture_rgb(pos, table):
        look = jax.vmap(lambda t: lookup(t, px.uv, repeat=(ru, rv))[0])  # (3, H, W)
        return phong(with_light(params, pos), surf, px, jnp.moveaxis(look(table), 0, -1), flat_n)

    def f_texture_gray(pos, table):
        f = lookup(table, px.uv, repeat=(ru, rv))[0]
        return phong(with_light(params, pos), surf, px, albedo * f[..., None], flat_n)

    def f_bump(pos, table):
        n = bump_normal(
            table, px.uv, flat_n, surf.pu[px.poly], surf.pv[px.poly],
            repeat=(ru, rv), scale=float(bump.scale), mode=bump.mode,
        )  # fmt: skip
        return phong(with_light(params, pos), surf, px, albedo, n)

    def f_bump_elementwise(pos, table):
        # bump_normal with lookup replaced by lookup_elementwise (same frame and formula)
        _, fu, fv = lookup_elementwise(table, px.uv, (ru, rv))
        pu, pv = surf.pu[px.poly], surf.pv[px.poly]
        big_n = flat_n * jnp.linalg.norm(jnp.cross(pu, pv), axis=-1)[..., None]
        s = float(bump.scale)
        n = perturbed_normal(big_n, pu, pv, s * fu, s * fv, mode=bump.mode)
        return phong(with_light(params, pos), surf, px, albedo, n)

    return {
        "phong": (f_phong, None),
        "texture_rgb": (f_texture_rgb, rgb),
        "texture_gray": (f_texture_gray, gray),
        "bump": (f_bump, gray),
        "bump_elementwise": (f_bump_elementwise, gray),
    }


def lookup_elementwise(table, uv, repeat):
    """A candidate for ``jaxshade.rendering.bump.lookup`` (bilinear mode), written for speed: the 12
    table entries that bilinear F and its one-cell central differences use, gathered one by one from
    the flattened table, combined with elementwise lerps (no (4, 4) patch, no einsum). Same values
    as ``lookup`` (checked in :func:`check_elementwise`).

    Returns (F, Fu, Fv), each of uv's batch shape.
    """
    h, w = table.shape
    ru, rv = repeat
    x = ru * uv[..., 0] * w
    y = rv * uv[..., 1] * h
    x0, y0 = jnp.floor(x), jnp.floor(y)
    fx, fy = x - x0, y - y0
    c = [jnp.mod(x0 + o, w).astype(jnp.int32) for o in (-1, 0, 1, 2)]
    r = [jnp.mod(y0 + o, h).astype(jnp.int32) for o in (-1, 0, 1, 2)]
    flat = table.reshape(-1)

    def t(i, j):  # F at row offset i - 1, column offset j - 1 from the cell corner
        return flat[r[i] * w + c[j]]

    def lerp(a, b, s):
        return a + (b - a) * s

    f11, f12, f21, f22 = t(1, 1), t(1, 2), t(2, 1), t(2, 2)
    f = lerp(lerp(f11, f12, fx), lerp(f21, f22, fx), fy)
    du = lerp(lerp(f12 - t(1, 0), t(1, 3) - f11, fx), lerp(f22 - t(2, 0), t(2, 3) - f21, fx), fy)
    dv = lerp(lerp(f21 - t(0, 1), f22 - t(0, 2), fx), lerp(t(3, 1) - f11, t(3, 2) - f12, fx), fy)
    return f, 0.5 * du * (ru * w), 0.5 * dv * (rv * h)


def check_elementwise(bump, px: Pixels) -> float:
    """Max |lookup_elementwise − jaxshade.rendering.bump.lookup| over F, Fu, Fv at the pixels'
    uv."""
    rep = tuple(float(r) for r in bump.repeat)
    table = jnp.asarray(bump.table, dtype=jnp.float64)
    a = lookup(table, px.uv, repeat=rep)
    b = lookup_elementwise(table, px.uv, rep)
    return max(float(jnp.max(jnp.abs(p - q))) for p, q in zip(a, b, strict=True))


def check_against_shade_light(params, surf, px: Pixels) -> float:
    """Max |our Phong − ambient·ρ − jaxshade.rendering.shading.shade_light| over the pixels."""
    n = surf.normal[px.poly]
    ref = surf.albedo[px.poly] * params.ambient + shade_light(
        params, surf, light0(params), px.poly, px.x, px.view, n
    )
    ours = phong(params, surf, px, surf.albedo[px.poly], n)
    return float(jnp.max(jnp.abs(ours - ref)))


# ---------------------------------------------------------------------------- timing
def compiled_pair(fn, pos, table):
    """(forward, gradient) jitted callables of no arguments, warmed up (compiled)."""

    def loss(p, t):
        return jnp.mean(fn(p, t) ** 2)

    fwd = jax.jit(fn)
    if table is None:
        grad = jax.jit(jax.grad(loss, argnums=0))
    else:
        grad = jax.jit(jax.grad(loss, argnums=(0, 1)))

    def run_fwd():
        return fwd(pos, table).block_until_ready()

    def run_grad():
        return jax.block_until_ready(grad(pos, table))

    run_fwd()
    run_grad()
    return run_fwd, run_grad


def renderer_pair(scene: Scene):
    r = Renderer(scene)
    p0 = r.params0

    def loss(p):
        return jnp.mean(r(p) ** 2)

    grad = jax.jit(jax.grad(loss))

    def run_fwd():
        return r(p0).block_until_ready()

    def run_grad():
        return jax.block_until_ready(grad(p0))

    run_fwd()
    run_grad()
    return run_fwd, run_grad


def interleaved(jobs: dict, repeat: int) -> dict:
    """Median seconds of each job, calling every job once per round, ``repeat`` rounds."""
    times = {k: [] for k in jobs}
    for _ in range(repeat):
        for k, job in jobs.items():
            t = time.perf_counter()
            job()
            times[k].append(time.perf_counter() - t)
    return {k: statistics.median(v) for k, v in times.items()}


# ---------------------------------------------------------------------------- main
def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="tiny run for the smoke test")
    ap.add_argument("--sizes", type=int, nargs="+", default=None)
    ap.add_argument("--repeat", type=int, default=None)
    ap.add_argument("--no-renderer", action="store_true", help="skip the full-Renderer timing")
    ap.add_argument("--out", type=pathlib.Path, default=OUT)
    args = ap.parse_args(argv)
    sizes = args.sizes or ([24] if args.quick else [256, 512])
    repeat = args.repeat or (2 if args.quick else 15)
    if repeat < 1 or min(sizes) < 2:
        raise SystemExit(f"--repeat must be >= 1 and --sizes >= 2, got {repeat}, {sizes}")
    out = args.out
    out.mkdir(parents=True, exist_ok=True)

    base = load_scene(ROOT / "data" / "bump-plane.json")
    g, mat_name = bump_polygon(base)
    shaded = specular_scene(base, mat_name)
    bump = shaded.materials[mat_name].bump

    rows, checks = [], []
    for n in sizes:
        px, params, surf = make_pixels(sized(shaded, n), g)
        checks.append((n, check_against_shade_light(params, surf, px),
                       check_elementwise(bump, px)))
        pos = params.lights[0].position
        jobs = {}
        for name, (fn, table) in make_variants(params, surf, px, bump).items():
            f, gr = compiled_pair(fn, pos, table)
            jobs[("shading", name, "forward")] = f
            jobs[("shading", name, "gradient")] = gr
        if not args.no_renderer:
            for name, scene in (("renderer_bump", base), ("renderer_no_bump", without_bump(base))):
                f, gr = renderer_pair(sized(scene, n))
                jobs[("renderer", name, "forward")] = f
                jobs[("renderer", name, "gradient")] = gr
        med = interleaved(jobs, repeat)
        for (part, name, mode), t in med.items():
            rows.append({"pixels": n, "part": part, "variant": name, "mode": mode, "seconds": t})

    ratios = ratio_rows(rows, sizes)
    head = (
        f"jax {jax.__version__}, numpy {np.__version__}, {platform.machine()}, float64, "
        f"{jax.devices()[0].platform}, medians of {repeat} interleaved rounds"
    )
    write_csv(out / "bump_timing.csv", rows)
    md = markdown(rows, ratios, sizes)
    (out / "bump_timing.md").write_text(f"{head}\n\n{md}\n", encoding="utf-8")
    plot(rows, sizes, out / "bump_timing.png")
    print(head)
    for n, err, err_l in checks:
        print(f"{n}²: our Phong vs jaxshade.rendering.shading.shade_light, max |diff| = {err:.2e}")
        print(f"{n}²: lookup_elementwise vs jaxshade.rendering.bump.lookup, "
              f"max |diff| = {err_l:.2e}")
    print(md)
    print(f"wrote {out}")


def ratio_rows(rows: list[dict], sizes) -> list[dict]:
    t = {(r["pixels"], r["variant"], r["mode"]): r["seconds"] for r in rows}
    out = []
    for n in sizes:
        for mode in ("forward", "gradient"):
            rec = {"pixels": n, "mode": mode}
            rec["bump/phong"] = t[(n, "bump", mode)] / t[(n, "phong", mode)]
            rec["bump/texture_rgb"] = t[(n, "bump", mode)] / t[(n, "texture_rgb", mode)]
            rec["bump/texture_gray"] = t[(n, "bump", mode)] / t[(n, "texture_gray", mode)]
            rec["bump_elementwise/phong"] = (
                t[(n, "bump_elementwise", mode)] / t[(n, "phong", mode)]
            )
            if (n, "renderer_bump", mode) in t:
                rec["renderer bump/no bump"] = (
                    t[(n, "renderer_bump", mode)] / t[(n, "renderer_no_bump", mode)]
                )
            out.append(rec)
    return out


def write_csv(path: pathlib.Path, rows: list[dict]) -> None:
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})


def markdown(rows: list[dict], ratios: list[dict], sizes) -> str:
    t = {(r["pixels"], r["variant"], r["mode"]): r["seconds"] for r in rows}
    names = [v for v in (*VARIANTS, "renderer_no_bump", "renderer_bump")
             if any(k[1] == v for k in t)]  # fmt: skip
    cols = [(n, m) for n in sizes for m in ("forward", "gradient")]
    lines = [
        "Median milliseconds per call",
        "",
        "| variant | " + " | ".join(f"{n}² {m}" for n, m in cols) + " |",
        "| --- |" + " ---: |" * len(cols),
    ]
    for v in names:
        cells = [f"{1e3 * t[(n, v, m)]:.2f}" for n, m in cols]
        lines.append(f"| {v} | " + " | ".join(cells) + " |")
    lines += [
        "",
        f"Ratios (Blinn 1978: bump/Phong ≈ {BLINN['bump/phong']:g}, bump/texture ≈ "
        f"{BLINN['bump/texture']:g}; target bump/Phong ≤ {TARGET_BUMP_OVER_PHONG:g})",
        "",
        "| pixels | mode | bump/Phong | target met | bump/texture RGB | bump/texture gray | "
        "bump_elementwise/Phong | Renderer bump/no bump |",
        "| ---: | --- | ---: | --- | ---: | ---: | ---: | ---: |",
    ]
    for r in ratios:
        ok = "yes" if r["bump/phong"] <= TARGET_BUMP_OVER_PHONG else "no"
        rend = f"{r['renderer bump/no bump']:.2f}" if "renderer bump/no bump" in r else "–"
        lines.append(
            f"| {r['pixels']}² | {r['mode']} | {r['bump/phong']:.2f} | {ok} | "
            f"{r['bump/texture_rgb']:.2f} | {r['bump/texture_gray']:.2f} | "
            f"{r['bump_elementwise/phong']:.2f} | {rend} |"
        )
    return "\n".join(lines)


def plot(rows: list[dict], sizes, path: pathlib.Path) -> None:
    t = {(r["pixels"], r["variant"], r["mode"]): r["seconds"] for r in rows}
    names = [v for v in (*VARIANTS, "renderer_no_bump", "renderer_bump")
             if any(k[1] == v for k in t)]  # fmt: skip
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8), sharey=False)
    width = 0.8 / len(sizes)
    for ax, mode in zip(axes, ("forward", "gradient"), strict=True):
        xs = np.arange(len(names))
        for i, n in enumerate(sizes):
            ax.bar(xs + i * width, [1e3 * t[(n, v, mode)] for v in names], width, label=f"{n}²")
        ax.set_xticks(xs + width * (len(sizes) - 1) / 2, names, rotation=20, fontsize=8)
        ax.set_yscale("log")
        ax.set_ylabel("median ms per call")
        ax.set_title(mode)
        ax.legend(fontsize=8)
    fig.suptitle("Shading cost: Phong, colour texture, Blinn bump (and the full Renderer)")
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


if __name__ == "__main__":
    main()
