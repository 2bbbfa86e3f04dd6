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
import dataclasses
import math
import sys
import time
from typing import Any

from ..io import load_scene
from ..scene import DirectionalLight, Scene
from ..targets import read_target
from . import InputError, add_json_flag, emit_json, parse_vector


def add_parser(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "fit-light",
        help="recover a light's position or direction from a target image",
        description="Fit light K of SCENE (a point light's position, a directional light's "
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


class Progress:
    """A one-line progress display on stderr, only when stderr is a terminal.

    Used as a :func:`jaxshade.fit` ``callback`` (it receives :class:`StepInfo`).
    """

    def __init__(self, label: str, stream=None):
        self.label = label
        self.stream = sys.stderr if stream is None else stream
        self.enabled = bool(getattr(self.stream, "isatty", lambda: False)())
        self.t0 = time.perf_counter()

    def __call__(self, info) -> None:
        if not self.enabled:
            return
        frac = min(info.step / max(info.max_steps, 1), 1.0)
        bar = "#" * int(20 * frac)
        what = "refresh" if info.event == "refresh" else f"step {info.step}"
        self.stream.write(
            f"\r{self.label} [{bar:<20}] outer {info.outer} {what} loss {info.loss:.4g} "
            f"({time.perf_counter() - self.t0:.1f} s)\x1b[K"
        )
        self.stream.flush()

    def close(self) -> None:
        if self.enabled:
            self.stream.write("\r\x1b[K")
            self.stream.flush()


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
    import numpy as np

    v = np.asarray(parse_vector(init, "--init"), dtype=np.float64)
    light = scene.lights[k]
    if isinstance(light, DirectionalLight):
        if not np.linalg.norm(v) > 0:
            raise InputError(f"--init {init!r}: a direction must be non-zero")
        light = dataclasses.replace(light, direction=v)
    else:
        light = dataclasses.replace(light, position=v)
    lights = tuple(light if i == k else lt for i, lt in enumerate(scene.lights))
    return dataclasses.replace(scene, lights=lights)


def run(args: argparse.Namespace) -> int:
    scene = load_scene(args.scene)
    _check_args(scene, args)
    k = args.light
    start = _start_scene(scene, k, args.init)
    cam = scene.camera
    target = read_target(args.target, (cam.width, cam.height))

    import jax

    jax.config.update("jax_enable_x64", True)
    import jax.numpy as jnp
    import numpy as np

    from .._fit import cramer_rao, fit, select_light_direction, select_light_position
    from .._render import Renderer

    directional = isinstance(scene.lights[k], DirectionalLight)
    select = select_light_direction(k) if directional else select_light_position(k)
    renderer = Renderer(start, dtype=jnp.float64)
    progress = Progress(f"fit-light {k}")
    try:
        result = fit(
            renderer, renderer.params0, target, select=select, throw=False, callback=progress
        )
    finally:
        progress.close()
    value = np.asarray(result.value, dtype=np.float64)
    key = "direction" if directional else "position"
    out: dict[str, Any] = {
        "light": k,
        key: value.tolist(),
        "loss": float(result.loss) if math.isfinite(result.loss) else None,
        "iterations": int(result.iterations),
        "topology_updates": int(result.topology_updates),
        "seconds": float(result.seconds),
        # extra keys (not in the spec's list): whether the fit converged, compile share
        "converged": bool(result.succeeded),
        "compile_seconds": float(result.compile_seconds),
    }
    if args.noise_sigma is not None:
        out["noise_sigma"] = float(args.noise_sigma)
        try:
            if directional:
                # one dense Jacobian of the render (angles), mapped to the unit vector by the
                # chart's own derivative G: cov_user = G cov_z Gᵀ, as cramer_rao's "user" does
                from .._fit import UnitDirection

                cov_z = np.asarray(
                    cramer_rao(
                        result.model, result.params, select, args.noise_sigma, space="internal"
                    )
                )
                anchor = jnp.asarray(value)
                chart = UnitDirection()
                g = np.asarray(
                    jax.jacfwd(lambda z: chart.to_user(z, anchor))(
                        chart.to_internal(anchor, anchor)
                    )
                )
                out["crb_std_rad"] = np.sqrt(np.maximum(np.diag(cov_z), 0.0)).tolist()
                cov = g @ cov_z @ g.T
            else:
                cov = np.asarray(cramer_rao(result.model, result.params, select, args.noise_sigma))
            out["crb_std"] = np.sqrt(np.maximum(np.diag(cov), 0.0)).tolist()
        except ValueError as e:  # singular information: the light is not identifiable here
            out["crb_std"] = None
            print(f"jaxshade fit-light: warning: no Cramér-Rao bound: {e}", file=sys.stderr)
    if not result.succeeded:
        from optimistix import RESULTS

        why = "topology did not settle" if not result.topology_stable else RESULTS[result.result]
        print(f"jaxshade fit-light: warning: the fit did not converge ({why})", file=sys.stderr)
    if args.json:
        emit_json(out)
        return 0
    kind = "direction" if directional else "position"
    print(f"{args.scene}: light {k} ({'directional' if directional else 'point'}) fitted to "
          f"{args.target}")
    print(f"  {kind}: ({', '.join(f'{v:.9g}' for v in value)})")
    if out.get("crb_std") is not None:
        print(f"  Cramér-Rao std: ({', '.join(f'{v:.3g}' for v in out['crb_std'])})")
    print(f"  loss {result.loss:.6g}, {out['iterations']} iterations, "
          f"{out['topology_updates']} topology updates, {out['seconds']:.2f} s "
          f"({out['compile_seconds']:.2f} s compiling)")
    return 0
