"""``jaxshade sun-study SCENE --lat --lon --start --end --step``: sunlit fractions over time."""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path
from typing import Any

from .common import InputError, add_json_flag, report, verb_parser


def add_parser(subparsers: Any) -> None:
    p = verb_parser(
        subparsers,
        __name__,
        "Sunlit fraction (lit area / area) of every polygon for each time step in "
        "[start, end) with the sun above the horizon; sun positions from pvlib; axes +x east, "
        "+y north, +z up. Runs on a local Dask cluster or on --scheduler. See "
        "docs/sun-study.md.",
    )
    p.add_argument("scene", metavar="SCENE",
                   help="scene JSON file, or an EnergyPlus model (.idf, .epJSON)")
    p.add_argument("--lat", type=float, metavar="DEG",
                   help="latitude, north + (required for a scene file; an EnergyPlus model's "
                   "Site:Location by default)")
    p.add_argument("--lon", type=float, metavar="DEG",
                   help="longitude, east + (as --lat)")
    p.add_argument("--start", required=True, metavar="T",
                   help="first time, ISO 8601 (no offset = UTC), e.g. 2025-06-21T00:00+02:00")
    p.add_argument("--end", required=True, metavar="T", help="end time (excluded), ISO 8601")
    p.add_argument("--step", type=float, required=True, metavar="MIN", help="minutes per step")
    p.add_argument("--sun", choices=("pvlib", "energyplus"), default="pvlib",
                   help="sun positions: pvlib's (default), or the sun EnergyPlus shades with "
                   "at each step's instant, the step times' UTC offset as the standard time "
                   "zone (for a hand-over, see docs/energyplus.md)")
    p.add_argument("--format", choices=("csv", "energyplus"), default="csv",
                   help="csv (default) or the Schedule:File:Shading CSV EnergyPlus imports "
                   "(with -o OUT.csv, also OUT.idf: the objects that make EnergyPlus use it)")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="local Dask worker processes (default: the cores; 0: in this process)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="a running dask.distributed scheduler, e.g. tcp://10.0.0.5:8786")
    p.add_argument("--resume", metavar="DIR",
                   help="keep finished chunks in DIR; a rerun continues where it stopped")
    p.add_argument("--no-reuse", dest="reuse", action="store_false",
                   help="run the clipper on every sun instead of reusing shadow topologies "
                   "across suns (the same fractions to 1e-12, slower)")
    p.add_argument("-o", "--output", metavar="OUT.csv",
                   help="output file (written atomically); default: stdout")
    add_json_flag(p)
    p.set_defaults(func=run)


def _engine(args: argparse.Namespace):
    from ..sun import DaskCluster, InProcess

    if args.workers is not None and args.workers < 0:
        raise InputError(f"--workers {args.workers}: must be >= 0")
    if args.scheduler is not None:
        if not args.scheduler.strip():
            raise InputError("--scheduler '': expected an address such as tcp://host:8786")
        return DaskCluster(address=args.scheduler.strip())
    if args.workers == 0:
        return InProcess()
    return DaskCluster(workers=args.workers or os.cpu_count() or 1)


def _scene(path: str):
    """(scene, exterior surfaces, site) of a scene file or an EnergyPlus model; the second is
    the model's exterior heat-transfer surfaces (what the hand-over schedules), ``None`` for a
    scene file (every column); the third the model's ``Site:Location`` (lat, lon, time zone)
    or ``None``."""
    from ..scene.document import load_scene
    from ..sun.energyplus import (
        exterior_names,
        is_model_path,
        model_site,
        model_surfaces,
        read_model,
        surfaces_scene,
    )

    if not is_model_path(path):
        return load_scene(path), None, None
    doc = read_model(path)
    try:
        surfaces = model_surfaces(doc)
        scene = surfaces_scene(surfaces, Path(path).stem)
        site = model_site(doc)
    except InputError as e:
        raise InputError(f"{path}: {e}") from None
    return scene, exterior_names(surfaces), site


def _site(args: argparse.Namespace, site) -> tuple[float, float]:
    """--lat/--lon, each defaulting to the model's Site:Location."""
    lat, lon = args.lat, args.lon
    if site is not None:
        lat = site[0] if lat is None else lat
        lon = site[1] if lon is None else lon
    for flag, v in (("--lat", lat), ("--lon", lon)):
        if v is None:
            where = ("the model has no Site:Location" if args.scene.lower().endswith(
                (".idf", ".epjson")) else "a scene file has no site")
            raise InputError(f"{flag} is required ({where})")
    return lat, lon


def _write(path: str, text: str) -> None:
    from ..io.atomic import atomic_output

    with atomic_output(path) as tmp:
        tmp.write_text(text)


def run(args: argparse.Namespace) -> int:
    from ..sun import energyplus_csv, parse_time, plan_study, run_study, study_csv

    if args.output is not None and not str(args.output).strip():
        raise InputError("-o OUT.csv must be a file name, got ''")
    if args.json and args.output is None:
        raise InputError("--json prints a summary on stdout; give -o OUT.csv for "
                         "the table")
    start, end = parse_time(args.start, "--start"), parse_time(args.end, "--end")
    engine = _engine(args)
    scene, exterior, site = _scene(args.scene)
    lat, lon = _site(args, site)
    plan = plan_study(scene, lat=lat, lon=lon, start=start, end=end,
                      step_min=args.step, reuse=args.reuse, sun=args.sun)
    if args.format == "energyplus":
        from ..sun import energyplus_layout

        energyplus_layout(plan)  # refuse before the work, not after
    t0 = time.perf_counter()
    study = run_study(plan, engine=engine, resume=args.resume)
    seconds = time.perf_counter() - t0
    uncovered = 0
    if args.format == "energyplus":
        text, uncovered = energyplus_csv(study)
    else:
        text = study_csv(study)
    if args.output is None:
        sys.stdout.write(text)
        sys.stdout.flush()
    else:
        _write(args.output, text)
    handover = None
    if args.format == "energyplus" and args.output is not None:
        from ..sun.energyplus import handover_idf

        handover = str(Path(args.output).with_suffix(".idf"))
        _write(handover, handover_idf(study, args.output, surfaces=exterior))
    doc = {"output": args.output, "format": args.format, "steps": len(plan.grid),
           "daylight_steps": len(plan.times), "polygons": len(plan.names),
           "chunks": len(plan.chunks), "engine": engine.describe(), "seconds": seconds,
           "reuse": plan.payload.reuse, "lat": lat, "lon": lon, "sun": args.sun}
    if args.format == "energyplus":
        doc["uncovered_rows"] = uncovered
        doc["handover"] = handover
        if uncovered:
            print(f"jaxshade sun-study: warning: {uncovered} EnergyPlus timesteps of the year "
                  "lie outside [start, end) and were written as 1 (unshaded)", file=sys.stderr)
    return report(args, doc, f"{doc['daylight_steps']} daylight steps of {doc['steps']} x "
                  f"{doc['polygons']} polygons ({args.format}), {doc['chunks']} chunks on "
                  f"{doc['engine']}, {seconds:.1f} s")  # fmt: skip
