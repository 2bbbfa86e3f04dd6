"""How long does an annual sun study of the 721-polygon site take, and how does it spread?

Question: wall time of an hourly year (every daylight hour, ≈ 4,400 suns at Paris) of
``data/site.json`` with 1 and 2 Dask workers on this machine; the per-sun cost of the clipper
with chunks of 1 and of 8 suns; where a sun's time goes; and from those, a plan for a
100,000-polygon district on a 100-node cluster (docs/sun-study.md, "At scale").

Run:  .venv/bin/python experiments/sun_study_scaling.py [--days 03-21 06-21 09-21 12-21]
          [--workers 1 2] [--chunk-sizes 1 8] [--sample-suns 8] [--full-year]
Without ``--full-year`` it times the listed days (hourly, sun up) and extrapolates to the
year by the number of daylight hours pvlib gives, *labelled as an extrapolation*.
Prints a markdown table.

Last result (2026-12-20, library of commit 0481e49 (clipper and sun code unchanged since),
shapely 2.2.0 / GEOS 3.14.1, pvlib 0.16.1, dask/distributed 2026.11.0, this 2-core machine
quiet at the start; docs/sun-study.md, "Measured", has the conditions). Year 2025 at Paris:
4,440 daylight hours.

``--full-year --workers 2`` (13:18-14:15 UTC): **3,406 s (56.8 min) for the whole year**,
0.77 s per sun, 555 chunks of 8; in process 1.25 / 1.20 s per sun with chunks of 1 / 8.

``--workers 1 2 --chunk 4`` on the 4 days (49 suns, 14:21 UTC, nothing else running):

| workers | wall s (subset, incl. cluster start) | s per sun | year, extrapolated: h |
| ---: | ---: | ---: | ---: |
| 1 | 57 | 1.16 | 1.42 |
| 2 | 27 | 0.56 | 0.69 |

Same bits from both. Profile of a chunk (cumulative): compute_topology 95 %, the per-receiver
work (receiver_fragments) 91 %.
"""

from __future__ import annotations

import argparse
import cProfile
import os
import platform
import pstats
import time
from datetime import UTC, datetime

import numpy as np

from jaxshade.scene.document import load_scene
from jaxshade.sun import DaskCluster, InProcess, plan_study, run_study
from jaxshade.sun._study import StudyPlan

LAT, LON, YEAR = 48.8566, 2.3522, 2025


def _plan(scene, start: datetime, end: datetime, chunk: int) -> StudyPlan:
    return plan_study(scene, lat=LAT, lon=LON, start=start, end=end, step_min=60.0,
                      chunk_size=chunk)


def _subset(plans: list[StudyPlan]) -> StudyPlan:
    """The daylight hours of several days as one plan (chunks renumbered)."""
    from dataclasses import replace

    dirs = np.concatenate([p.directions for p in plans])
    chunks, off = [], 0
    for p in plans:
        chunks += [(a + off, b + off) for a, b in p.chunks]
        off += len(p.directions)
    grid = plans[0].grid.append([p.grid for p in plans[1:]])
    up = np.concatenate([p.up for p in plans])
    return replace(plans[0], grid=grid, up=up, directions=dirs, chunks=tuple(chunks))


def per_sun_cost(plan: StudyPlan, sizes: list[int], n: int) -> list[tuple[int, float]]:
    """Seconds per sun in this process for chunks of each size, over the first n suns."""
    from dataclasses import replace

    out = []
    for k in sizes:
        m = (n // k) * k
        sub = replace(plan, directions=plan.directions[:m],
                      chunks=tuple((a, a + k) for a in range(0, m, k)))
        t = time.perf_counter()
        run_study(sub, engine=InProcess(), progress=False)
        out.append((k, (time.perf_counter() - t) / m))
    return out


def where_time_goes(plan: StudyPlan, top: int = 8) -> str:
    """cProfile of one chunk of 4 suns: the clipper's stages by cumulative time."""
    from dataclasses import replace

    sub = replace(plan, directions=plan.directions[:4], chunks=((0, 4),))
    prof = cProfile.Profile()
    prof.enable()
    run_study(sub, engine=InProcess(), progress=False)
    prof.disable()
    st = pstats.Stats(prof)
    rows = []
    for (file, _, fn), (_, _, _, cum, _) in st.stats.items():  # type: ignore[attr-defined]
        if "jaxshade" in file or "shapely" in file:
            rows.append((cum, f"{os.path.basename(file)}:{fn}"))
    rows.sort(reverse=True)
    total = max(c for c, _ in rows)
    return "\n".join(f"| {name} | {c / 4:.2f} | {100 * c / total:.0f}% |"
                     for c, name in rows[:top])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="data/site.json")
    ap.add_argument("--days", nargs="+", default=["03-21", "06-21", "09-21", "12-21"])
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--chunk-sizes", type=int, nargs="+", default=[1, 8])
    ap.add_argument("--chunk", type=int, default=8, help="suns per chunk for the Dask runs")
    ap.add_argument("--sample-suns", type=int, default=8)
    ap.add_argument("--full-year", action="store_true")
    args = ap.parse_args()
    scene = load_scene(args.scene)
    year = _plan(scene, datetime(YEAR, 1, 1, tzinfo=UTC), datetime(YEAR + 1, 1, 1, tzinfo=UTC),
                 args.chunk)
    n_year = len(year.directions)
    if args.full_year:
        subset, label = year, "the full year"
    else:
        days = [datetime.fromisoformat(f"{YEAR}-{d}T00:00+00:00") for d in args.days]
        subset = _subset([_plan(scene, d, d.replace(hour=23, minute=59), args.chunk)
                          for d in days])
        label = f"{len(days)} days ({', '.join(args.days)})"
    n_sub = len(subset.directions)
    print(f"scene {args.scene}: {len(subset.names)} polygons; year {YEAR} at ({LAT}, {LON}): "
          f"{n_year} daylight hours; measured on {label}: {n_sub} suns, "
          f"{len(subset.chunks)} chunks of <= {args.chunk}")
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, load "
          f"{os.getloadavg()[0]:.1f} at start; {datetime.now(UTC):%Y-%m-%d %H:%M} UTC")
    print("\n| chunk (suns) | s per sun, in process |\n| ---: | ---: |")
    for k, s in per_sun_cost(subset, args.chunk_sizes, args.sample_suns):
        print(f"| {k} | {s:.2f} |")
    print("\n| stage (cumulative) | s per sun | share |\n| --- | ---: | ---: |")
    print(where_time_goes(subset))
    print("\n| workers | wall s (subset) | s per sun | year: wall s | year: wall h | how |")
    print("| ---: | ---: | ---: | ---: | ---: | --- |")
    ref = None
    for w in args.workers:
        t = time.perf_counter()
        st = run_study(subset, engine=DaskCluster(workers=w), progress=False)
        wall = time.perf_counter() - t
        ref = st.fractions if ref is None else ref
        same = "same bits" if np.array_equal(ref, st.fractions) else "DIFFERENT"
        how = "measured" if args.full_year else "extrapolated from the subset"
        print(f"| {w} | {wall:.0f} | {wall / n_sub:.2f} | {wall / n_sub * n_year:.0f} | "
              f"{wall / n_sub * n_year / 3600:.2f} | {how}; {same} |")
    print(f"\nload at end {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
