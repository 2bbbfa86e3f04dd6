"""``jaxshade fit-bump SCENE TARGET [TARGET ...] --material NAME [-o TABLE.npy] [--json]``.

Fits the bump table F of material NAME so that renders of SCENE match the targets
(``shared/spec/cli.md``): one TARGET is the scene lit by all its lights; as many TARGETs as
the scene has lights means TARGET k is the scene lit by light k alone (plus ambient), as in
photometric stereo. The fit starts from a flat table (zeros) of the material's table shape;
everything but the table is held fixed.

What the images determine (Blinn §3, bilinear lookup): shading sees F only through its
central differences one table cell apart, ``F[r, c+1] − F[r, c−1]`` and
``F[r+1, c] − F[r−1, c]`` (bilinearly interpolated), so adding any table whose central
differences vanish changes no image. For an h × w periodic table that null space is the
constant plus, when w (h) is even, the alternating patterns ``(−1)^c``, ``(−1)^r`` and
``(−1)^(r+c)``: up to four directions. The fit pins them: a residual per null mode keeps the
table's component along it at its initial value (zero), and the reported table has those
components removed exactly (so it has mean zero). ``--smoothness W`` adds the residuals
``sqrt(W) · (F[r, c+1] − F[r, c])`` and ``sqrt(W) · (F[r+1, c] − F[r, c])`` (periodic) for
noisy targets.

Solver: :func:`jaxshade._fit.default_solver` for the table's size: dense Levenberg–Marquardt
up to 64 unknowns, matrix-free (CG on the normal equations, JVPs and VJPs only) above, as
for a 64 × 64 table's 4,096 unknowns. Computation is in float64.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from typing import Any

from ..io import load_scene
from ..params import bump_material_names
from ..scene import Scene
from ..targets import read_target
from . import InputError, add_json_flag, emit_json
from .fit_light import Progress


def add_parser(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "fit-bump",
        help="fit a material's bump table to target images",
        description="Fit the bump table of material NAME so that renders of SCENE match the "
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
    names = bump_material_names(scene)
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


def null_modes(shape: tuple[int, int]):
    """Orthonormal tables spanning what the bilinear bump lookup cannot see, shape (k, h, w).

    The constant, and for an even width (height) the alternating pattern along columns
    (rows), and their product when both are even.
    """
    import numpy as np

    h, w = shape
    r, c = np.mgrid[0:h, 0:w]
    modes = [np.ones((h, w))]
    if w % 2 == 0:
        modes.append((-1.0) ** c)
    if h % 2 == 0:
        modes.append((-1.0) ** r)
    if w % 2 == 0 and h % 2 == 0:
        modes.append((-1.0) ** (r + c))
    m = np.stack(modes)
    return m / np.sqrt(h * w)


def remove_null(table, modes):
    """``table`` minus its components along the orthonormal ``modes`` (numpy or JAX)."""
    import jax.numpy as jnp

    coef = jnp.einsum("khw,hw->k", modes, table)
    return table - jnp.einsum("k,khw->hw", coef, modes)


class StackedModel:
    """A :class:`jaxshade._fit.RenderModel` whose "image" stacks several renders (and extra
    residual rows) along the row axis, so that one :func:`jaxshade.fit` matches them all.

    ``parts[i] = (renderer, lights)``: renderer i renders ``params`` restricted to the light
    indices ``lights`` (``None``: all lights). ``extra(params)``: a flat vector of additional
    residuals (target zero), packed into rows of the images' width; ``None`` for none.
    """

    def __init__(self, parts, extra=None):
        self.parts = tuple(parts)
        self.extra = extra

    @staticmethod
    def _restrict(params, lights):
        if lights is None:
            return params
        return dataclasses.replace(params, lights=tuple(params.lights[i] for i in lights))

    def image(self, params):
        import jax.numpy as jnp

        imgs = [r.image(self._restrict(params, lt)) for r, lt in self.parts]
        if self.extra is not None:
            cols = imgs[0].shape[1]
            e = self.extra(params)
            width = cols * 3
            pad = (-e.shape[0]) % width
            e = jnp.concatenate([e, jnp.zeros(pad, e.dtype)])
            imgs.append(e.reshape(-1, cols, 3))
        return jnp.concatenate(imgs, axis=0)

    def extra_rows(self, cols: int) -> int:
        """Rows the extra residuals take at image width ``cols``."""
        if self.extra is None:
            return 0
        import jax

        n = jax.eval_shape(self.extra, self.parts[0][0].params0).shape[0]
        return -(-n // (cols * 3))

    def refresh(self, params):
        new = [(r.refresh(self._restrict(params, lt)), lt) for r, lt in self.parts]
        if all(n is r for (n, _), (r, _) in zip(new, self.parts, strict=True)):
            return self
        return StackedModel(new, self.extra)

    @property
    def signature(self):
        return tuple(r.signature for r, _ in self.parts)

    def check(self, params) -> None:
        for r, lt in self.parts:
            r.check(self._restrict(params, lt))


def build_problem(scene: Scene, table_index: int, targets, smoothness: float, dtype=None):
    """The model, start params and stacked target of a bump fit (see the module docstring).

    Args:
        scene: the scene (its table for the material sets only the table's shape).
        table_index: index of the table in ``params.bump_tables``.
        targets: a list of (H, W, 3) images: one (all lights) or one per light.
        smoothness: W ≥ 0, the weight of the finite-difference residuals.

    Returns:
        ``(model, params0, target, modes)``: a :class:`StackedModel`, the scene's params with
        a zero table, the stacked target (zeros in the extra rows), the null modes (k, h, w).
    """
    import jax.numpy as jnp
    import numpy as np

    from .._render import Renderer
    from ..params import params_from_scene

    dtype = dtype or jnp.float64
    params0 = params_from_scene(scene, dtype)
    shape = tuple(params0.bump_tables[table_index].shape)
    tables = list(params0.bump_tables)
    tables[table_index] = jnp.zeros(shape, dtype)
    params0 = dataclasses.replace(params0, bump_tables=tuple(tables))
    if len(targets) == 1:
        parts = [(Renderer(scene, params=params0, dtype=dtype), None)]
    else:
        parts = []
        for k in range(len(scene.lights)):
            one = dataclasses.replace(scene, lights=(scene.lights[k],))
            p1 = dataclasses.replace(params0, lights=(params0.lights[k],))
            parts.append((Renderer(one, params=p1, dtype=dtype), (k,)))
    modes = jnp.asarray(null_modes(shape), dtype)
    sqrt_w = math.sqrt(smoothness)

    def extra(params):
        t = params.bump_tables[table_index]
        # pin the invisible components at their start value (zero); see the module docstring
        res = [jnp.einsum("khw,hw->k", modes, t)]
        if smoothness > 0:
            res.append(sqrt_w * (jnp.roll(t, -1, axis=1) - t).ravel())
            res.append(sqrt_w * (jnp.roll(t, -1, axis=0) - t).ravel())
        return jnp.concatenate(res)

    model = StackedModel(parts, extra)
    cols = targets[0].shape[1]
    pad = np.zeros((model.extra_rows(cols), cols, 3))
    target = np.concatenate([*(np.asarray(t, np.float64) for t in targets), pad], axis=0)
    return model, params0, target, modes


def run(args: argparse.Namespace) -> int:
    scene = load_scene(args.scene)
    m = _check_args(scene, args)
    cam = scene.camera
    targets = [read_target(t, (cam.width, cam.height)) for t in args.targets]

    import jax

    jax.config.update("jax_enable_x64", True)
    import jax.numpy as jnp
    import numpy as np

    from .._fit import default_solver, fit, select_bump_table
    from ..atomic import atomic_output

    model, params0, target, modes = build_problem(scene, m, targets, args.smoothness)
    shape = tuple(int(s) for s in params0.bump_tables[m].shape)
    solver = default_solver(shape[0] * shape[1], int(target.size))
    progress = Progress(f"fit-bump {args.material}")
    try:
        result = fit(
            model,
            params0,
            target,
            select=select_bump_table(m),
            solver=solver,
            max_steps=args.max_steps,
            throw=False,
            callback=progress,
        )
    finally:
        progress.close()
    table = np.asarray(remove_null(jnp.asarray(result.value), modes), dtype=np.float64)
    if args.output is not None:
        with atomic_output(args.output) as tmp:
            with open(tmp, "wb") as f:
                np.save(f, table)
    if not result.succeeded:
        from optimistix import RESULTS

        why = "topology did not settle" if not result.topology_stable else RESULTS[result.result]
        print(f"jaxshade fit-bump: warning: the fit did not converge ({why})", file=sys.stderr)
    out = {
        "material": args.material,
        "table_shape": list(shape),
        "loss": float(result.loss) if math.isfinite(result.loss) else None,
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
