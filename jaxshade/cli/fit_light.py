"""``jaxshade fit-light SCENE TARGET [--light K|all] [--fit WHAT] [--init x,y,z]
[--search auto|local|global] [--bounds x0,y0,z0,x1,y1,z1] [--noise-sigma S] [--json]``.

Recovers light K of SCENE (or every light, ``--light all``) from a TARGET image
(``docs/cli.md``): a point light's position (scene units) or a directional light's
travel direction (a unit vector, fitted as two angles by :class:`jaxshade.fitting.UnitDirection`),
and with ``--fit`` also its intensity / irradiance and the scene's ambient, jointly
(:func:`jaxshade.fitting.select_joint.select_lights`). Everything else is held fixed.

``--search`` (:mod:`jaxshade.fitting.search`): ``local`` refines from the start only;
``global`` searches the feasible set and refines the best candidates; ``auto`` (default)
runs local, then global when the verdict is not ``converged``. The verdict
(:mod:`jaxshade.fitting.verdict`): ``converged`` only when the solver's criteria hold and the
RMS residual is what the noise explains (σ from ``--noise-sigma``, else estimated from the
target with Immerkær's mask away from edges).

With ``--noise-sigma S`` and a single light's geometry fitted, the output also gives
``crb_std``: the Cramér–Rao standard deviation of each fitted component at the estimate
(for a direction, of the unit vector's components; ``crb_std_rad`` the two angles').
"""

from __future__ import annotations

import argparse
import math
import sys
from typing import Any

import numpy as np

from ..scene.document import load_scene
from ..scene.model import AreaLight, DirectionalLight, Scene
from .common import (
    InputError,
    add_json_flag,
    emit_json,
    finite_or_none,
    parse_vector,
    read_targets,
    use_jax,
    verb_parser,
)

FIT_WORDS = ("position", "direction", "intensity", "size", "rotation", "radiance", "ambient")
SEARCHES = ("auto", "local", "global")


def add_parser(subparsers: Any) -> None:
    p = verb_parser(
        subparsers,
        __name__,
        "Fit light K of SCENE (a point light's position, a directional light's direction; "
        "with --fit also its intensity and the ambient) so that the render matches TARGET "
        "(PNG, 8/16-bit gray or RGB, linear; or .npy float (H, W, 3)), starting from --init "
        "(default: the scene's value), searching globally when the local fit does not "
        "converge (--search).",
    )
    p.add_argument("scene", metavar="SCENE", help="scene JSON file")
    p.add_argument("target", metavar="TARGET", help="target image (.png or .npy)")
    p.add_argument("--light", type=_light_choice, default=0, metavar="K|all",
                   help="light index, or 'all' to fit every light jointly (default 0)")
    p.add_argument("--fit", default=None, metavar="WHAT",
                   help="comma list of position|direction (the default), intensity, ambient; "
                        "for an area light position, size, rotation, radiance, ambient")
    p.add_argument("--init", default=None, metavar="x,y,z",
                   help="start position/direction (an area light: its centre; default: the "
                        "scene's); -1,2,3 is accepted")
    p.add_argument("--search", default="auto", choices=SEARCHES,
                   help="local: from the start only; global: search the feasible set; "
                        "auto (default): local, then global unless converged")
    p.add_argument("--bounds", default=None, metavar="x0,y0,z0,x1,y1,z1",
                   help="box for point-light positions in a global search (default: the "
                        "scene box grown by its diagonal)")
    p.add_argument("--noise-sigma", type=float, default=None, metavar="S",
                   help="known pixel noise std (the verdict's σ; also the Cramér-Rao std)")
    add_json_flag(p)
    p.set_defaults(func=run)


def _light_choice(text: str) -> int | str:
    """``--light``'s value: ``"all"`` or an int (range-checked against the scene later)."""
    if text == "all":
        return text
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"invalid int value: {text!r} (expected a light index or 'all')") from None


def _lights_arg(scene: Scene, k: int | str) -> list[int] | str:
    n = len(scene.lights)
    if k == "all":
        return "all"
    if not 0 <= k < n:
        raise InputError(f"--light {k}: the scene has {n} light(s), indices 0..{n - 1}")
    return [k]


def _fit_arg(text: str | None, joint: bool) -> tuple[str, ...]:
    if text is None:
        return ("geometry",)
    words = tuple(w.strip() for w in text.split(",") if w.strip())
    bad = [w for w in words if w not in FIT_WORDS]
    if bad or not words or len(set(words)) != len(words):
        raise InputError(f"--fit {text!r}: expected distinct names from {', '.join(FIT_WORDS)}")
    if joint:  # over all lights, position and direction both mean "each light's geometry"
        words = tuple("geometry" if w in ("position", "direction") else w for w in words)
        words = tuple(dict.fromkeys(words))
    return words


def _bounds_arg(text: str | None) -> tuple[np.ndarray, np.ndarray] | None:
    if text is None:
        return None
    try:
        v = np.array([float(t) for t in text.split(",")])
    except ValueError:
        raise InputError(f"--bounds {text!r}: expected six numbers x0,y0,z0,x1,y1,z1") from None
    if v.shape != (6,) or not np.all(np.isfinite(v)) or not np.all(v[3:] > v[:3]):
        raise InputError(f"--bounds {text!r}: expected six finite numbers with x0<x1, "
                         f"y0<y1, z0<z1")
    return v[:3], v[3:]


def _check_args(scene: Scene, args: argparse.Namespace):
    ks = _lights_arg(scene, args.light)
    what = _fit_arg(args.fit, ks == "all")
    if args.init is not None and ks == "all":
        raise InputError("--init: give a single --light K to start it elsewhere")
    s = args.noise_sigma
    if s is not None and not (math.isfinite(s) and s > 0):
        raise InputError(f"--noise-sigma {s}: must be a positive finite number")
    from ..fitting.select_joint import light_fields

    try:
        fields = light_fields(scene, ks, what)
    except ValueError as e:
        raise InputError(f"--fit {args.fit}: {str(e).removeprefix('select_lights: ')}") from None
    local = sorted({n for k, n in fields if k is not None and n in ("size", "rotation")})
    if args.search == "global" and local:  # the feasible set bounds positions, not these
        raise InputError(f"--search global: an area light's {' and '.join(local)} can only be "
                         "fitted locally (--search local or auto)")  # fmt: skip
    return ks, what, fields, _bounds_arg(args.bounds)


def _start_scene(scene: Scene, ks, init: str | None) -> Scene:
    """``scene`` with light ``ks[0]`` moved to ``--init`` (unchanged when it is ``None``)."""
    if init is None:
        return scene
    k = ks[0]
    v = np.asarray(parse_vector(init, "--init"), dtype=np.float64)
    light = scene.lights[k]
    if isinstance(light, AreaLight):  # the emitter moved rigidly: its centre to v
        shift = v - np.asarray(light.vertices, dtype=np.float64).mean(axis=0)
        return scene.with_light(k, vertices=light.vertices + shift,
                                holes=tuple(h + shift for h in light.holes))  # fmt: skip
    if isinstance(scene.lights[k], DirectionalLight):
        if not np.linalg.norm(v) > 0:
            raise InputError(f"--init {init!r}: a direction must be non-zero")
        return scene.with_light(k, direction=v)
    return scene.with_light(k, position=v)


def _named(fields, value) -> dict[str, Any]:
    """The fitted value as JSON fields: one dict per light (in order), and the ambient."""
    parts = value if len(fields) > 1 else (value,)
    lights: dict[int, dict[str, Any]] = {}
    out: dict[str, Any] = {}
    for (k, name), v in zip(fields, parts, strict=True):
        v = np.asarray(v, dtype=np.float64)
        x = v.tolist() if v.ndim else float(v)
        if k is None:
            out["ambient"] = x
        else:
            lights.setdefault(k, {"light": k})[name] = x
    out["lights"] = list(lights.values())
    return out


def _area_report(light: dict[str, Any], params: Any) -> dict[str, Any]:
    """An area light's fitted values as the command line reports them (``docs/formats.md``):
    ``position`` its centre (scene units) and ``translation`` the move there, ``size`` the
    scale factor, ``rotation`` the axis-angle vector (radians), ``radiance``, and the fitted
    emitter's world ``vertices`` (and ``holes``)."""
    from ..rendering.params import area_world_vertices

    lp = params.lights[light["light"]]
    out = {"light": light["light"]}
    if "position" in light:
        t = np.asarray(light["position"], dtype=np.float64)
        out["position"] = (np.asarray(lp.centre, dtype=np.float64) + t).tolist()
        out["translation"] = t.tolist()
    if "size" in light:
        out["size"] = float(np.exp(light["size"]))
    for key in ("rotation", "radiance"):
        if key in light:
            out[key] = light[key]
    v = area_world_vertices(lp)
    starts = np.cumsum((0, *lp.ring_sizes))
    rings = [v[a:b].tolist() for a, b in zip(starts[:-1], starts[1:], strict=True)]
    out["vertices"] = rings[0]
    if len(rings) > 1:
        out["holes"] = rings[1:]
    return out


def _minimum_json(fields, m) -> dict[str, Any]:
    if m.fit is None:
        return {"error": m.error}
    named = _named(fields, m.value)
    d: dict[str, Any] = dict(named["lights"][0]) if len(named["lights"]) == 1 else {
        "lights": named["lights"]}
    if "ambient" in named:
        d["ambient"] = named["ambient"]
    d.update(loss=finite_or_none(m.loss), residual_rms=finite_or_none(m.verdict.residual_rms),
             verdict=m.verdict.verdict)
    return d


def _crb(result: Any, select: Any, sigma: float, directional: bool) -> dict[str, Any]:
    """The Cramér–Rao std of the estimate (user space; for a direction also the angles')."""
    from ..fitting import cramer_rao_bound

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


def _identifiability(scene: Scene, fields, found, select) -> dict[str, Any]:
    """The fitted parts' :class:`~jaxshade.fitting.trade_offs.TradeOffs` as JSON fields."""
    from ..fitting.trade_offs import trade_offs

    names = ["ambient" if k is None else f"light {k} {name}" for k, name in fields]
    scales = [scene.diagonal if name == "position" else 1.0 for _, name in fields]
    t = trade_offs(found.best.model, found.best.params, select, names, scales=scales)
    return {"unknowns": t.unknowns, "determined": t.determined, "undetermined": t.undetermined,
            "rank_tolerance": t.tolerance, "ratio": t.ratio, "weakest": t.weakest,
            "describe": t.describe()}  # fmt: skip


def _search(args, bounds):
    from ..fitting.search import AutoSearch, GlobalSearch, LocalSearch

    g = GlobalSearch(bounds=bounds)
    return {"local": LocalSearch(), "global": g, "auto": AutoSearch(g)}[args.search]


def _report(args, ks, fields, out_search, select) -> dict[str, Any]:
    res, v = out_search.best, out_search.verdict
    named = _named(fields, res.value)
    from ..rendering.params import AreaLightParams

    named["lights"] = [_area_report(lt, res.params)
                       if isinstance(res.params.lights[lt["light"]], AreaLightParams) else lt
                       for lt in named["lights"]]  # fmt: skip
    out: dict[str, Any] = {}
    if ks == "all":
        out["lights"] = named["lights"]
    else:
        out.update(named["lights"][0] if named["lights"] else {"light": ks[0]})
    if "ambient" in named:
        out["ambient"] = named["ambient"]
    out.update({
        "loss": finite_or_none(res.loss),
        "residual_rms": finite_or_none(v.residual_rms),
        "verdict": v.verdict,
        "iterations": int(res.iterations),
        "topology_updates": int(res.topology_updates),
        "seconds": float(out_search.seconds),
        "search": {
            "mode": out_search.mode,
            "ran_global": out_search.ran_global,
            "starts": int(out_search.starts),
            "seconds": float(out_search.seconds),
            "minima": [_minimum_json(fields, m) for m in out_search.minima],
        },
        # extra keys (not in the spec's list): converged as a bool, the noise level, compile
        "converged": v.verdict == "converged",
        "noise_sigma": float(v.sigma),
        "noise_source": v.noise.source,
        "compile_seconds": float(sum(m.fit.compile_seconds for m in out_search.minima
                                     if m.fit is not None)),
    })
    geometry_only = len(fields) == 1 and fields[0][1] in ("position", "direction")
    if args.noise_sigma is not None and geometry_only:
        out.update(_crb(res, select, args.noise_sigma, fields[0][1] == "direction"))
    return out


def run(args: argparse.Namespace) -> int:
    scene = load_scene(args.scene)
    ks, what, fields, bounds = _check_args(scene, args)
    start = _start_scene(scene, ks, args.init)
    (target,) = read_targets(scene, [args.target])

    use_jax(args)
    import jax.numpy as jnp

    from ..fitting.search import search_fit
    from ..fitting.select_joint import select_lights
    from ..io.progress import Progress
    from ..rendering import Renderer

    select = select_lights(start, ks, what)
    renderer = Renderer(start, dtype=jnp.float64)
    if args.search == "global":
        from ..fitting.feasible import selected_leaves

        try:
            selected_leaves(select, renderer.params0)
        except ValueError as e:  # an area light's size or rotation: a local search only
            raise InputError(f"--search global: {str(e).removeprefix('search: ')}") from None
    label = "all" if ks == "all" else str(ks[0])
    with Progress(f"fit-light {label}") as progress:
        found = search_fit(renderer, renderer.params0, target, select=select,
                           search=_search(args, bounds), noise_sigma=args.noise_sigma,
                           callback=progress)
    out = _report(args, ks, fields, found, select)
    if len(fields) > 1:  # several parts: say what the target determines of them
        out["identifiability"] = _identifiability(start, fields, found, select)
        if out["identifiability"]["undetermined"]:
            print(f"jaxshade fit-light: warning: {out['identifiability']['describe']}",
                  file=sys.stderr)  # fmt: skip
    if found.verdict.verdict != "converged":
        print(f"jaxshade fit-light: warning: {found.verdict.describe()}", file=sys.stderr)
    if args.json:
        emit_json(out)
        return 0
    _print_human(args, out, found)
    return 0


def _print_human(args, out: dict[str, Any], found) -> None:
    stage = f", global stage over {found.starts} candidates" if found.ran_global else ""
    print(f"{args.scene}: fitted to {args.target} ({found.mode} search{stage})")
    for light in out.get("lights", [out]):
        for key in ("position", "direction", "intensity", "irradiance", "size", "rotation",
                    "radiance"):
            if key in light:
                v = light[key]
                shown = (f"({', '.join(f'{x:.9g}' for x in v)})" if isinstance(v, list)
                         else f"{v:.9g}")
                print(f"  light {light['light']} {key}: {shown}")
    if "ambient" in out:
        print(f"  ambient: {out['ambient']:.9g}")
    if out.get("crb_std") is not None:
        print(f"  Cramér-Rao std: ({', '.join(f'{v:.3g}' for v in out['crb_std'])})")
    print(f"  {found.verdict.describe()}")
    print(f"  loss {found.best.loss:.6g}, {out['iterations']} iterations, "
          f"{out['topology_updates']} topology updates, {out['seconds']:.2f} s "
          f"({out['compile_seconds']:.2f} s compiling)")
