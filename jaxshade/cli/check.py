"""``jaxshade check SCENE [--json]``: validate a scene and print a summary."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from ..scene.document import load_scene
from ..scene.model import Scene
from ..scene.validate import scene_warnings
from .common import add_json_flag, emit_json, verb_parser


def add_parser(subparsers: Any) -> None:
    p = verb_parser(
        subparsers,
        __name__,
        "Validate SCENE against the jaxshade.scene/1 format and print a summary "
        "(objects, polygons, vertices, lights, materials, bounding box). Exit status 2 with "
        "the validation message if it is invalid.",
    )
    p.add_argument("scene", metavar="SCENE", help="scene JSON file")
    add_json_flag(p)
    p.set_defaults(func=run)


def summary(scene: Scene) -> dict[str, Any]:
    """Counts and bounds of a scene, as plain JSON values."""
    polys = [p for o in scene.objects for p in o.polygons]
    lo, hi = scene.bounding_box()
    lights = [lt.type for lt in scene.lights]
    return {
        "name": scene.name,
        "objects": len(scene.objects),
        "polygons": len(polys),
        "vertices": sum(len(r) for p in polys for r in p.rings),
        "holes": sum(len(p.holes) for p in polys),
        "lights": len(lights),
        "point_lights": lights.count("point"),
        "directional_lights": lights.count("directional"),
        "area_lights": lights.count("area"),
        "materials": len(scene.materials),
        "bump_materials": sum(m.bump is not None for m in scene.materials.values()),
        "shadowed": any(p.lit is not None for p in polys),
        "bounding_box": {"min": lo.tolist(), "max": hi.tolist()},
        "image": [int(scene.camera.width), int(scene.camera.height)],
    }


def run(args: argparse.Namespace) -> int:
    scene = load_scene(args.scene)
    s = summary(scene)
    for line in scene_warnings(scene):
        print(f"jaxshade check: warning: {args.scene}: {line}", file=sys.stderr)
    if args.json:
        emit_json({"file": args.scene, "valid": True, **s})
        return 0
    lo, hi = s["bounding_box"]["min"], s["bounding_box"]["max"]

    def fmt(v: list[float]) -> str:
        return "(" + ", ".join(f"{x:.6g}" for x in v) + ")"

    print(f"{args.scene}: valid jaxshade.scene/1 scene {s['name']!r}")
    print(f"  objects:   {s['objects']}")
    print(f"  polygons:  {s['polygons']} ({s['holes']} holes)")
    print(f"  vertices:  {s['vertices']}")
    area = f", {s['area_lights']} area" if s["area_lights"] else ""
    print(
        f"  lights:    {s['lights']} ({s['point_lights']} point, "
        f"{s['directional_lights']} directional{area})"
    )
    print(f"  materials: {s['materials']} ({s['bump_materials']} with bump tables)")
    print(f"  bounding box: {fmt(lo)} .. {fmt(hi)}")
    print(
        f"  image:     {s['image'][0]} x {s['image'][1]}"
        + ("  [shadowed]" if s["shadowed"] else "")
    )
    return 0
