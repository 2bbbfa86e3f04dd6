"""End-to-end fuzzing: random scenes and perturbed data scenes through the whole pipeline.

Each case is a scene *document* (a JSON-like dict), so that corruptions go through the real
validator (``scene_from_dict``). The generators, the corruptions and the case runner with its
checks live in :mod:`jaxshade.testing.fuzz` (``run_case``: load, topology invariants, the
ray-cast oracle, the reference image, the JAX image and gradient); they draw through a tiny
``Draw`` protocol so that the same code serves hypothesis (shrinking, in this file) and a
seeded numpy generator (``experiments/fuzz_campaign.py``: deterministic per case index,
resumable, fast). Here: the ray-cast oracle on every ``ORACLE_EVERY``-th case, the JAX stage
on every ``JAX_EVERY``-th valid case whose padded sizes fall in an already compiled bucket or
while the bucket budget lasts.

Families: random scenes (:data:`GENERATORS`), piercing scenes (:func:`gen_piercing`:
polygons cutting through the floor and one another), grazing-sun scenes (:func:`gen_grazing`:
boxes on a dyadic grid under a sun grazing their walls' planes), perturbed data scenes,
corruptions.

Counts (read at import time): ``JAXSHADE_FUZZ_EXAMPLES`` (default 60) is the number of
hypothesis examples of the random and of the perturbed test (the piercing and grazing tests
run half as many, the corrupted test three times as many: they are cheap);
``JAXSHADE_FUZZ_JAX_BUCKETS`` (default 1) the number of distinct JAX compilations allowed in
this module (each costs 15–30 s on 2 cores).
The long campaign: ``.venv/bin/python experiments/fuzz_campaign.py --cases 100000``.
"""

from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from jaxshade.testing.fuzz import (
    CORRUPTIONS,
    DATA,
    FUZZ_MIN_SIZES,
    GENERATORS,
    LIGHT_SCENES,
    CaseFailure,
    HypDraw,
    JaxChecker,
    RngDraw,
    check_topology,
    corrupt,
    data_doc,
    gen_piercing,
    make_case,
    perturb,
    run_case,
)

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = int(os.environ.get("JAXSHADE_FUZZ_EXAMPLES", "60"))
JAX_BUCKETS = int(os.environ.get("JAXSHADE_FUZZ_JAX_BUCKETS", "1"))
JAX_EVERY = 10
ORACLE_EVERY = 3


# ----------------------------------------------------------------------------- hypothesis tests

_JAX = JaxChecker(JAX_BUCKETS)
_COUNT = {"cases": 0}
FUZZ = settings(max_examples=EXAMPLES, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
                phases=[Phase.explicit, Phase.generate, Phase.shrink])


def _run(doc, corrupted, base):
    _COUNT["cases"] += 1
    n = _COUNT["cases"]
    jax_checker = _JAX if (not corrupted and n % JAX_EVERY == 0) else None
    # the ray-cast oracle costs about as much as the clipper: every ORACLE_EVERY-th case
    return run_case(doc, corrupted=corrupted, base_dir=base,
                    oracle_points=12 if n % ORACLE_EVERY == 0 else 0, jax_checker=jax_checker)


@st.composite
def cases(draw, family):
    return make_case(HypDraw(draw), family)


@FUZZ
@given(cases("random"))
def test_random_scenes_end_to_end(case):
    doc, corrupted, base, _ = case
    assert _run(doc, corrupted, base).outcome == "ok"


@settings(FUZZ, max_examples=max(EXAMPLES // 2, 1))
@given(cases("piercing"))
def test_piercing_scenes_end_to_end(case):
    doc, corrupted, base, _ = case
    assert _run(doc, corrupted, base).outcome == "ok"


@settings(FUZZ, max_examples=max(EXAMPLES // 2, 1))
@given(cases("grazing"))
def test_grazing_sun_scenes_end_to_end(case):
    doc, corrupted, base, _ = case
    assert _run(doc, corrupted, base).outcome == "ok"


@FUZZ
@given(cases("perturbed"))
def test_perturbed_data_scenes_end_to_end(case):
    doc, corrupted, base, _ = case
    assert _run(doc, corrupted, base).outcome == "ok"


@settings(FUZZ, max_examples=3 * EXAMPLES)
@given(cases("corrupted"))
def test_corrupted_scenes_raise_scene_error(case):
    doc, corrupted, base, what = case
    assert _run(doc, corrupted, base).outcome == "scene_error", what


def test_jax_stage_ran():
    """The sampled JAX stage is not vacuous: at least one bucket compiled and agreed."""
    if not _JAX.fns:
        # run one case of the cheapest family directly (the fuzz tests may be deselected)
        doc = data_doc("cube-on-floor")
        perturb(doc, RngDraw(np.random.default_rng(0)))
        run_case(doc, corrupted=False, base_dir=str(DATA), jax_checker=_JAX)
    assert _JAX.compiled >= 1 and _JAX.tally["ok"] >= 1


# ----------------------------------------------------------------------------- generators honest


def test_generators_make_valid_scenes_of_each_kind():
    """Each generator and perturbation yields loadable scenes (so 'valid_rejected' is a real
    finding), and the corruptions cover every operator."""
    from jaxshade.scene.document import scene_from_dict

    rng = RngDraw(np.random.default_rng(1))
    holes = 0
    for g in GENERATORS.values():
        for _ in range(5):
            s = scene_from_dict(g(rng))
            holes += sum(len(p.holes) for o in s.objects for p in o.polygons)
    assert holes > 0
    # the piercing family does pierce: some polygon has vertices on both sides of the floor
    pierced = 0
    for _ in range(20):
        s = scene_from_dict(gen_piercing(rng))
        z = [p.vertices[:, 2] for o in s.objects[1:] for p in o.polygons]
        pierced += any(v.min() < 0 < v.max() for v in z)
    assert pierced >= 10
    for name in LIGHT_SCENES:
        doc = data_doc(name)
        perturb(doc, rng)
        scene_from_dict(doc, base_dir=str(DATA))
    assert set(CORRUPTIONS) == {corrupt(data_doc("holes"), rng) for _ in range(200)}


def test_support_package_does_not_need_hypothesis():
    """``jaxshade.testing`` imports without hypothesis (a dev extra): only ``HypDraw`` needs it."""
    import subprocess
    import sys

    code = ("import sys, jaxshade.testing.fuzz, jaxshade.testing.visibility_oracle; "
            "sys.exit('hypothesis' in sys.modules)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr or "importing jaxshade.testing imported hypothesis"


@pytest.mark.long
def test_campaign_smoke(tmp_path):
    """The campaign script runs a few cases and writes its table (slow: imports JAX anew)."""
    import subprocess
    import sys

    out = tmp_path / "c.json"
    r = subprocess.run([sys.executable, str(ROOT / "experiments" / "fuzz_campaign.py"),
                        "--cases", "30", "--out", str(out), "--jax-buckets", "0"],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    doc = json.loads(out.read_text())
    assert doc["cases_run"] == 30 and doc["failures_total"] == 0


# ------------------------------------------------------------------------------ regressions


@pytest.mark.parametrize("name", ["specular-plane-behind-eye"])
def test_fuzz_regression_jax_matches_reference(name):
    """Scenes a campaign found broken, kept by name (``tests/fuzz_regressions/``).

    specular-plane-behind-eye (campaign seed 0, case 190): a two-sided specular polygon seen
    almost edge-on from below the floor; at two partly covered pixels the pixel-centre ray
    meets its plane *behind* the eye, where the JAX path took v = −ray instead of
    (eye − x)/|eye − x| and lit a highlight the reference does not (4.6e-4).
    """
    import jax.numpy as jnp

    from jaxshade import Renderer
    from jaxshade.reference import render_reference
    from jaxshade.scene.document import load_scene
    from jaxshade.topology import compute_topology

    scene = load_scene(ROOT / "tests" / "fuzz_regressions" / f"{name}.json")
    topo = compute_topology(scene)
    r = Renderer(scene, topo, dtype=jnp.float64, min_sizes=FUZZ_MIN_SIZES)
    err = float(np.max(np.abs(np.asarray(r(r.params0)) - render_reference(scene, topo))))
    assert err <= 1e-9, f"{name}: max |JAX - reference| = {err:.3e}"


def _projected_fragments_valid(scene, topo) -> None:
    import shapely

    from jaxshade.reference.render import fragments_from_topology, pinhole_frame, project

    frame = pinhole_frame(scene.camera, None)
    for k, f in enumerate(fragments_from_topology(topo, topo.vertex_xyz)):
        rings = [project(frame, r) for r in f.rings]
        poly = shapely.Polygon(rings[0], holes=rings[1:])
        assert poly.is_valid, f"fragment {k}: {shapely.is_valid_reason(poly)}"


def _regression_passes(name: str):
    """Every projected fragment of ``tests/fuzz_regressions/<name>.json`` is a valid polygon,
    and the whole case passes (``run_case``: invariants, 400 oracle points, reference, JAX)."""
    from jaxshade.scene.document import load_scene
    from jaxshade.topology import compute_topology

    path = ROOT / "tests" / "fuzz_regressions" / f"{name}.json"
    scene = load_scene(path)
    _projected_fragments_valid(scene, compute_topology(scene))
    doc = json.loads(path.read_text())
    result = run_case(doc, corrupted=False, oracle_points=400, jax_checker=JaxChecker(1))
    assert result.outcome == "ok" and result.jax == "ok"
    return scene, doc


def test_fuzz_regression_occluder_pierces_receiver(monkeypatch):
    """Campaign seed 20240608, case 26545 ('random quads'): an occluder quad pierces the floor.

    Where its edge crosses the floor, the quad's own plane, the edge's shadow plane and its
    sight plane cut the floor through one point. Snap rounding left a run of ~4 grid units on
    the quad-plane trace between the shadow and sight lines, so the VISLIT hole ring had two
    vertices at that point from different plane pairs, 2.2e-12 apart in a rounding direction
    that folded the ring: the reference refused the projected fragment as self-intersecting.
    The labeller now collapses such zero-length runs (``labels._collapse_concurrent``).
    Checked: every projected fragment is a valid polygon, the clipper's invariants and the
    ray-cast oracle hold, the reference renders, JAX matches it to 1e-9 (``run_case``).
    """
    from jaxshade.topology import compute_topology, labels

    scene, _ = _regression_passes("occluder-pierces-receiver")
    # without the collapse, the zero-length-edge invariant names the problem
    monkeypatch.setattr(labels, "_collapse_concurrent", lambda ring, *args: ring)
    with pytest.raises(CaseFailure, match="zero_length_edge"):
        check_topology(scene, compute_topology(scene))


def test_fuzz_regression_grazing_sun_step_between_shadow_lines():
    """Grazing family, seed 20261226, case 25 (one of 43 TopologyErrors in its 3,000 cases
    before the fix): a sun 6e-8 off the boxes' x walls' planes lays their shadow lines on the
    floor a few grid units apart; the lit ring steps between two such nearly parallel lines
    along a short edge, and the labeller gave the junction the two lines' corner, tenths of a
    unit away (``labels._step_through`` now makes it the step's two corners)."""
    _regression_passes("grazing-sun-step-between-shadow-lines")


def test_fuzz_regression_grazing_sun_step_on_a_box_top_is_an_edge():
    """Grazing family, seed 20261226, case 2860: such a step on a box top is 1.06e-9 long, 4.6
    grid units of that small receiver (a finer grid than the floor's). It is a real edge
    between well-conditioned corners, not two labels of one point: the zero-length rule
    counts in the receiver's grid units (:data:`~jaxshade.testing.fuzz.cases.ZERO_EDGE`), and
    the old rule, 1e-10 of the scene diagonal, flagged it."""
    from jaxshade.scene.document import load_scene
    from jaxshade.testing.fuzz.cases import shortest_ring_edge
    from jaxshade.topology import compute_topology

    path = ROOT / "tests" / "fuzz_regressions" / "grazing-sun-step-on-a-box-top.json"
    scene = load_scene(path)
    topo = compute_topology(scene)
    check_topology(scene, topo, oracle_points=400)
    _projected_fragments_valid(scene, topo)
    assert 2.0 < shortest_ring_edge(topo) < 10.0  # the step, a few grid units
    absolute = dataclasses.replace(topo, vertex_grid=None)  # the old rule's lengths
    assert shortest_ring_edge(absolute) < 1e-10 * scene.diagonal


def test_fuzz_regression_grazing_sun_camera_fragment_self_intersects():
    """Grazing family, seed 20261228, case 7194: the one failure in that run's 8,000 cases
    (the code before fails it too), from the camera view, not the sun. A lifted box's bottom
    edge (z = 0.109) and a floor box's top edge (z = 0.125) both run along y = -0.25, so the
    floor regions the two boxes hide from the eye end on nearly coincident sight lines (slope
    -0.204 on the floor). The snapped output keeps them a grid unit apart; with the exact
    vertices they cross, in two forms: in the floor's LIT fragment two holes overlap by 1.4e-18
    units² (now joined into one, ``labels._splice_overlap``); in its camera-and-light fragment
    one hole ring crosses itself, closing the grid-unit channel that joined a small lit and
    visible island (x in [0, 0.089], y in [-0.268, -0.141]) to the rest (now split there: the
    island is a part of its own, ``labels._split_self_overlap``). The reference renderer had
    refused the folded fragments; now every projected fragment is valid and the whole case
    passes (invariants, 400 oracle points, the reference, JAX to 1e-9)."""
    _regression_passes("grazing-camera-fragment-self-intersects")


def test_fuzz_regression_floating_overlay_lost_a_part():
    """Campaign seed 20261221, case 3180 ('random boxes'): a box face lit by light 0 over
    0.197 of its 1.350 units² got no LIT fragment. The quick test for a receiver its shadows
    cover wholly (``snap.covered_many``: R less one shadow at a time, in floating precision)
    reached nothing because GEOS returned an empty difference of the 0.197-unit² rest and a
    shadow that misses it (its intersection said the same; the robust ``covers`` predicate
    did not). The step that leaves nothing must now be explained by ``covers``. Checked: the
    face's lit area, and the whole case as above (the ray-cast oracle disagreed at 2 points)."""
    from jaxshade.topology import compute_shadows, lit_areas

    scene, _ = _regression_passes("covered-overlay-lost-a-part")
    lit = lit_areas(scene, compute_shadows(scene))
    assert 0.19 < lit[3, 0] < 0.20, lit[3]


@pytest.mark.parametrize("name", ["piercing-holes-share-an-edge", "piercing-holes-share-an-edge-2"])
def test_fuzz_regression_holes_sharing_an_edge_are_joined(name, monkeypatch):
    """Piercing campaign (``--family piercing``), cases 6470 and 8447: a quad pierces the floor;
    its shadow lies on one side of the piercing line and the floor it hides from the eye on the
    other, both ending on that line between the same two piercing points. The VISLIT fragment
    had them as two holes sharing an edge in exact coordinates (the snapped output kept a sliver
    of a grid unit between them): no valid polygon, and the reference refused it. The labeller
    now joins such rings (``labels._merge_touching_rings``); checked as in the test above."""
    from jaxshade.topology import labels

    _, doc = _regression_passes(name)
    monkeypatch.setattr(labels, "_merge_touching_rings", lambda rings, *args: rings)
    with pytest.raises(CaseFailure, match="not a valid polygon"):
        run_case(doc, corrupted=False)
