"""``jaxshade fit-bump SCENE TARGET [TARGET ...] --material NAME [-o TABLE.npy] [--json]``.

Fits the bump table F of material NAME so that renders of SCENE match the targets
(``shared/spec/cli.md``): one TARGET is the scene lit by all its lights; as many TARGETs as
the scene has lights means TARGET k is the scene lit by light k alone (plus ambient), as in
photometric stereo. The fit starts from a flat table (zeros) of the material's table shape;
everything but the table is held fixed.

What the images determine, and how the fit pins the rest (the table's constant and, for
even sizes, alternating patterns, which are removed from the answer): see
:mod:`jaxshade._fit.bump_problem`, which builds the problem (:func:`jaxshade.build_problem`).
``--smoothness W`` adds finite-difference residuals for noisy targets.

Solver: :func:`jaxshade._fit.default_solver` for the table's size: dense Levenberg–Marquardt
up to 64 unknowns, matrix-free (CG on the normal equations, JVPs and VJPs only) above, as
for a 64 × 64 table's 4,096 unknowns. Computation is in float64.
"""

from __future__ import annotations

import argparse
import math
from typing import Any

import numpy as np

from ..atomic import atomic_output
from ..io import load_scene
from ..scene import Scene
from . import (
    InputError,
    add_json_flag,
    emit_json,
    finite_or_none,
    read_targets,
    run_fit,
    use_jax,
    verb_parser,
)


def add_parser(subparsers: Any) -> None:
    p = verb_parser(
        subparsers,
        __name__,
        "Fit the bump table of material NAME so that renders of SCENE match the "
        "TARGETs: one TARGET = the scene lit by all its lights; one TARGET per light = TARGET k "
        "lit by light k alone plus ambient (photometric stereo). Starts from a flat table; the "
        "table is determined only up to a constant (and, for even sizes, alternating "
        "patterns), which are removed from the result.",
    )
    p.add_argument("scene", metavar="SCENE", help="scene JSON file")
    p.add_argument("targets", metavar="TARGET", nargs="+", help="target images (.png or .npy)")
    p.add_argument("--material", required=True, metavar="NAME", help="bump-mapped material")
    p.add_argument("-o", "--output", default=None, metavar="TABLE.npy", help="write the table")
    p.add_argument(
        "--smoothness",
        type=float,
        default=0.0,
        metavar="W",
        help="weight of the finite-difference smoothness residuals (default 0)",
    )
    p.add_argument(
        "--max-steps", type=int, default=256, metavar="N", help="solver steps (default 256)"
    )
    add_json_flag(p)
    p.set_defaults(func=run)


def _check_args(scene: Scene, args: argparse.Namespace) -> int:
    """Validate the options against the scene; returns the bump-table index of the material."""
    names = scene.bump_material_names()
    if args.material not in names:
        have = ", ".join(names) if names else "none"
        raise InputError(
            f"--material {args.material!r}: not a bump-mapped material of {args.scene} "
            f"(bump materials: {have})"
        )
    n_lights, n_targets = len(scene.lights), len(args.targets)
    if n_targets not in (1, n_lights):
        raise InputError(
            f"{n_targets} targets given: {args.scene} has {n_lights} light(s), so give one "
            f"target (all lights) or {n_lights} (one per light)"
        )
    w = args.smoothness
    if not (math.isfinite(w) and w >= 0):
        raise InputError(f"--smoothness {w}: must be a finite number >= 0")
    if args.max_steps < 1:
        raise InputError(f"--max-steps {args.max_steps}: must be >= 1")
    return names.index(args.material)


def _write_table(path: str, table: np.ndarray) -> None:
    with atomic_output(path) as tmp:
        with open(tmp, "wb") as f:
            np.save(f, table)


def run(args: argparse.Namespace) -> int:
    scene = load_scene(args.scene)
    m = _check_args(scene, args)
    targets = read_targets(scene, args.targets)

    use_jax()
    from .._fit import build_problem, default_solver, remove_null, select_bump_table

    model, params0, target, modes = build_problem(scene, m, targets, args.smoothness)
    shape = tuple(int(s) for s in params0.bump_tables[m].shape)
    solver = default_solver(shape[0] * shape[1], int(target.size))
    result = run_fit("fit-bump", args.material, model, params0, target,
                     select=select_bump_table(m), solver=solver, max_steps=args.max_steps)
    table = np.asarray(remove_null(result.value, modes), dtype=np.float64)
    if args.output is not None:
        _write_table(args.output, table)
    out = {
        "material": args.material,
        "table_shape": list(shape),
        "loss": finite_or_none(result.loss),
        "iterations": int(result.iterations),
        "seconds": float(result.seconds),
        # extra keys (not in the spec's list)
        "converged": bool(result.succeeded),
        "targets": len(targets),
        "smoothness": float(args.smoothness),
        "null_modes_removed": int(modes.shape[0]),
    }
    if args.output is not None:
        out["output"] = args.output
    if args.json:
        emit_json(out)
        return 0
    print(f"{args.scene}: bump table of {args.material!r} ({shape[0]}x{shape[1]}) fitted to "
          f"{len(targets)} target(s)")
    print(f"  loss {result.loss:.6g}, {out['iterations']} iterations, {out['seconds']:.2f} s")
    print(f"  range {table.min():.6g} .. {table.max():.6g} (mean and {modes.shape[0] - 1} "
          "alternating patterns removed)")
    if args.output is not None:
        print(f"  table written to {args.output}")
    return 0
