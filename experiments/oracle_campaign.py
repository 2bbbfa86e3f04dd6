"""Does the exact clipper agree with an independent ray caster at hundreds of thousands of points?

Question
    At random points on every polygon of every data scene (12,000 per scene and light, plus the
    camera), the 721-polygon site (20,000, shadows only) and a generated 1,001-polygon site
    (10,000), is "inside a lit (visible) fragment" the same as "the segment to the light (eye)
    is unblocked" by ray casting (``tests/oracle_raycast_visibility.py``, which shares no code
    with the clipper)? Points within 1e-9 × diagonal of a boundary are skipped.

Command
    .venv/bin/python experiments/oracle_campaign.py

Last result (2026-12-14, GEOS 3.14.1, shapely 2.2.0, numpy 2.4.6, 2-core x86_64, ~10 min):
    389,016 points checked, 0 disagreements, 289 skipped near boundaries.
"""

from __future__ import annotations

import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "tests"))  # the oracle lives with the tests


def main() -> None:
    from test_topology import DATA, SCENES, _scene_topo, oracle_check  # noqa: I001

    from jaxshade.generators import site_scene_with_polygons
    from jaxshade.io import load_scene
    from jaxshade.topology import compute_shadows, compute_topology

    total = skipped = 0
    for name in SCENES:
        s, topo = _scene_topo(name)
        c, k = oracle_check(s, topo, 12000, seed=1)  # asserts agreement
        total, skipped = total + c, skipped + k
        print(f"{name}: {c} checked, {k} skipped", flush=True)
    s = load_scene(os.path.join(DATA, "site.json"))
    c, k = oracle_check(s, compute_shadows(s), 20000, seed=3, camera=False)
    total, skipped = total + c, skipped + k
    print(f"site.json (shadows): {c} checked, {k} skipped", flush=True)
    s = site_scene_with_polygons(1000, seed=5)
    c, k = oracle_check(s, compute_topology(s), 10000, seed=6)
    total, skipped = total + c, skipped + k
    print(f"generated site, 1,001 polygons: {c} checked, {k} skipped", flush=True)
    print(f"TOTAL: {total} points checked, 0 disagreements, {skipped} skipped near boundaries")


if __name__ == "__main__":
    main()
