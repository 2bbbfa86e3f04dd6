"""``jaxshade import-idf MODEL [-o SCENE.json]``: an EnergyPlus model as a scene."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from .common import InputError, add_json_flag, report, verb_parser


def add_parser(subparsers: Any) -> None:
    p = verb_parser(
        subparsers,
        __name__,
        "Read an EnergyPlus model (.idf through EnergyPlus's own converter, or .epJSON) and "
        "write its surfaces as a jaxshade scene: one object per surface, named as the "
        "surface; world coordinates in metres, +x east, +y true north, +z up; windows and "
        "doors cut out of their base surfaces. See docs/energyplus.md.",
    )
    p.add_argument("model", metavar="MODEL", help="EnergyPlus model, .idf or .epJSON")
    p.add_argument("-o", "--output", metavar="SCENE.json",
                   help="scene file (written atomically); default: stdout")
    add_json_flag(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..io.atomic import atomic_output
    from ..scene.document import dumps, scene_to_dict
    from ..sun.energyplus import energyplus_surfaces, surfaces_scene

    if args.output is not None and not str(args.output).strip():
        raise InputError("-o SCENE.json must be a file name, got ''")
    if args.json and args.output is None:
        raise InputError("--json prints a summary on stdout; give -o SCENE.json for the scene")
    surfaces = energyplus_surfaces(args.model)
    try:
        scene = surfaces_scene(surfaces, Path(args.model).stem)
    except InputError as e:
        raise InputError(f"{args.model}: {e}") from None
    text = dumps(scene_to_dict(scene))
    if args.output is None:
        sys.stdout.write(text)
        sys.stdout.flush()
    else:
        with atomic_output(args.output) as tmp:
            tmp.write_text(text)
    kinds = [s.kind for s in surfaces]
    doc = {"output": args.output, "surfaces": len(surfaces), "base": kinds.count("base"),
           "openings": kinds.count("opening"), "shading": kinds.count("shading"),
           "objects": len(scene.objects)}
    return report(args, doc, f"{doc['objects']} objects from {doc['surfaces']} EnergyPlus "
                  f"surfaces ({doc['base']} base, {doc['openings']} windows and doors, "
                  f"{doc['shading']} shading)")  # fmt: skip
