"""From how far can an object's pose be recovered from one image (``jaxshade fit-object``)?

Question: a box on a floor, lit by a point and a directional light, is moved by a rigid motion
of growing size k × (a fixed direction: translation (0.6, −0.5, 0.3)·k × the box's size,
rotation (0.5, −0.4, 0.7)·k rad); the target is the reference render (numpy) of the moved
scene. ``fit_object`` (the engine of ``fit-object``) starts at the identity with the local
search only (``--search`` picks another). Per k: the largest vertex error over the box
(× scene diagonal), the corner-set error (the same for the box's corners as unordered sets:
zero for a symmetric pose), the verdict, iterations, topology restarts and wall time. The
basin is the range of k that converges to the truth (vertex error ≤ 1e-6 × diagonal).

Command::

    .venv/bin/python experiments/recover_object.py            # k = 0.02 … 0.64, 48²
    .venv/bin/python experiments/recover_object.py --quick    # k = 0.05, 0.2 at 32²
    .venv/bin/python experiments/recover_object.py --k 0.96 1.28 1.6 2.0 \
        --out experiments/out/recover_object_far.csv           # beyond the local basin

Writes ``experiments/out/recover_object.csv`` (the table printed; ``--out`` elsewhere).
Last result (2026-12-20, 48², experiments/README.md has the table): the local basin along
this direction reaches k = 0.64 (≤ 1e-13 × diagonal); at k = 0.96 the cube lands exactly on
the truth's corners in a symmetric pose (same image, ``converged``); from k = 1.28
``local_minimum``. The first fit pays the
solver step's compilation (minutes on the shared 2-core CPU); later fits in the same size
bucket reuse it.
"""

from __future__ import annotations

import argparse
import csv
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

from jaxshade.fitting.object_fit import fit_object  # noqa: E402
from jaxshade.reference import render_reference  # noqa: E402
from jaxshade.scene.generators import box, floor  # noqa: E402
from jaxshade.scene.model import Camera, DirectionalLight, Material, PointLight, Scene  # noqa: E402

OUT = Path(__file__).resolve().parent / "out"
T_DIR, W_DIR = np.array([0.6, -0.5, 0.3]), np.array([0.5, -0.4, 0.7])


def scene(size: int) -> Scene:
    """A closed unit box (centre (0, 0, 0.8)) over a 6 × 6 floor, two lights, ``size``²."""
    cam = Camera(eye=np.array([0.5, -6.0, 5.0]), target=np.zeros(3), up=np.array([0.0, 0, 1]),
                 fov_y_deg=40.0, width=size, height=size)
    return Scene("pose", 0.1, 0.0, {"m": Material(albedo=np.array([0.8, 0.8, 0.8]))},
                 (floor(6.0, material="m"), box((0.0, 0.0, 0.8), 1.0, material="m")),
                 (PointLight(np.array([1.3, 0.7, 5.0]), 20.0),
                  DirectionalLight(np.array([0.3, 0.2, -1.0]), 1.0)), cam)  # fmt: skip


def vertex_error(a: Scene, b: Scene) -> float:
    return max(float(np.max(np.abs(pa.vertices - pb.vertices)))
               for pa, pb in zip(a.objects[1].polygons, b.objects[1].polygons))  # fmt: skip


def corner_set_error(a: Scene, b: Scene) -> float:
    """Hausdorff distance between the box's vertex *sets* in ``a`` and ``b``: zero when the
    fitted box occupies the truth's place with its faces relabelled (a cube's symmetry: the
    image cannot tell those poses apart)."""
    pa = np.unique(np.concatenate([p.vertices for p in a.objects[1].polygons]).round(12), axis=0)
    pb = np.unique(np.concatenate([p.vertices for p in b.objects[1].polygons]).round(12), axis=0)
    d = np.linalg.norm(pa[:, None, :] - pb[None, :, :], axis=-1)
    return float(max(d.min(axis=1).max(), d.min(axis=0).max()))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--size", type=int, default=None)
    ap.add_argument("--k", type=float, nargs="*", default=None)
    ap.add_argument("--search", default="local", choices=("local", "auto", "global"))
    ap.add_argument("--out", default=str(OUT / "recover_object.csv"))
    args = ap.parse_args()
    size = args.size or (32 if args.quick else 48)
    ks = args.k or ([0.05, 0.2] if args.quick else [0.02, 0.04, 0.08, 0.16, 0.32, 0.64])
    base = scene(size)
    box_size = float(np.sqrt(3.0))
    rows = []
    for k in ks:
        t, w = T_DIR * k * box_size, W_DIR * k
        truth = base.with_motion("box", translation=t, rotation=w)
        target = render_reference(truth)
        t0 = time.perf_counter()
        try:
            got = fit_object(base, target, "box", search=args.search)
            err = vertex_error(got.scene, truth) / base.diagonal
            err_set = corner_set_error(got.scene, truth) / base.diagonal
            res = got.search.best
            row = (k, float(np.linalg.norm(t)), float(np.linalg.norm(w)), err, err_set,
                   got.search.verdict.verdict, res.iterations, res.topology_updates,
                   time.perf_counter() - t0)  # fmt: skip
        except Exception as e:  # noqa: BLE001 - a failed fit is a row of the table
            row = (k, float(np.linalg.norm(t)), float(np.linalg.norm(w)), float("nan"),
                   float("nan"), f"error: {type(e).__name__}", 0, 0, time.perf_counter() - t0)
        rows.append(row)
        print(f"| {row[0]:.2f} | {row[1]:.3f} | {row[2]:.3f} | {row[3]:.2e} | {row[4]:.2e} | "
              f"{row[5]} | {row[6]} | {row[7]} | {row[8]:.1f} |", flush=True)
    Path(args.out).parent.mkdir(exist_ok=True)
    with open(args.out, "w", newline="") as fh:
        wr = csv.writer(fh)
        wr.writerow(["k", "translation", "rotation_rad", "vertex_error_over_diag",
                     "corner_set_error_over_diag", "verdict",
                     "iterations", "topology_updates", "seconds"])
        wr.writerows(rows)


if __name__ == "__main__":
    print("| k | |t| | |w| (rad) | vertex error / diag | corner-set error / diag | verdict | "
          "iterations | topology updates | seconds |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    main()
