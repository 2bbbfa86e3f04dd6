"""Does the exact clipper agree with an independent ray caster at hundreds of thousands of points?

Question
    At random points on every polygon of every data scene (12,000 per scene and light, plus the
    camera), the 721-polygon site (20,000, shadows only) and a generated 1,001-polygon site
    (10,000), is "inside a lit (visible) fragment" the same as "the segment to the light (eye)
    is unblocked" by ray casting (``jaxshade/testing/visibility_oracle.py``, which shares no
    code with the clipper)? Points within 1e-9 × diagonal of a boundary are skipped.

The oracle and the check: :mod:`jaxshade.testing.visibility_oracle` (``oracle_check``).

Command
    .venv/bin/python experiments/oracle_campaign.py          (``--quick``: 1/20 of the points,
    a 101-polygon generated site; a smoke run of a few minutes)

Last result (2026-12-20, the restructured code at commit dbd82c3, GEOS 3.14.1, shapely 2.2.0,
2-core x86_64, niced beside other jobs): 389,016 points checked, 0 disagreements, 289 skipped
near boundaries (the same points as on 2026-12-14: every seed is fixed).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from jaxshade.scene.document import load_scene
from jaxshade.scene.generators import site_scene_with_polygons
from jaxshade.testing.visibility_oracle import oracle_check
from jaxshade.topology import compute_shadows, compute_topology

DATA = Path(__file__).resolve().parent.parent / "data"


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="1/20 of the points, a smaller site")
    args = ap.parse_args(argv)
    scale = 20 if args.quick else 1
    total = skipped = 0
    for path in sorted(DATA.glob("*.json")):
        s = load_scene(path)
        c, k = oracle_check(s, compute_topology(s), 12000 // scale, seed=1)  # asserts agreement
        total, skipped = total + c, skipped + k
        print(f"{path.name}: {c} checked, {k} skipped", flush=True)
    s = load_scene(DATA / "site.json")
    c, k = oracle_check(s, compute_shadows(s), 20000 // scale, seed=3, camera=False)
    total, skipped = total + c, skipped + k
    print(f"site.json (shadows): {c} checked, {k} skipped", flush=True)
    n = 100 if args.quick else 1000
    s = site_scene_with_polygons(n, seed=5)
    c, k = oracle_check(s, compute_topology(s), 10000 // scale, seed=6)
    total, skipped = total + c, skipped + k
    print(f"generated site, {n + 1:,} polygons: {c} checked, {k} skipped", flush=True)
    print(f"TOTAL: {total} points checked, 0 disagreements, {skipped} skipped near boundaries")


if __name__ == "__main__":
    main()
