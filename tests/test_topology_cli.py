"""The ``shadows`` and ``areas`` verbs (called through their modules' parsers)."""

from __future__ import annotations

import argparse
import json
import os

import numpy as np

from jaxshade.cli import areas, shadows
from jaxshade.scene.document import load_scene
from jaxshade.topology import compute_shadows, lit_areas

DATA = os.path.join(os.path.dirname(__file__), "..", "data")


def _run(mod, argv):
    ap = argparse.ArgumentParser()
    mod.add_parser(ap.add_subparsers())
    args = ap.parse_args(argv)
    return args.func(args)


def test_shadows_writes_a_round_tripping_shadowed_scene(tmp_path):
    out = tmp_path / "shadowed.json"
    src = os.path.join(DATA, "cube-on-floor.json")
    assert _run(shadows, ["shadows", src, "-o", str(out)]) == 0
    back = load_scene(out)
    polys = [p for o in back.objects for p in o.polygons]
    assert all(p.lit is not None and len(p.lit) == len(back.lights) for p in polys)
    # the lit polygons carry the same areas as a fresh computation
    s = load_scene(src)
    la = lit_areas(s, compute_shadows(s))
    for g, p in enumerate(polys):
        for r in p.lit:
            a = 0.0
            for outer, holes in r.polygons:
                for ring, sgn in [(outer, 1.0)] + [(h, -1.0) for h in holes]:
                    d = ring - ring[0]
                    a += sgn * 0.5 * np.linalg.norm(np.cross(d, np.roll(d, -1, 0)).sum(0))
            assert abs(a - la[g, r.light]) <= 1e-9 * max(1.0, la[g, r.light])
    again = tmp_path / "again.json"
    assert _run(shadows, ["shadows", str(out), "-o", str(again)]) == 0
    assert json.loads(again.read_text()) == json.loads(out.read_text())


def test_areas_json(capsys):
    src = os.path.join(DATA, "demo.json")
    assert _run(areas, ["areas", src, "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    s = load_scene(src)
    assert len(doc["polygons"]) == len(s.flat_polygons())
    for row, (oi, pi, _, _) in zip(doc["polygons"], s.flat_polygons(), strict=True):
        assert row["object"] == s.objects[oi].name and row["index"] == pi
        assert len(row["lit"]) == len(s.lights)
        assert all(0.0 <= x <= row["area"] * (1 + 1e-12) for x in row["lit"])
