"""``jaxshade areas SCENE [--json] [--gradient [--object NAME]]``: every polygon's area and lit
area per light, and with ``--gradient`` the lit areas' derivatives with respect to each light
and, with ``--object``, that object's translation and rotation (JAX, imported only then); at
a topology event, both one-sided values of each derivative it touches."""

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
    p.add_argument(
        "--object", metavar="NAME", dest="object",
        help="with --gradient: also d_object, each lit area's derivative with respect to this "
        "object's translation x, y, z and rotation vector x, y, z (radians)",
    )  # fmt: skip
    add_json_flag(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    scene = load_scene(args.scene)
    area = [k for k, lt in enumerate(scene.lights) if lt.type == "area"]
    if args.gradient and area:  # refused before any work
        raise InputError(f"--gradient: light {area[0]} is an area light: lit-area "
                         "derivatives are for point and directional lights")
    if args.object is not None:
        names = [o.name for o in scene.objects]
        if not args.gradient:
            raise InputError("--object needs --gradient")
        if args.object not in names:
            raise InputError(f"--object {args.object!r}: {args.scene} has no such object "
                             f"(objects: {', '.join(names)})")  # fmt: skip
    shadows = compute_shadows(scene, workers=auto_workers(len(scene.flat_polygons())))
    if args.gradient:
        use_jax(args)
        from ..rendering.lit_area import lit_area_derivatives

        res = lit_area_derivatives(scene, obj=args.object, topology=shadows)
        doc = areas_document(scene, shadows, res.d_lit, d_object=res.d_object, obj=res.object,
                             events=res.events, one_sided=res.one_sided)  # fmt: skip
    else:
        doc = areas_document(scene, shadows)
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
        for j, d in enumerate(r.get("d_object", ())):
            print(f"      d lit[{j}] / d {doc['object']} (t, r): "
                  + ", ".join(f"{v:.6g}" for v in d))  # fmt: skip
        for e in r.get("one_sided", ()):
            wrt = f"light {e['light']}" if e["wrt"] == "light" else doc["object"]
            print(f"      one-sided d lit[{e['light']}] / d {wrt} {e['axis']}: left "
                  f"{e['left']:.6g}, right {e['right']:.6g}" + (" (the area jumps)"
                  if e["jump"] else ""))  # fmt: skip
    for i, ev in enumerate(doc.get("events", ())):
        print(f"  event {i}: {ev['description']}")
    if area:
        print(f"  (area light{'s' if len(area) > 1 else ''} {', '.join(map(str, area))}: lit is "
              "the part that sees the whole emitter)")
    return 0
