"""``jaxshade fit-light SCENE TARGET [--light K] [--init x,y,z] [--noise-sigma S] [--json]``.

Recovers light K of SCENE from a TARGET image (``shared/spec/cli.md``): a point light's
position (scene units) or a directional light's travel direction (a unit vector, fitted as two
angles by :class:`jaxshade._fit.UnitDirection`). Everything else in the scene is held fixed.
The fit (:func:`jaxshade.fit`) re-runs the exact clipper whenever the estimate crosses a
topology change; ``topology_updates`` counts those restarts. Computation is in float64.

With ``--noise-sigma S`` (the known standard deviation of the target's pixel noise, per
channel value) the output also gives ``crb_std``: the Cramér–Rao standard deviation of each
fitted component at the estimate, ``sqrt(diag(S² (JᵀJ)⁻¹))`` mapped to user space (for a
direction, of the unit vector's components; ``crb_std_rad`` then gives the two angles').
"""

from __future__ import annotations

import argparse
import math
import sys
from typing import Any

import numpy as np

from ..io import load_scene
from ..scene import DirectionalLight, Scene
from . import (
    InputError,
    add_json_flag,
    emit_json,
    finite_or_none,
    parse_vector,
    read_targets,
    run_fit,
    use_jax,
    verb_parser,
)


def add_parser(subparsers: Any) -> None:
    p = verb_parser(
        subparsers,
        __name__,
        "Fit light K of SCENE (a point light's position, a directional light's "
        "direction) so that the render matches TARGET (PNG, 8/16-bit gray or RGB, linear; or "
        ".npy float (H, W, 3)), starting from --init (default: the scene's value).",
    )
    p.add_argument("scene", metavar="SCENE", help="scene JSON file")
    p.add_argument("target", metavar="TARGET", help="target image (.png or .npy)")
    p.add_argument("--light", type=int, default=0, metavar="K", help="light index (default 0)")
    p.add_argument(
        "--init", default=None, metavar="x,y,z", help="start value (default: the scene's)"
    )
    p.add_argument(
        "--noise-sigma",
        type=float,
        default=None,
        metavar="S",
        help="known pixel noise std: also report the Cramér-Rao std of the estimate",
    )
    add_json_flag(p)
    p.set_defaults(func=run)


def _check_args(scene: Scene, args: argparse.Namespace) -> None:
    n = len(scene.lights)
    k = args.light
    if not 0 <= k < n:
        raise InputError(f"--light {k}: {args.scene} has {n} light(s), indices 0..{n - 1}")
    s = args.noise_sigma
    if s is not None and not (math.isfinite(s) and s > 0):
        raise InputError(f"--noise-sigma {s}: must be a positive finite number")


def _start_scene(scene: Scene, k: int, init: str | None) -> Scene:
    """``scene`` with light ``k`` moved to ``--init`` (unchanged when it is ``None``)."""
    if init is None:
        return scene
    v = np.asarray(parse_vector(init, "--init"), dtype=np.float64)
    if isinstance(scene.lights[k], DirectionalLight):
        if not np.linalg.norm(v) > 0:
            raise InputError(f"--init {init!r}: a direction must be non-zero")
        return scene.with_light(k, direction=v)
    return scene.with_light(k, position=v)


def _crb(result: Any, select: Any, sigma: float, directional: bool) -> dict[str, Any]:
    """The Cramér–Rao std of the estimate (user space; for a direction also the angles')."""
    from .._fit import cramer_rao_bound

    try:
        bound = cramer_rao_bound(result.model, result.params, select, sigma)
    except ValueError as e:  # singular information: the light is not identifiable here
        print(f"jaxshade fit-light: warning: no Cramér-Rao bound: {e}", file=sys.stderr)
        return {"crb_std": None}
    out: dict[str, Any] = {}
    if directional:
        out["crb_std_rad"] = _std(bound.internal)
    out["crb_std"] = _std(bound.user)
    return out


def _std(cov: Any) -> list[float]:
    return np.sqrt(np.maximum(np.diag(np.asarray(cov)), 0.0)).tolist()


def run(args: argparse.Namespace) -> int:
    scene = load_scene(args.scene)
    _check_args(scene, args)
    k = args.light
    start = _start_scene(scene, k, args.init)
    (target,) = read_targets(scene, [args.target])

    use_jax()
    import jax.numpy as jnp

    from .._fit import select_light_direction, select_light_position
    from .._render import Renderer

    directional = isinstance(scene.lights[k], DirectionalLight)
    select = select_light_direction(k) if directional else select_light_position(k)
    renderer = Renderer(start, dtype=jnp.float64)
    result = run_fit("fit-light", str(k), renderer, renderer.params0, target, select=select)
    value = np.asarray(result.value, dtype=np.float64)
    kind = "direction" if directional else "position"
    out: dict[str, Any] = {
        "light": k,
        kind: value.tolist(),
        "loss": finite_or_none(result.loss),
        "iterations": int(result.iterations),
        "topology_updates": int(result.topology_updates),
        "seconds": float(result.seconds),
        # extra keys (not in the spec's list): whether the fit converged, compile share
        "converged": bool(result.succeeded),
        "compile_seconds": float(result.compile_seconds),
    }
    if args.noise_sigma is not None:
        out["noise_sigma"] = float(args.noise_sigma)
        out.update(_crb(result, select, args.noise_sigma, directional))
    if args.json:
        emit_json(out)
        return 0
    print(f"{args.scene}: light {k} ({'directional' if directional else 'point'}) fitted to "
          f"{args.target}")
    print(f"  {kind}: ({', '.join(f'{v:.9g}' for v in value)})")
    if out.get("crb_std") is not None:
        print(f"  Cramér-Rao std: ({', '.join(f'{v:.3g}' for v in out['crb_std'])})")
    print(f"  loss {result.loss:.6g}, {out['iterations']} iterations, "
          f"{out['topology_updates']} topology updates, {out['seconds']:.2f} s "
          f"({out['compile_seconds']:.2f} s compiling)")
    return 0
