"""How does the exact shadow clipper scale with scene size, with 1 and 2 worker processes?

Question: wall time of ``compute_shadows`` (one sun) and of the camera view
(``compute_topology``: shadows and hidden-surface removal) on a generated site
(``site_scene_with_polygons``) at ~100, 1,000 and 10,000 polygons, for each ``--workers``
count, and the fitted growth exponent (time ∝ n^p) of each. Targets (issue 15): the
10,001-polygon site under one sun ≤ 2 s, its camera view ≤ 5 s, on the 2-core dev machine.

Run:  .venv/bin/python experiments/bench_shadows.py [--sizes 100 1000 10000] [--repeat 3]
      [--workers 1 2] [--what sun camera]
Prints a markdown table (copy it into experiments/README.md): wall and CPU seconds (the
worker processes' CPU included), with the GEOS version and the load average.
Run it against older code with ``PYTHONPATH=<old checkout>``: without a ``workers`` argument in
that code only ``--workers 1`` is measured. Results: experiments/README.md,
"Shadows: speed".
"""

from __future__ import annotations

import argparse
import inspect
import os
import platform
import resource
import time

import numpy as np
import shapely

from jaxshade.scene.generators import site_scene_with_polygons
from jaxshade.scene.model import DirectionalLight
from jaxshade.topology import compute_topology


def _timed(scene, camera: bool, workers: int, repeat: int, has_workers: bool):
    kw = {"workers": workers} if has_workers else {}
    times, cpus = [], []
    for _ in range(repeat):
        t, c = time.perf_counter(), _cpu()
        topo = compute_topology(scene, camera=camera, **kw)
        times.append(time.perf_counter() - t)
        cpus.append(_cpu() - c)
    # the median: the dev machine's 2 cores are shared, so single timings are noisy
    return float(np.median(times)), float(np.median(cpus)), topo


def _cpu() -> float:
    """CPU seconds of this process and its finished children (the worker processes)."""
    ch = resource.getrusage(resource.RUSAGE_CHILDREN)
    return time.process_time() + ch.ru_utime + ch.ru_stime


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[100, 1000, 10000])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--what", nargs="+", choices=("sun", "camera"), default=["sun", "camera"])
    args = ap.parse_args()
    has_workers = "workers" in inspect.signature(compute_topology).parameters
    workers = args.workers if has_workers else [1]
    rows = {}
    for n in args.sizes:
        scene = site_scene_with_polygons(n, seed=0)
        suns = [lt for lt in scene.lights if isinstance(lt, DirectionalLight)]
        if len(scene.lights) != 1 or not suns:
            raise SystemExit(f"expected a site under one sun, got {scene.lights}")
        for what in args.what:
            for w in workers:
                t, c, topo = _timed(scene, what == "camera", w, args.repeat, has_workers)
                rows[(what, w, len(scene.flat_polygons()))] = (t, c, topo.n_fragments,
                                                               topo.vertex_planes.shape[0])
                print(f"# {what} n={len(scene.flat_polygons())} workers={w}: {t:.2f} s wall, "
                      f"{c:.2f} s cpu, load {os.getloadavg()[0]:.1f}", flush=True)
    print(f"GEOS {shapely.geos_version_string}, shapely {shapely.__version__}, "
          f"numpy {np.__version__}, {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} at the end, "
          f"medians of {args.repeat}")
    print("| view | workers | polygons | wall s (median) | cpu s (median) | fragments | vertices |")
    print("| --- | ---: | ---: | ---: | ---: | ---: | ---: |")
    for (what, w, n), (t, c, f, v) in rows.items():
        print(f"| {what} | {w} | {n} | {t:.2f} | {c:.2f} | {f} | {v} |")
    for what in args.what:
        for w in workers:
            pts = [(n, r[0]) for (wh, ww, n), r in rows.items() if wh == what and ww == w]
            if len(pts) >= 2:
                p = np.polyfit(np.log([a for a, _ in pts]), np.log([b for _, b in pts]), 1)[0]
                print(f"{what}, {w} worker(s): fitted growth exponent p = {p:.2f} (time ∝ n^p)")


if __name__ == "__main__":
    main()
