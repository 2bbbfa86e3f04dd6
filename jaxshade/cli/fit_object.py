"""``jaxshade fit-object SCENE TARGET --object NAME [--fit translation,rotation,scale]
[--search auto|local|global] [--noise-sigma S] [-o FITTED.json] [--json]``.

Recovers a rigid motion of object NAME (translation; rotation as an axis-angle vector in
radians about the object's vertex centroid; uniform scale about the centroid) from the TARGET
image, starting at the identity (``docs/cli.md``); the library side is
:func:`jaxshade.fitting.object_fit.fit_object`. ``-o`` writes SCENE with the object moved.
"""

from __future__ import annotations

import argparse
import math
import sys
from typing import Any

from ..errors import InputError
from ..scene.document import load_scene, save_scene
from ..scene.rigid import object_index
from .common import add_json_flag, emit_json, finite_or_none, read_targets, use_jax, verb_parser


def add_parser(subparsers: Any) -> None:
    p = verb_parser(
        subparsers,
        __name__,
        "Fit a rigid motion of object NAME of SCENE (translation, axis-angle rotation in "
        "radians, uniform scale, about the object's vertex centroid) so that the render "
        "matches TARGET (PNG or .npy), starting from the identity.",
    )
    p.add_argument("scene", metavar="SCENE", help="scene JSON file")
    p.add_argument("target", metavar="TARGET", help="target image (.png or .npy)")
    p.add_argument("--object", required=True, metavar="NAME", help="the object to move")
    p.add_argument("--fit", default=None, metavar="WHAT",
                   help="comma list of translation, rotation, scale "
                        "(default translation,rotation)")  # fmt: skip
    p.add_argument("--search", default="auto", choices=("auto", "local", "global"),
                   help="local: from the identity only; global: also from spread starting "
                        "poses; auto (default): local, then global unless converged")
    p.add_argument("--noise-sigma", type=float, default=None, metavar="S",
                   help="known pixel noise std (the verdict's σ)")
    p.add_argument("-o", "--output", default=None, metavar="FITTED.json",
                   help="write the scene with the object moved")
    add_json_flag(p)
    p.set_defaults(func=run)


def _check(scene, args):
    try:
        object_index(scene, args.object)
    except ValueError as e:
        raise InputError(f"--object {args.object}: {e}") from None
    s = args.noise_sigma
    if s is not None and not (math.isfinite(s) and s > 0):
        raise InputError(f"--noise-sigma {s}: must be a positive finite number")


def run(args: argparse.Namespace) -> int:
    scene = load_scene(args.scene)
    _check(scene, args)
    use_jax(args)
    from ..fitting.object_fit import fit_object, fit_parts
    from ..io.progress import Progress

    try:
        parts = fit_parts(args.fit)
    except ValueError as e:
        raise InputError(f"--fit: {e}") from None
    (target,) = read_targets(scene, [args.target])
    with Progress(f"fit-object {args.object}") as progress:
        got = fit_object(scene, target, args.object, parts=parts, search=args.search,
                         noise_sigma=args.noise_sigma, callback=progress)  # fmt: skip
    out = _report(got)
    if got.search.verdict.verdict != "converged":
        print(f"jaxshade fit-object: warning: {got.search.verdict.describe()}", file=sys.stderr)
    if args.output:
        save_scene(got.scene, args.output)
    if args.json:
        emit_json(out)
        return 0
    print(f"{args.scene}: object {got.name} fitted to {args.target} ({args.search} search)")
    print(f"  translation: ({', '.join(f'{v:.9g}' for v in out['translation'])})")
    print(f"  rotation (rad): ({', '.join(f'{v:.9g}' for v in out['rotation'])})")
    print(f"  scale: {out['scale']:.9g}")
    print(f"  {got.search.verdict.describe()}")
    print(f"  loss {out['loss']}, {out['iterations']} iterations, "
          f"{out['topology_updates']} topology updates, {out['seconds']:.2f} s")
    return 0


def _report(got) -> dict[str, Any]:
    res, v = got.search.best, got.search.verdict
    return {
        "object": got.name,
        "translation": [float(x) for x in got.translation],
        "rotation": [float(x) for x in got.rotation],
        "scale": float(got.scale),
        "loss": finite_or_none(res.loss),
        "residual_rms": finite_or_none(v.residual_rms),
        "verdict": v.verdict,
        "iterations": int(res.iterations),
        "topology_updates": int(res.topology_updates),
        "seconds": float(got.search.seconds),
        # extra keys (not in the spec's list)
        "search": {"mode": got.search.mode, "ran_global": got.search.ran_global,
                   "starts": int(got.search.starts)},
        "noise_sigma": float(v.sigma),
    }
