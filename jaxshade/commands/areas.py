"""``jaxshade areas SCENE [--json]``: every polygon's area and lit area per light."""

from __future__ import annotations

import argparse
from typing import Any

from ..io import load_scene
from ..topology import compute_shadows
from ..topology.measure import areas_document
from ..topology.workers import auto_workers
from . import add_json_flag, emit_json, verb_parser


def add_parser(subparsers: Any) -> None:
    p = verb_parser(
        subparsers,
        __name__,
        "For every polygon: its area and, per light, its lit area (shadow area = "
        "area - lit area), in scene units^2, from the exact shadow topology.",
    )
    p.add_argument("scene", metavar="SCENE", help="scene JSON file")
    add_json_flag(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    scene = load_scene(args.scene)
    workers = auto_workers(len(scene.flat_polygons()))
    doc = areas_document(scene, compute_shadows(scene, workers=workers))
    if args.json:
        emit_json(doc)
        return 0
    k = len(scene.lights)
    print(f"{args.scene}: {len(doc['polygons'])} polygons, {k} light(s)")
    head = "  object               index        area" + "".join(
        f"   lit[{j}]" + " " * 4 for j in range(k))
    print(head)
    for r in doc["polygons"]:
        lit = "".join(f" {x:12.6g}" for x in r["lit"])
        print(f"  {r['object'][:20]:20s} {r['index']:5d} {r['area']:12.6g}{lit}")
    return 0
