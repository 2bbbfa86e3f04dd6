"""How accurate is Blinn's perturbed normal, and how does it depend on scale?

Question
    1. Blinn drops the term F (N/|N|)_u when differentiating the displaced surface P + ε F N/|N|.
       How fast does the angle between his N' = N + D and the exact normal of the displaced
       surface fall with the bump height ε (expected: like ε²), and where does it break down?
    2. Scaling the object by s (Blinn figure 9): "blinn" bumps flatten (tan θ ∝ 1/s), while
       "scale_invariant" keeps tan θ = sqrt(Fu² + Fv²). Measured on a bricks table.
    3. Table resolution: how fast do the table derivatives (bilinear + central differences,
       Blinn section 3; Catmull–Rom analytic) converge to the true derivative of a smooth F as
       the table grows?

Command
    .venv/bin/python experiments/bump_accuracy.py [--quick]

    Writes experiments/out/bump_accuracy_{order,scale,resolution}.csv and bump_accuracy.png.

Last result (2026-12-14; jax 0.10.2, numpy 2.4, float64; CPU, 2 shared cores; 7 s)
    1. max angle error over 200 random points, ε = 1e-4 .. 10 (26 values, ×1.58 apart):
       plane: 1e-16 rad at every ε (on a plane n_u = n_v = 0: Blinn's formula is exact);
       cylinder R = 2: fitted order 1.999 (ε = 1e-4 .. 1e-2); sphere R = 1: order 1.998.
       Breakdown (F = 0.6 + sin 3u cos 2v): the error reaches 1° at ε ≈ 0.25 (cylinder) and
       0.10 (sphere), 10 % of the bump angle itself at ε ≈ 0.16 and 0.063. On the cylinder the
       exact displaced surface turns inside out (normal points inward) from ε ≈ 6.3; Blinn's N'
       never points inward (D ⊥ N), so for large ε it is qualitatively wrong, not just inexact.
    2. bricks table (64², repeat 4, scale 0.02), object scaled by s, mean bump angle:
       s = 0.25 / 0.5 / 1 / 2 / 4 / 8: blinn 67.6° / 55.6° / 40.5° / 25.4° / 13.9° / 7.2°
       (the figure-9 flattening, tan θ ∝ 1/s); scale_invariant 40.5° at every s.
    3. F = sin 2πu cos 4πv + cos 2πv, max |Fu − exact| / max |exact| over 3000 points:
       table 32 → 256: bilinear + central differences 2.9e-2 → 4.7e-4 (order 1.99);
       Catmull–Rom analytic 6.2e-3 → 9.3e-5 (order 2.02, about 5× smaller).
"""

from __future__ import annotations

import argparse
import csv
import pathlib

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

from jaxshade.rendering import bump  # noqa: E402
from jaxshade.scene import patterns  # noqa: E402

OUT = pathlib.Path(__file__).parent / "out"


# ---------------------------------------------------------------------------- 1. order in ε
def smooth_f(u, v):
    """F(u, v) = 0.6 + sin 3u cos 2v with exact derivatives (values in [−0.4, 1.6])."""
    return (
        0.6 + np.sin(3 * u) * np.cos(2 * v),
        3 * np.cos(3 * u) * np.cos(2 * v),
        -2 * np.sin(3 * u) * np.sin(2 * v),
    )


def surface(kind, u, v):
    """(Pu, Pv, unit normal n, n_u, n_v), all exact."""
    one, zero = np.ones_like(u), np.zeros_like(u)
    if kind == "plane":
        pu = np.stack([2 * one, zero, zero], -1)
        pv = np.stack([zero, 0.5 * one, zero], -1)
        n = np.stack([zero, zero, one], -1)
        return pu, pv, n, 0 * n, 0 * n
    if kind == "cylinder":  # radius 2
        n = np.stack([np.cos(u), np.sin(u), zero], -1)
        nu = np.stack([-np.sin(u), np.cos(u), zero], -1)
        return 2 * nu, np.stack([zero, zero, one], -1), n, nu, 0 * n
    if kind == "sphere":  # unit sphere, u longitude, v latitude
        n = np.stack([np.cos(v) * np.cos(u), np.cos(v) * np.sin(u), np.sin(v)], -1)
        pu = np.stack([-np.cos(v) * np.sin(u), np.cos(v) * np.cos(u), zero], -1)
        pv = np.stack([-np.sin(v) * np.cos(u), -np.sin(v) * np.sin(u), np.cos(v)], -1)
        return pu, pv, n, pu, pv
    raise ValueError(kind)


def angle(a, b):
    return np.arctan2(np.linalg.norm(np.cross(a, b), axis=-1), (a * b).sum(-1))


def order_study(eps_values, npts):
    rng = np.random.default_rng(0)
    u, v = rng.uniform(0, 2 * np.pi, npts), rng.uniform(-1.2, 1.2, npts)
    rows = []
    for kind in ("plane", "cylinder", "sphere"):
        pu, pv, n, nu, nv = surface(kind, u, v)
        f, fu, fv = smooth_f(u, v)
        big_n = np.cross(pu, pv)
        for eps in eps_values:
            qu = pu + eps * (fu[:, None] * n + f[:, None] * nu)
            qv = pv + eps * (fv[:, None] * n + f[:, None] * nv)
            exact = np.cross(qu, qv)
            approx = np.asarray(bump.perturbed_normal(big_n, pu, pv, eps * fu, eps * fv))
            err = angle(approx, exact)
            bump_angle = angle(n, exact)
            rows.append(
                dict(
                    surface=kind,
                    eps=eps,
                    max_err_rad=err.max(),
                    max_rel_err=(err / np.maximum(bump_angle, 1e-300)).max(),
                    exact_flipped=float(np.mean((exact * n).sum(-1) < 0)),
                    blinn_flipped=float(np.mean((approx * n).sum(-1) < 0)),
                )
            )
    return rows


def fitted_order(rows, kind, lo=1e-4, hi=1e-2):
    sel = [r for r in rows if r["surface"] == kind and lo <= r["eps"] <= hi]
    x = np.log([r["eps"] for r in sel])
    y = np.log([max(r["max_err_rad"], 1e-300) for r in sel])
    return float(np.polyfit(x, y, 1)[0])


def first_eps(rows, kind, key, threshold):
    for r in rows:
        if r["surface"] == kind and r[key] >= threshold:
            return r["eps"]
    return float("nan")


# ---------------------------------------------------------------------------- 2. scale
def scale_study(scales):
    table = patterns.bricks(size=64)
    rng = np.random.default_rng(1)
    uv = rng.uniform(0, 1, (4000, 2))
    pu0, pv0 = np.array([1.0, 0, 0]), np.array([0, 1.0, 0])
    rows = []
    for s in scales:
        out = dict(s=s)
        for mode in bump.MODES:
            n1 = np.asarray(
                bump.bump_normal(
                    table, uv, [0, 0, 1.0], s * pu0, s * pv0, repeat=(4, 4), scale=0.02, mode=mode
                )
            )
            theta = np.degrees(np.arccos(np.clip(n1[:, 2], -1, 1)))
            bumped = theta > 1e-9
            out[f"{mode}_mean_deg"] = theta[bumped].mean()
            out[f"{mode}_max_deg"] = theta.max()
        rows.append(out)
    return rows


# ---------------------------------------------------------------------------- 3. resolution
def resolution_study(sizes):
    rng = np.random.default_rng(2)
    uv = rng.uniform(0, 1, (3000, 2))
    u, v = uv[:, 0], uv[:, 1]
    true_fu = 2 * np.pi * np.cos(2 * np.pi * u) * np.cos(4 * np.pi * v)
    rows = []
    for size in sizes:
        c = np.arange(size) / size
        table = (
            np.sin(2 * np.pi * c)[None, :] * np.cos(4 * np.pi * c)[:, None]
            + np.cos(2 * np.pi * c)[:, None]
        )
        out = dict(size=size)
        for interpolant in bump.INTERPOLANTS:
            _, fu, _ = bump.lookup(table, uv, interpolant=interpolant)
            out[f"{interpolant}_fu_err"] = np.abs(np.asarray(fu) - true_fu).max() / (2 * np.pi)
        rows.append(out)
    return rows


def slope(xs, ys):
    return float(np.polyfit(np.log(xs), np.log(ys), 1)[0])


def write_csv(path, rows):
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer points (smoke test)")
    ap.add_argument("--out", type=pathlib.Path, default=OUT, help="output folder")
    args = ap.parse_args(argv)
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    npts = 20 if args.quick else 200
    eps_values = np.geomspace(1e-4, 10, 6 if args.quick else 26)

    order_rows = order_study(eps_values, npts)
    write_csv(out / "bump_accuracy_order.csv", order_rows)
    print("1. angle error of Blinn's normal vs the exact displaced-surface normal")
    for kind in ("plane", "cylinder", "sphere"):
        worst = max(r["max_err_rad"] for r in order_rows if r["surface"] == kind)
        if kind == "plane":
            print(f"   plane: exact (max error {worst:.1e} rad at any ε)")
            continue
        print(
            f"   {kind}: fitted order {fitted_order(order_rows, kind):.3f}; "
            f"max error ≥ 1° at ε ≈ {first_eps(order_rows, kind, 'max_err_rad', np.radians(1)):.3g}"
            f", ≥ 10% of the bump angle at ε ≈ "
            f"{first_eps(order_rows, kind, 'max_rel_err', 0.1):.3g}; exact normal points inward"
            f" from ε ≈ {first_eps(order_rows, kind, 'exact_flipped', 1e-9):.3g}; "
            f"Blinn's ever: {max(r['blinn_flipped'] for r in order_rows if r['surface'] == kind)}"
        )
    # (on the sphere both Q_u and Q_v reverse where 1 + εF < 0, so the exact normal keeps
    # pointing outward even where the displaced surface has passed through the centre)

    scales = [0.25, 0.5, 1, 2, 4, 8]
    scale_rows = scale_study(scales)
    write_csv(out / "bump_accuracy_scale.csv", scale_rows)
    print("2. object scaled by s, bricks table, scale 0.02, repeat 4: mean bump angle (deg)")
    for r in scale_rows:
        print(
            f"   s = {r['s']:5.2f}: blinn {r['blinn_mean_deg']:7.3f}   "
            f"scale_invariant {r['scale_invariant_mean_deg']:7.3f}"
        )

    sizes = [8, 16, 32, 64, 128, 256]
    res_rows = resolution_study(sizes)
    write_csv(out / "bump_accuracy_resolution.csv", res_rows)
    print("3. table derivative error vs table size (max |Fu − exact| / max |exact|)")
    for r in res_rows:
        print(
            f"   {r['size']:4d}: bilinear+central {r['bilinear_fu_err']:.3e}   "
            f"catmull-rom {r['bicubic_fu_err']:.3e}"
        )
    for interpolant in bump.INTERPOLANTS:
        # fit the asymptotic range only: 8- and 16-entry tables under-resolve this F
        big = [r for r in res_rows if r["size"] >= 32]
        errs = [r[f"{interpolant}_fu_err"] for r in big]
        print(f"   order {interpolant} (sizes >= 32): {-slope([r['size'] for r in big], errs):.3f}")

    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return
    fig, ax = plt.subplots(1, 3, figsize=(15, 4.2))
    for kind in ("cylinder", "sphere"):
        sel = [r for r in order_rows if r["surface"] == kind]
        ax[0].loglog([r["eps"] for r in sel], [r["max_err_rad"] for r in sel], "o-", label=kind)
    e = np.array([1e-4, 1e-2])
    ax[0].loglog(e, e**2, "k--", label="ε²")
    ax[0].set(xlabel="bump height ε", ylabel="max angle error (rad)", title="Blinn vs exact")
    ax[0].legend()
    for mode in bump.MODES:
        ax[1].plot(scales, [r[f"{mode}_mean_deg"] for r in scale_rows], "o-", label=mode)
    ax[1].set_xscale("log", base=2)
    ax[1].set_xticks(scales, [f"{x:g}" for x in scales])
    ax[1].set(xlabel="object scale s", ylabel="mean bump angle (deg)")
    ax[1].set_title("Figure 9: flattening")
    ax[1].legend()
    for interpolant in bump.INTERPOLANTS:
        ax[2].loglog(sizes, [r[f"{interpolant}_fu_err"] for r in res_rows], "o-", label=interpolant)
    ax[2].set(xlabel="table size", ylabel="relative max error of Fu", title="table resolution")
    ax[2].legend()
    fig.tight_layout()
    fig.savefig(out / "bump_accuracy.png", dpi=110)
    print(f"wrote {out}/bump_accuracy_*.csv and bump_accuracy.png")


if __name__ == "__main__":
    main()
