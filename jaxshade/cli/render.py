"""``jaxshade render SCENE [-o OUT] [--path jax|reference] [--coverage exact|ssK] [--svg OUT.svg]
[--light-position K=x,y,z]``: the camera view of ``docs/image-model.md``."""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

import numpy as np

from ..io.atomic import atomic_output
from ..io.images import write_image
from ..reference import render_reference
from ..scene.document import load_scene
from ..scene.model import PointLight, Scene
from ..topology import Topology, compute_topology
from ..topology.workers import auto_workers
from .common import InputError, add_json_flag, emit_json, parse_vector, use_jax, verb_parser


def add_parser(subparsers: Any) -> None:
    p = verb_parser(
        subparsers,
        __name__,
        "Render the scene's camera view as defined in image-model.md: exact "
        "box-filtered coverage of the shadowed fragments times the shading at pixel centres. "
        "OUT ending in .npy holds the float image (rows, cols, 3), unclipped; otherwise a "
        "16-bit linear PNG clipped to [0, 1].",
    )
    p.add_argument("scene", metavar="SCENE", help="scene JSON file")
    p.add_argument("-o", "--out", metavar="OUT", help="output image (.png or .npy); "
                   "default: SCENE's name with .png, in the current folder")
    p.add_argument("--path", choices=("jax", "reference"), default="jax",
                   help="jax: the differentiable renderer (default); reference: the independent "
                   "numpy + shapely renderer")
    p.add_argument("--coverage", default="exact", metavar="exact|ssK",
                   help="pixel coverage: exact (default) or ssK, K x K point samples per pixel "
                   "(jax path only)")
    p.add_argument("--svg", metavar="OUT.svg", help="also write the hidden-line vector drawing")
    p.add_argument("--light-position", action="append", default=[], metavar="K=x,y,z",
                   help="move point light K to (x, y, z) before rendering (repeatable)")
    add_json_flag(p)
    p.set_defaults(func=run)


def apply_light_positions(scene: Scene, overrides: list[str]) -> Scene:
    """The scene with ``K=x,y,z`` overrides applied to its point lights."""
    for item in overrides:
        key, sep, vec = item.partition("=")
        if not sep:
            raise InputError(f"--light-position: expected K=x,y,z, got {item!r}")
        try:
            k = int(key)
        except ValueError:
            raise InputError(f"--light-position: light index must be an integer, got {key!r}")
        n = len(scene.lights)
        if not 0 <= k < n:
            raise InputError(f"--light-position: light {k} does not exist (the scene has {n})")
        if not isinstance(scene.lights[k], PointLight):
            kind = {"area": "an area light (its position is its vertices)",
                    "directional": "a directional light"}.get(scene.lights[k].type, "not")
            raise InputError(f"--light-position: light {k} is {kind}, not a point light")
        scene = scene.with_light(k, position=parse_vector(vec, "--light-position"))
    return scene


def _jax_image(scene: Scene, topo: Topology, coverage: str, args: Any = None) -> np.ndarray:
    use_jax(args)  # after the topology: its process pool forks, which JAX's threads forbid
    from ..rendering import Renderer
    from ..rendering.raster import parse_coverage

    try:
        cov = parse_coverage(coverage)
    except ValueError as e:
        raise InputError(f"--coverage: {e}") from None
    r = Renderer(scene, topo, coverage=cov)
    return np.asarray(r(r.params0), dtype=np.float64)


def render_image(scene: Scene, path: str, coverage: str,
                 args: argparse.Namespace | None = None) -> tuple[np.ndarray, Topology, float]:
    """(image (H, W, 3) float64, topology, seconds) on the chosen path; ``args``, the verb's
    own, let the JAX path read its stored program ahead (:func:`use_jax`)."""
    t0 = time.perf_counter()
    topo = compute_topology(scene, workers=auto_workers(len(scene.flat_polygons())))
    if path == "reference":
        if coverage != "exact":
            raise InputError("--coverage: the reference path computes exact coverage only")
        img = render_reference(scene, topo)
    else:
        img = _jax_image(scene, topo, coverage, args)
    return img, topo, time.perf_counter() - t0


def run(args: argparse.Namespace) -> int:
    scene = apply_light_positions(load_scene(args.scene), args.light_position)
    out = Path(args.out) if args.out else Path(Path(args.scene).stem + ".png")
    img, topo, seconds = render_image(scene, args.path, args.coverage, args)
    doc = {"image": str(out), "path": args.path, "coverage": args.coverage,
           "shape": list(img.shape), "seconds": round(seconds, 4)}
    if args.svg:
        # both outputs or neither: the drawing is made and both temporaries are written
        # before either is renamed into place, so a failing --svg leaves no image behind
        from ..reference.svg import (
            hidden_line_svg,  # here: 0.05 s of imports a render without --svg skips
        )

        text = hidden_line_svg(scene, topo)
        with atomic_output(out) as tmp_img, atomic_output(args.svg) as tmp_svg:
            Path(tmp_svg).write_text(text, encoding="utf-8")
            write_image(tmp_img, img)
        doc["svg"] = str(args.svg)
    else:
        write_image(out, img)
    if args.json:
        emit_json(doc)
    else:
        extra = f" and {args.svg}" if args.svg else ""
        print(f"wrote {out}{extra} ({img.shape[1]}x{img.shape[0]}, {args.path} path, "
              f"{args.coverage} coverage, {seconds:.2f} s)")
    return 0
