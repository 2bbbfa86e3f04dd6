"""``jaxshade fit-bump SCENE TARGET [TARGET ...] --material NAME [-o TABLE.npy] [--json]``.

Fits the bump table F of material NAME so that renders of SCENE match the targets
(``docs/cli.md``): one TARGET is the scene lit by all its lights; as many TARGETs as
the scene has lights means TARGET k is the scene lit by light k alone (plus ambient), as in
photometric stereo. The fit starts from a flat table (zeros) of the material's table shape;
everything but the table is held fixed.

What the images determine: :mod:`jaxshade.fitting.bump_min_norm` (the fit) and
:mod:`jaxshade.fitting.identifiability` (the rank). The fit takes minimum-norm
Levenberg–Marquardt steps on JᵀJ (no inner iterative solve whose limit could end it), so the
table directions the targets do not determine — the lookup's null modes (constant and, for
even sizes, alternating patterns) and any texel no pixel sees — stay at the start (zero).
The JSON reports ``unknowns``, ``determined`` (numerical rank of the image Jacobian at the
solution, relative tolerance ``rank_tolerance``), ``undetermined`` and a ``verdict``
(:func:`jaxshade.fitting.verdict.images_verdict`, the rule of every fit); ``--uncertainty
OUT.npy`` writes the (h, w) map of each texel's determination. ``--smoothness W`` adds
finite-difference residuals for noisy targets. Computation is in float64.
"""

from __future__ import annotations

import argparse
import math
import sys
from typing import Any

import numpy as np

from ..errors import InputError
from ..io.atomic import atomic_output
from ..scene.document import load_scene
from ..scene.model import Scene
from .common import add_json_flag, emit_json, finite_or_none, read_targets, use_jax, verb_parser


def add_parser(subparsers: Any) -> None:
    p = verb_parser(
        subparsers,
        __name__,
        "Fit the bump table of material NAME so that renders of SCENE match the "
        "TARGETs: one TARGET = the scene lit by all its lights; one TARGET per light = TARGET k "
        "lit by light k alone plus ambient (photometric stereo). Starts from a flat table; the "
        "components the targets do not determine (the constant, alternating patterns for "
        "even sizes, texels no pixel sees) stay at zero; --uncertainty writes which.",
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
    p.add_argument("--uncertainty", default=None, metavar="OUT.npy",
                   help="write the (h, w) determination map: 1 determined, 0 unseen")
    p.add_argument("--rank-tolerance", type=float, default=1e-6, metavar="TAU",
                   help="relative tolerance on the Jacobian's singular values (default 1e-6)")
    p.add_argument("--noise-sigma", type=float, default=None, metavar="S",
                   help="target noise standard deviation for the verdict (default: estimated)")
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
    tau = args.rank_tolerance
    if not (math.isfinite(tau) and 1e-7 <= tau < 1):
        raise InputError(f"--rank-tolerance {tau}: must be in [1e-7, 1)")
    s = args.noise_sigma
    if s is not None and not (math.isfinite(s) and s > 0):
        raise InputError(f"--noise-sigma {s}: must be a positive finite number")
    return names.index(args.material)


def _write_npy(path: str, array: np.ndarray) -> None:
    with atomic_output(path) as tmp:
        with open(tmp, "wb") as f:
            np.save(f, array)


def _fit(scene: Scene, m: int, targets: list, args: argparse.Namespace):
    """The min-norm fit with a progress line; a one-line warning when it did not converge."""
    from ..fitting import StepInfo, fit_bump_table
    from ..io.progress import Progress

    with Progress(f"fit-bump {args.material}") as progress:
        def callback(step, loss, x):
            progress(StepInfo("step", 0, step, step, args.max_steps, loss, x))

        res = fit_bump_table(scene, targets, m, smoothness=args.smoothness,
                             tolerance=args.rank_tolerance, max_steps=args.max_steps,
                             callback=callback)  # fmt: skip
    if not res.solve.converged:
        print(f"jaxshade fit-bump: warning: the fit did not converge ({res.solve.message})",
              file=sys.stderr)
    return res


def _report(args, shape, res, verdict, n_targets) -> dict:
    ident = res.images
    out = {
        "material": args.material,
        "table_shape": list(shape),
        "loss": finite_or_none(res.solve.loss),
        "iterations": int(res.solve.iterations),
        "seconds": float(res.solve.seconds),
        "unknowns": ident.unknowns,
        "determined": ident.determined,
        "undetermined": ident.undetermined,
        "rank_tolerance": ident.rank_tolerance,
        "verdict": verdict.verdict,
        # extra keys (not in the spec's list)
        "residual_rms": finite_or_none(verdict.residual_rms),
        "noise_sigma": verdict.sigma,
        "converged": bool(res.solve.converged),
        "stop": res.solve.message,
        "targets": n_targets,
        "smoothness": float(args.smoothness),
        "null_modes_removed": res.null_modes,
    }
    for key in ("output", "uncertainty"):
        if getattr(args, key) is not None:
            out[key] = getattr(args, key)
    return out


def run(args: argparse.Namespace) -> int:
    scene = load_scene(args.scene)
    m = _check_args(scene, args)
    targets = read_targets(scene, args.targets)

    use_jax(args)
    from ..fitting.verdict import images_verdict

    res = _fit(scene, m, targets, args)
    shape = res.table.shape
    if args.output is not None:
        _write_npy(args.output, np.asarray(res.table, dtype=np.float64))
    if args.uncertainty is not None:
        _write_npy(args.uncertainty, np.asarray(res.determination, dtype=np.float64))
    verdict = images_verdict(res.solve.converged, res.image_loss, targets,
                             noise_sigma=args.noise_sigma)
    out = _report(args, shape, res, verdict, len(targets))
    if args.json:
        emit_json(out)
        return 0
    table = res.table
    print(f"{args.scene}: bump table of {args.material!r} ({shape[0]}x{shape[1]}) fitted to "
          f"{len(targets)} target(s)")
    print(f"  loss {res.solve.loss:.6g}, {out['iterations']} iterations, {out['seconds']:.2f} s")
    print(f"  {verdict.describe()}")
    print(f"  the targets determine {out['determined']} of the table's {out['unknowns']} "
          f"directions (rank tolerance {out['rank_tolerance']:g}); the other "
          f"{out['undetermined']} (the {res.null_modes} null modes among them) stay at zero")
    print(f"  range {table.min():.6g} .. {table.max():.6g}")
    for key, what in (("output", "table"), ("uncertainty", "determination map")):
        if key in out:
            print(f"  {what} written to {out[key]}")
    return 0
