"""How does the exact shadow clipper scale with scene size?

Question: wall time of ``compute_shadows`` on a generated site (``site_scene_with_polygons``)
under one sun at ~100, 1,000 and 10,000 polygons, and the fitted growth exponent
(time ∝ n^p). Target: ≤ 10 s at 10,000 polygons on the 2-core dev machine, p < 2.

Run:  .venv/bin/python experiments/bench_shadows.py [--sizes 100 1000 10000] [--repeat 3]
Prints a markdown table (copy it into experiments/README.md) with the GEOS version.

Last result (2026-12-14 18:49, GEOS 3.14.1, shapely 2.2.0, numpy 2.4.6, 2-core x86_64 dev
machine, quiet (load 0.04); median of 3 wall times):

| polygons | seconds (median) | fragments | vertices |
| ---: | ---: | ---: | ---: |
| 101 | 0.10 | 62 | 362 |
| 1001 | 0.85 | 474 | 2149 |
| 10001 | 8.09 | 4087 | 16702 |

p = 0.97. Under load from other jobs the same sizes took 0.33 / 2.13 / 20.3 s.
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np
import shapely

from jaxshade.generators import site_scene_with_polygons
from jaxshade.scene import DirectionalLight
from jaxshade.topology import compute_shadows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[100, 1000, 10000])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    rows = []
    for n in args.sizes:
        scene = site_scene_with_polygons(n, seed=0)
        suns = [lt for lt in scene.lights if isinstance(lt, DirectionalLight)]
        if len(scene.lights) != 1 or not suns:
            raise SystemExit(f"expected a site under one sun, got {scene.lights}")
        times = []
        for _ in range(args.repeat):
            t = time.perf_counter()
            topo = compute_shadows(scene)
            times.append(time.perf_counter() - t)
        # the median: the dev machine's 2 cores are shared, so single timings are noisy
        rows.append((len(scene.flat_polygons()), float(np.median(times)), topo.n_fragments,
                     topo.vertex_planes.shape[0]))
    print(f"GEOS {shapely.geos_version_string}, shapely {shapely.__version__}, "
          f"numpy {np.__version__}, {platform.processor() or platform.machine()}")
    print("| polygons | seconds (median) | fragments | vertices |")
    print("| ---: | ---: | ---: | ---: |")
    for n, t, f, v in rows:
        print(f"| {n} | {t:.2f} | {f} | {v} |")
    if len(rows) >= 2:
        x = np.log([r[0] for r in rows])
        y = np.log([r[1] for r in rows])
        p = np.polyfit(x, y, 1)[0]
        print(f"fitted growth exponent p = {p:.2f} (time ∝ n^p)")


if __name__ == "__main__":
    main()
