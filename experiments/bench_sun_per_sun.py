"""Seconds per sun of a sun study in one process (the clipper's per-sun cost, issue 17 d5).

Question: what does one sun cost on ``data/site.json`` (721 polygons) with chunks of 8 suns
(the study's default: ``chunk_fractions``, what a worker runs, for consecutive chunks in
one process, so the worker's cache is warm after the first), and are the fractions the same
bits as another checkout's? Run it against the old and new library side by side in one shell,
under the same load:

    PYTHONPATH=<old checkout> .venv/bin/python experiments/bench_sun_per_sun.py --save old.npy
    PYTHONPATH=$PWD .venv/bin/python experiments/bench_sun_per_sun.py --compare old.npy

Suns: the first ``--suns`` daylight hours of 2025-06-21 and 2025-12-21 at Paris.
Results: docs/sun-study.md ("Speed per sun").
"""

from __future__ import annotations

import argparse
import os
import time
from datetime import UTC, datetime

import numpy as np

from jaxshade.scene.document import load_scene
from jaxshade.sun import plan_study
from jaxshade.sun._chunk import chunk_fractions

LAT, LON = 48.8566, 2.3522


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="data/site.json")
    ap.add_argument("--suns", type=int, default=16)
    ap.add_argument("--chunk", type=int, default=8)
    ap.add_argument("--save")
    ap.add_argument("--compare")
    args = ap.parse_args()
    scene = load_scene(args.scene)
    plans = [plan_study(scene, lat=LAT, lon=LON, start=datetime(2025, m, 21, tzinfo=UTC),
                        end=datetime(2025, m, 21, 23, 59, tzinfo=UTC), step_min=60.0,
                        chunk_size=args.chunk) for m in (6, 12)]
    dirs = np.concatenate([p.directions for p in plans])[: args.suns]
    m = (len(dirs) // args.chunk) * args.chunk
    payload = plans[0].payload
    t, c = time.perf_counter(), time.process_time()
    frac = np.concatenate([chunk_fractions(payload, dirs[a : a + args.chunk])
                           for a in range(0, m, args.chunk)], axis=1)
    wall, cpu = time.perf_counter() - t, time.process_time() - c
    print(f"{args.scene}: {m} suns in chunks of {args.chunk}: {wall / m:.3f} s/sun wall, "
          f"{cpu / m:.3f} s/sun cpu; load average {os.getloadavg()[0]:.2f}")
    if args.save:
        np.save(args.save, frac)
    if args.compare:
        same = np.array_equal(np.load(args.compare), frac)
        print("fractions identical to", args.compare, "bit for bit:", same)


if __name__ == "__main__":
    main()
