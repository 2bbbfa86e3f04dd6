"""Designing an overhang with lit-area gradients, against a brute-force sweep.

Question: a south-facing window (2 × 1.5, at latitude 40° N) gets an overhang above it: a
horizontal plate whose height h above the window's top and depth d (out from the wall) are
the design. Minimise the window's summer-solstice-noon sunlit area plus a material cost λ d²
while keeping its winter-solstice-noon sunlit area ≥ B (90 % of the window). How do the
answer and the time of a gradient method (SLSQP on the exact lit areas and their JAX
derivatives, ``jaxshade.LitAreas`` with object motions) compare with a brute-force sweep of
the same objective (the numpy clipper on an n × n grid of designs)? Noon sun: elevation
90° − 40° ± 23.44°, from due south, so the problem has a closed form to check both against:
sunlit area = W (H + h − d tan e) (while the shadow line crosses the window), and with the
winter constraint active d* = W (tan e_s − tan e_w) / (2 λ), h* = d*·tan e_w − (H − B/W).

The design moves the overhang object: depth by a uniform scale s = d / d0 about its centroid
(the plate is 4·s wide, always wider than the window, so its width does not matter at noon)
plus the translation that keeps its back edge at the wall, height by a vertical translation.

Command::

    .venv/bin/python experiments/overhang_design.py            # 41 × 41 sweep
    .venv/bin/python experiments/overhang_design.py --quick    # 11 × 11 sweep

Writes ``experiments/out/overhang_design.csv`` (the table printed).
"""

from __future__ import annotations

import argparse
import csv
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import equinox as eqx  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
from scipy.optimize import minimize  # noqa: E402

from jaxshade.rendering.lit_area import LitAreas  # noqa: E402
from jaxshade.rendering.params import params_from_scene  # noqa: E402
from jaxshade.scene.model import Camera, DirectionalLight, Material, Polygon, Scene, SceneObject  # noqa: E402
from jaxshade.topology import compute_shadows, lit_areas  # noqa: E402

OUT = Path(__file__).resolve().parent / "out"
LAT = 40.0
W, H, Z0 = 2.0, 1.5, 1.0  # window width, height, sill height
GAP = 0.01  # the overhang's back edge stands this far off the wall (no contact with the window)
D0, H0 = 0.3, 0.1  # the scene's overhang (the start): depth and height above the window top
LAMBDA = 8.0  # material cost per depth²
B = 0.9 * W * H  # winter sunlit area bound
BOUNDS = ((0.0, 0.6), (0.05, 0.8))  # h, d


def sun_direction(elevation_deg: float) -> np.ndarray:
    """Travel direction of noon sunlight from due south (−y) at this elevation (+x east,
    +y north, +z up)."""
    e = np.deg2rad(elevation_deg)
    return np.array([0.0, np.cos(e), -np.sin(e)])


E_SUMMER, E_WINTER = 90.0 - LAT + 23.44, 90.0 - LAT - 23.44


def scene() -> Scene:
    window = Polygon(vertices=np.array([[-1.0, 0.0, Z0], [1.0, 0.0, Z0],
                                        [1.0, 0.0, Z0 + H], [-1.0, 0.0, Z0 + H]]))  # faces −y
    z = Z0 + H + H0
    plate = Polygon(vertices=np.array([[-2.0, -GAP, z], [2.0, -GAP, z], [2.0, -GAP - D0, z],
                                       [-2.0, -GAP - D0, z]]), two_sided=True)
    cam = Camera(eye=np.array([0.0, -8.0, 3.0]), target=np.array([0.0, 0.0, 1.5]),
                 up=np.array([0.0, 0.0, 1.0]), fov_y_deg=40.0, width=16, height=16)
    return Scene("overhang", 0.1, 0.0, {"m": Material(albedo=np.array([0.8, 0.8, 0.8]))},
                 (SceneObject("window", "m", (window,)), SceneObject("overhang", "m", (plate,))),
                 (DirectionalLight(sun_direction(E_SUMMER), 1.0),
                  DirectionalLight(sun_direction(E_WINTER), 1.0)), cam)  # fmt: skip


def motion_of(h, d):
    """(translation, log scale) of the overhang for design (h, d) (works on numpy and JAX)."""
    xp = jnp if isinstance(h, jax.Array) or isinstance(d, jax.Array) else np
    s = d / D0
    return xp.stack([0.0 * h, (D0 / 2.0) * (1.0 - s), h - H0]), xp.log(s)


def numpy_areas(base: Scene, h: float, d: float) -> tuple[float, float]:
    """(summer, winter) sunlit window area from the clipper on the numpy-moved scene."""
    t, log_s = motion_of(h, d)
    moved = base.with_motion("overhang", translation=t, scale=float(np.exp(log_s)))
    la = lit_areas(moved, compute_shadows(moved))
    return float(la[0, 0]), float(la[0, 1])


def closed_form() -> tuple[float, float]:
    """(h*, d*): sunlit area W (H + h − (d + GAP) tan e); the winter bound active."""
    ts, tw = np.tan(np.deg2rad(E_SUMMER)), np.tan(np.deg2rad(E_WINTER))
    d = W * (ts - tw) / (2 * LAMBDA)
    return (d + GAP) * tw - (H - B / W), d


def sweep(base: Scene, n: int):
    t0 = time.perf_counter()
    best = (np.inf, None)
    for h in np.linspace(*BOUNDS[0], n):
        for d in np.linspace(*BOUNDS[1], n):
            a_s, a_w = numpy_areas(base, h, d)
            f = a_s + LAMBDA * d * d
            if a_w >= B and f < best[0]:
                best = (f, (h, d))
    return best[1], best[0], time.perf_counter() - t0, n * n


def _design_params(p0, z):
    t, log_s = motion_of(z[0], z[1])
    return eqx.tree_at(lambda p: (p.motions[1].translation, p.motions[1].log_scale), p0,
                       (t, log_s))


@eqx.filter_jit
def _problem(areas_arrays, p0, z):
    """(objective, winter constraint g ≥ 0, their gradients) at design z = (h, d)."""
    from jaxshade.rendering.lit_area import lit_areas_at

    def parts(z):
        a = lit_areas_at(areas_arrays, _design_params(p0, z))[0]  # window: (summer, winter)
        return jnp.stack([a[0] + LAMBDA * z[1] ** 2, a[1] - B])

    return parts(z), jax.jacfwd(parts)(z)


def gradient_design(base: Scene):
    """SLSQP from the scene's design with exact JAX values and gradients (one compiled
    function); the topology is re-derived at the answer and the solve repeated if it
    changed. Returns (design, objective, seconds, evaluations, compile seconds)."""
    t0 = time.perf_counter()
    p0 = params_from_scene(base, motions=True)
    x = np.array([H0, D0])
    evals, compile_s = 0, 0.0
    for _ in range(5):
        areas = LitAreas(base, params=_design_params(p0, jnp.asarray(x)))  # topology at x
        memo = {}

        def at(z, areas=areas, memo=memo):
            key = tuple(np.asarray(z, dtype=np.float64))
            if key not in memo:
                v, j = _problem(areas.arrays, p0, jnp.asarray(key))
                memo.clear()
                memo[key] = (np.asarray(v), np.asarray(j))
            return memo[key]

        if compile_s == 0.0:
            tc = time.perf_counter()
            at(x)
            compile_s = time.perf_counter() - tc
        res = minimize(lambda z: float(at(z)[0][0]), x, method="SLSQP",
                       jac=lambda z: at(z)[1][0], bounds=BOUNDS,
                       constraints=[{"type": "ineq", "fun": lambda z: float(at(z)[0][1]),
                                     "jac": lambda z: at(z)[1][1]}],
                       options={"ftol": 1e-15, "maxiter": 200})  # fmt: skip
        evals += int(res.nfev) + int(res.njev)
        same = areas.holds(_design_params(p0, jnp.asarray(res.x)))
        x = res.x
        if same:
            break
    return x, float(res.fun), time.perf_counter() - t0, evals, compile_s


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="11 × 11 sweep")
    ap.add_argument("--n", type=int, default=None, help="sweep points per axis (default 41)")
    args = ap.parse_args()
    n = args.n or (11 if args.quick else 41)
    base = scene()
    h_ref, d_ref = closed_form()
    f_ref = numpy_areas(base, h_ref, d_ref)[0] + LAMBDA * d_ref**2
    (h_g, d_g), f_g, t_g, evals, t_compile = gradient_design(base)
    (h_b, d_b), f_b, t_b, runs = sweep(base, n)
    rows = [
        ("closed form", h_ref, d_ref, f_ref, *numpy_areas(base, h_ref, d_ref), "", ""),
        ("gradient (SLSQP, JAX)", h_g, d_g, f_g, *numpy_areas(base, h_g, d_g), t_g,
         f"{evals} value/gradient calls; {t_compile:.1f} s of it compiling"),
        (f"brute force {n}x{n}", h_b, d_b, f_b, *numpy_areas(base, h_b, d_b), t_b,
         f"{runs} clipper runs"),
    ]
    OUT.mkdir(exist_ok=True)
    with open(OUT / "overhang_design.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["method", "h", "d", "objective", "summer_area", "winter_area", "seconds",
                    "work"])
        w.writerows(rows)
    print(f"winter bound B = {B:.4g}, λ = {LAMBDA}, noon elevations {E_SUMMER:.2f}° "
          f"(summer) / {E_WINTER:.2f}° (winter)")
    print("| method | h | d | objective | summer area | winter area | seconds | work |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for r in rows:
        sec = f"{r[6]:.2f}" if r[6] != "" else ""
        print(f"| {r[0]} | {r[1]:.6f} | {r[2]:.6f} | {r[3]:.6f} | {r[4]:.6f} | {r[5]:.6f} | "
              f"{sec} | {r[7]} |")
    print(f"gradient vs closed form: |Δh| = {abs(h_g - h_ref):.2e}, "
          f"|Δd| = {abs(d_g - d_ref):.2e}; sweep: |Δh| = {abs(h_b - h_ref):.2e}, "
          f"|Δd| = {abs(d_b - d_ref):.2e}")


if __name__ == "__main__":
    main()
