"""``jaxshade shadows SCENE -o OUT.json``: write the shadowed scene (scene-format.md)."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from ..scene.document import load_scene, save_scene
from ..topology import compute_shadows, shadowed_scene
from ..topology.workers import auto_workers
from .common import InputError, verb_parser


def add_parser(subparsers: Any) -> None:
    p = verb_parser(
        subparsers,
        __name__,
        "Compute the lit detail polygons of every polygon for every light (exact "
        "object-space shadows) and write SCENE with them added as OUT (jaxshade.scene/1, "
        "section 'Shadowed scene'). OUT is written atomically.",
    )
    p.add_argument("scene", metavar="SCENE", help="scene JSON file")
    p.add_argument("-o", "--output", metavar="OUT.json", required=True,
                   help="where to write the shadowed scene")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if not str(args.output).strip():
        raise InputError("shadows: -o OUT.json must be a file name, got ''")
    scene = load_scene(args.scene)
    workers = auto_workers(len(scene.flat_polygons()))
    out = shadowed_scene(scene, compute_shadows(scene, workers=workers))
    save_scene(out, args.output)  # io.save_scene writes atomically
    n = sum(len(r.polygons) for o in out.objects for p in o.polygons for r in p.lit or ())
    print(f"{args.output}: {n} lit polygons for {len(scene.lights)} light(s)", file=sys.stderr)
    return 0
