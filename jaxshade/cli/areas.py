"""``jaxshade areas SCENE [--json] [--gradient]``: every polygon's area and lit area per
light, and with ``--gradient`` the lit areas' derivatives with respect to each light (JAX,
imported only then)."""

from __future__ import annotations

import argparse
from typing import Any

from ..scene.document import load_scene
from ..topology import compute_shadows
from ..topology.measure import areas_document
from ..topology.workers import auto_workers
from .common import InputError, add_json_flag, emit_json, use_jax, verb_parser


def add_parser(subparsers: Any) -> None:
    p = verb_parser(
        subparsers,
        __name__,
        "For every polygon: its area and, per light, its lit area (shadow area = "
        "area - lit area), in scene units^2, from the exact shadow topology.",
    )
    p.add_argument("scene", metavar="SCENE", help="scene JSON file")
    p.add_argument(
        "--gradient", action="store_true",
        help="also d_lit: each lit area's derivative with respect to its light's position "
        "(point) or direction vector as written in the scene (directional); uses JAX",
    )  # fmt: skip
    add_json_flag(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    scene = load_scene(args.scene)
    area = [k for k, lt in enumerate(scene.lights) if lt.type == "area"]
    if args.gradient and area:  # refused before any work
        raise InputError(f"--gradient: light {area[0]} is an area light: lit-area "
                         "derivatives are for point and directional lights")
    shadows = compute_shadows(scene, workers=auto_workers(len(scene.flat_polygons())))
    d_lit = None
    if args.gradient:
        use_jax(args)
        from ..rendering.lit_area import lit_area_gradients

        d_lit = lit_area_gradients(scene, shadows)[1]
    doc = areas_document(scene, shadows, d_lit)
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
        for j, d in enumerate(r.get("d_lit", ())):
            print(f"      d lit[{j}] / d light {j}: " + ", ".join(f"{v:.6g}" for v in d))
    if area:
        print(f"  (area light{'s' if len(area) > 1 else ''} {', '.join(map(str, area))}: lit is "
              "the part that sees the whole emitter)")
    return 0
