"""How much of a bump table do one-light images determine, and does the fit find that part?

Question: (1) Identifiability — for the bump plane of ``jaxshade.scene.bump_plane`` (24 × 40
table, repeat (2, 3), three one-light targets), what fraction of the table's directions do
the images determine (numerical rank of d images / d table, relative tolerance τ = 1e-6),
as the view tilts from frontal (90°) to grazing, and as the texels per pixel grow (smaller
images)? (2) Recovery — on issue 14's perspective case, the minimum-norm fit
(``jaxshade.fitting.min_norm``): iterations, wall time, whether it converges, the error of the
determined part (the fit minus the truth projected on the determined subspace, RMS / range of
the truth) and the whole error (null modes removed), and our rank count against an
independent one (numpy SVD of the Jacobian formed column by column by JVPs).

Method: the Jacobian is taken at the true table (a smooth random periodic table of range 1).
Counts use :class:`jaxshade.fitting.coloured.ColouredGram` (33 JVPs give the sparse J, whose
locality is verified; then JᵀJ and ``eigh``); the independent count forms the dense J
(``DenseSVD(block=96)``) — no colouring, no Gram matrix.

Command::

    .venv/bin/python experiments/bump_identifiability.py            # sweep + the fit case
    .venv/bin/python experiments/bump_identifiability.py --quick    # smoke test (tiny)
    .venv/bin/python experiments/bump_identifiability.py --fit-only

Writes ``experiments/out/bump_identifiability.csv`` (one row per view) and
``bump_identifiability.png``; the fit case ``bump_identifiability_fit.csv``.

Last result (2026-12-16; jax 0.10.2, numpy 2.4.6; shared 2-core x86_64 at load 16-24, so
times are upper bounds). Fit case, ``--fit-only`` (8° above the plane, 96 × 80, 24 × 40 table,
repeat (2, 3)): independent count 820 of 960, ours 820; 5 LM steps, converged (step criterion),
loss 2.7e-28, determined-part error 1.8e-15 of the range, whole error 0.11 (the undetermined
part of the truth, which no fit can see); fit 304 s of which 73 s compiling; the dense
independent count 636 s. Sweep (90° from ``--sweep-only``, stopped after its first row for
lack of machine time; the rest from scratch runs of :func:`view_row`'s computation; the
``--scales`` sweep not run yet): determined of 960 at
90° 956 (only the null modes undetermined), 35° 956, 12° 944, 10° 938 (900 at τ = 1e-5: the
only view with singular values between 1e-6 and 1e-5 of the largest), 8° 820, 7° 704, 5° 546.
Small-size sweep of both (2026-12-16, ``--sweep-only --table 12,20 --size 48,40 --scales
0.25,0.5,2 --scale-elevations 90,35``, load 8–23): of 240, 236 at 90°–35° (only the null
modes) down to 152 at 5°; against texels per pixel 236 from 0.23 to 5.8 and 144–165 at
14–19 (12 × 10 images). Tables in ``experiments/README.md``.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from jaxshade.fitting.coloured import ColouredGram, table_colouring  # noqa: E402
from jaxshade.fitting.identifiability import DenseSVD, identifiability  # noqa: E402
from jaxshade.fitting.min_norm import min_norm_least_squares  # noqa: E402
from jaxshade.scene.bump_plane import bump_plane_scene, smooth_table  # noqa: E402
from jaxshade.testing.bump_targets import one_light_targets  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent


def image_residual(scene, shape, targets=None):
    """x (flat table, (h·w,)) -> stacked one-light images of ``scene`` minus ``targets``."""
    from jaxshade.rendering import Renderer
    from jaxshade.rendering.params import params_from_scene

    parts = []
    for light in scene.lights:
        one = dataclasses.replace(scene, lights=(light,))
        parts.append((Renderer(one, dtype=jnp.float64), params_from_scene(one, jnp.float64)))
    tgt = 0.0 if targets is None else jnp.asarray(np.concatenate(targets).ravel())

    def fn(x):
        t = x.reshape(shape)
        imgs = [jnp.ravel(r(dataclasses.replace(p, bump_tables=(t,)))) for r, p in parts]
        return jnp.concatenate(imgs) - tgt

    return fn, parts


def covered_pixels(parts, shape) -> int:
    r, p = parts[0]
    img = np.asarray(r(dataclasses.replace(p, bump_tables=(jnp.zeros(shape),))))
    return int(np.sum(img.max(axis=2) > 0))


def view_row(shape, repeat, size, elevation, truth):
    scene = bump_plane_scene(shape, repeat=repeat, size=size, elevation_deg=elevation)
    fn, parts = image_residual(scene, shape)
    t0 = time.perf_counter()
    ident = identifiability(fn, jnp.asarray(truth.ravel()),
                            method=_coloured(shape))  # fmt: skip
    n = shape[0] * shape[1]
    texels = shape[0] * shape[1] * repeat[0] * repeat[1]
    row = dict(elevation_deg=elevation, width=size[0], height=size[1],
               table=f"{shape[0]}x{shape[1]}", repeat=f"{repeat[0]:g}x{repeat[1]:g}",
               unknowns=n, determined=ident.determined,
               fraction=ident.determined / n,
               texels_per_pixel=texels / max(covered_pixels(parts, shape), 1),
               unseen=int(np.sum(ident.determination < 1e-12)),
               seconds=round(time.perf_counter() - t0, 1))  # fmt: skip
    print(row, flush=True)
    return row


def _coloured(shape):
    from jaxshade.fitting.identifiability import GramEigh

    return GramEigh(gram=ColouredGram(tuple(int(c) for c in table_colouring(shape))))


def fit_case(shape, repeat, size, elevation, truth, dense_block=96):
    """Study (2): the minimum-norm fit on one view, against an independent dense count."""
    scene = bump_plane_scene(shape, repeat=repeat, size=size, elevation_deg=elevation)
    targets = one_light_targets(scene, truth)
    fn, _ = image_residual(scene, shape, targets)
    x_true = jnp.asarray(truth.ravel())
    t0 = time.perf_counter()
    dense = identifiability(fn, x_true, method=DenseSVD(block=dense_block))
    dense_s = time.perf_counter() - t0
    res = min_norm_least_squares(fn, np.zeros(truth.size), max_steps=100,
                                 gram=ColouredGram(tuple(int(c) for c in table_colouring(shape))))
    err = res.x - truth.ravel()
    rng_t = np.ptp(truth)
    det_err = dense.project(err)
    row = dict(elevation_deg=elevation, width=size[0], height=size[1],
               table=f"{shape[0]}x{shape[1]}", unknowns=truth.size,
               independent_determined=dense.determined, determined=res.identifiability.determined,
               iterations=res.iterations, converged=res.converged, message=res.message,
               loss=res.loss, determined_part_error=float(np.sqrt(np.mean(det_err**2)) / rng_t),
               whole_error=float(np.sqrt(np.mean((err - _null_part(err, shape)) ** 2)) / rng_t),
               fit_seconds=round(res.seconds, 1), compile_seconds=round(res.compile_seconds, 1),
               dense_seconds=round(dense_s, 1))  # fmt: skip
    print(row, flush=True)
    return row


def _null_part(v, shape):
    from jaxshade.fitting import null_modes

    m = null_modes(shape).reshape(-1, v.size)
    return m.T @ (m @ v)


def write_csv(rows, path):
    keys = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    with open(path, "w", newline="") as f:
        wr = csv.DictWriter(f, fieldnames=keys)
        wr.writeheader()
        wr.writerows(rows)


def plot(rows, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 2, figsize=(9, 3.5))
    by_angle = sorted((r for r in rows if r["study"] == "angle"), key=lambda r: r["elevation_deg"])
    ax[0].plot([r["elevation_deg"] for r in by_angle], [r["fraction"] for r in by_angle], "o-")
    ax[0].set_xlabel("camera elevation above the plane (deg)")
    ax[0].set_ylabel("determined / unknowns")
    for e in dict.fromkeys(r["elevation_deg"] for r in rows if r["study"] == "size"):
        by_size = sorted((r for r in rows if r["study"] == "size" and r["elevation_deg"] == e),
                         key=lambda r: r["texels_per_pixel"])
        ax[1].semilogx([r["texels_per_pixel"] for r in by_size],
                       [r["fraction"] for r in by_size], "o-", label=f"{e:g}°")
    ax[1].legend()
    ax[1].set_xlabel("texels per covered pixel")
    ax[1].set_ylabel("determined / unknowns")
    for a in ax:
        a.set_ylim(0, 1.02)
        a.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="tiny smoke test")
    ap.add_argument("--fit-only", action="store_true")
    ap.add_argument("--sweep-only", action="store_true", help="skip the fit case")
    ap.add_argument("--angles", default="90,35,15,10,8,7,5",
                    help="camera elevations of the sweep (deg, comma-separated)")
    ap.add_argument("--scales", default="0.5,2",
                    help="image size factors of the texels-per-pixel sweep (comma-separated)")
    ap.add_argument("--scale-elevations", default="35",
                    help="camera elevations (deg) at which the texels-per-pixel sweep runs")
    ap.add_argument("--table", default="24,40", help="table rows,columns (default 24,40)")
    ap.add_argument("--repeat", default="2,3", help="table repeats u,v (default 2,3)")
    ap.add_argument("--size", default="96,80", help="base image width,height (default 96,80)")
    ap.add_argument("--fit-elevation", type=float, default=8.0,
                    help="camera elevation (deg) of the fit case (default 8)")
    ap.add_argument("--out", default=str(ROOT / "experiments" / "out"))
    a = ap.parse_args(argv)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    if a.quick:
        shape, repeat, base = (8, 12), (2.0, 2.0), (24, 20)
        angles, scales = (90.0, 5.0), (0.5,)
        a.scale_elevations = "35"
    else:
        shape = tuple(int(v) for v in a.table.split(","))
        repeat = tuple(float(v) for v in a.repeat.split(","))
        base = tuple(int(v) for v in a.size.split(","))
        angles = tuple(float(v) for v in a.angles.split(","))
        scales = tuple(float(v) for v in a.scales.split(",") if v)
    truth = smooth_table(shape, seed=1)
    t0 = time.perf_counter()
    if not a.fit_only:
        rows = []
        for e in angles:
            rows.append(dict(study="angle", **view_row(shape, repeat, base, e, truth)))
            write_csv(rows, out / "bump_identifiability.csv")  # row by row: a stopped run keeps
        for e in (float(v) for v in a.scale_elevations.split(",") if v):  # ... what it did
            for s in scales:
                size = (int(base[0] * s), int(base[1] * s))
                rows.append(dict(study="size", **view_row(shape, repeat, size, e, truth)))
                write_csv(rows, out / "bump_identifiability.csv")
            if e in angles:  # the base size at this elevation, on the size curve too
                rows.append({**next(r for r in rows if r["elevation_deg"] == e), "study": "size"})
        write_csv(rows, out / "bump_identifiability.csv")
        plot(rows, out / "bump_identifiability.png")
    if a.sweep_only:
        return
    fit = fit_case(shape, repeat, base, 5.0 if a.quick else a.fit_elevation, truth,
                   dense_block=16 if a.quick else 96)
    write_csv([fit], out / "bump_identifiability_fit.csv")
    print(f"wrote {out}/bump_identifiability*.csv in {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
