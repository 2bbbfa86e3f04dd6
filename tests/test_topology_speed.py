"""The clipper's speed-ups change nothing: the culled camera candidates, the shared polygons
and the worker pool give the topology of the plain computation, bit for bit.

The reference here is the same pipeline with the plain bounding-box candidate list for the eye
(:func:`~jaxshade.topology.broad_phase.occluder_candidates`, the code before the culling), so
every scene compares the new path against the old one in one process.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from builders import box, make_scene, quad

from jaxshade.scene.document import load_scene, scene_from_dict
from jaxshade.scene.generators import site_scene_with_polygons
from jaxshade.scene.model import DirectionalLight
from jaxshade.testing.fuzz import GENERATORS, gen_piercing
from jaxshade.testing.fuzz.draw import RngDraw
from jaxshade.topology import compute_shadows, compute_topology, compute_view, lit_areas
from jaxshade.topology import pipeline as pipeline_mod
from jaxshade.topology.broad_phase import eye_candidates, occluder_candidates
from jaxshade.topology.polygon_data import poly_data
from jaxshade.topology.prepared import prepare_polygons
from jaxshade.topology.sources import eye_source, sides
from jaxshade.topology.workers import chunk_bounds


def assert_same_topology(a, b):
    """Every array of the two topologies equal, bit for bit (shapes, dtypes, values)."""
    for f in dataclasses.fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if dataclasses.is_dataclass(x):
            assert_same_topology(x, y)
        elif isinstance(x, np.ndarray):
            assert x.dtype == y.dtype and x.shape == y.shape, f.name
            assert np.array_equal(x, y), f"{f.name} differs"
        else:
            assert x == y, f.name


def _plain_eye(monkeypatch):
    """The pipeline with the eye's plain candidate list (the code before the culling)."""
    monkeypatch.setattr(pipeline_mod, "EyeCandidates",
                        lambda pd, eye, near, side: occluder_candidates(pd, eye, side))


def _fuzz_scenes(n: int, seed: int):
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        d = RngDraw(rng)
        doc = gen_piercing(d) if k % 3 == 2 else GENERATORS[sorted(GENERATORS)[k % 2]](d)
        out.append(scene_from_dict(doc, source=f"<fuzz {seed}/{k}>"))
    return out


FLOOR = quad((-4, -4, 0), (8, 0, 0), (0, 8, 0))


def _hard_scenes():
    """Where the culling could go wrong: the eye inside a closed box (receivers across the near
    plane), coincident polygons, and a subdivided face piercing a wall (coplanar straddlers
    whose shadows miss the wall but whose traces are candidate lines)."""
    inside = make_scene([box((-1, -1, 0), (1, 1, 2), inward=True)],
                        [("point", (0.2, -0.1, 1.3), 2.0)], eye=(0.1, 0.2, 1.0), target=(0, 0, 0))
    q = quad((-1, -1, 1), (2, 0, 0), (0, 2, 0))
    coincident = make_scene([[FLOOR], [q], [q]], [("point", (0.3, 0.2, 4.0), 9.0)])
    wall = quad((0, -2, 0), (0, 4, 0), (0, 0, 3))
    pieces = [quad((-1.5 + 0.5 * a, -1 + 0.5 * b, 1.2), (0.5, 0, 0.2), (0, 0.5, 0))
              for a in range(6) for b in range(4)]
    pierce = make_scene([[FLOOR], [wall], pieces], [("dir", (0.5, 0.3, -0.8), 1.0)],
                        eye=(4.0, -6.0, 4.0))
    near_wall = make_scene([[FLOOR], [wall], pieces], [("point", (2.0, 1.0, 4.0), 9.0)],
                           eye=(0.3, -1.0, 1.0), target=(-1.0, 0.5, 0.5))
    return [("eye-inside-box", inside), ("coincident", coincident),
            ("subdivided-piercing", pierce), ("eye-among-polygons", near_wall)]


def _scenes(data_dir):
    named = _hard_scenes()
    named += [(p, load_scene(data_dir / f"{p}.json")) for p in
              ("cube-on-floor", "interpenetrating", "cyclic", "holes", "four-lights")]
    named += [("site-101", site_scene_with_polygons(100, seed=3))]
    named += [(s.source_path or s.name, s) for s in _fuzz_scenes(9, seed=1517)]
    return named


def test_culled_eye_candidates_give_the_plain_topology(data_dir, monkeypatch):
    """Hard cases (eye inside a box, piercing, coincident, grazing...), data scenes, a site and
    fuzz scenes: the culled eye candidates give the same topology as the plain list."""
    scenes = _scenes(data_dir)
    new = [compute_topology(s) for _, s in scenes]
    _plain_eye(monkeypatch)
    for (name, s), t in zip(scenes, new, strict=True):
        try:
            assert_same_topology(t, compute_topology(s))
        except AssertionError as e:
            raise AssertionError(f"{name}: {e}") from None


def test_eye_candidates_by_block_are_those_of_all_receivers(data_dir):
    """The clipper's workers make the eye's lists of their own blocks (EyeCandidates
    .prefetch) from what every receiver shares: blocks of 1, 7 and 256 receivers, in any
    order, and a pickled copy (a spawned worker's) give each receiver the list that all
    receivers at once give, bit for bit."""
    import pickle

    from jaxshade.topology.broad_phase import EyeCandidates

    scenes = [site_scene_with_polygons(600, seed=3), load_scene(data_dir / "cyclic.json")]
    for scene in scenes:
        pd = poly_data(scene)
        eye, near = eye_source(scene, pd)
        side = sides(pd, eye)
        whole = eye_candidates(pd, eye, near, side)
        N = pd.n_polygons
        for size in (1, 7, 256):
            cands = EyeCandidates(pd, eye, near, side)
            cands = pickle.loads(pickle.dumps(cands)) if size == 7 else cands
            starts = list(range(0, N, size))[::-1]  # the last block first
            for lo in starts:
                cands.prefetch(range(lo, min(lo + size, N)))
            for i in range(N):
                got = cands[i]
                assert got.dtype == whole[i].dtype and np.array_equal(got, whole[i]), (size, i)


def test_eye_candidates_are_a_subsequence_of_the_plain_list():
    """Same candidates in the same (STRtree) order, only fewer; and fewer on a site."""
    scene = site_scene_with_polygons(1000, seed=0)
    pd = poly_data(scene)
    eye, near = eye_source(scene, pd)
    side = sides(pd, eye)
    plain = occluder_candidates(pd, eye, side)
    culled = eye_candidates(pd, eye, near, side)
    total_plain = total_culled = 0
    for i, (p, c) in enumerate(zip(plain, culled, strict=True)):
        z = (pd.rings[i][0] - eye.p) @ eye.near_f
        if side[i] == 0 or np.all(z < near):
            continue  # the clipper does not look at these receivers' lists
        pos = {int(j): k for k, j in enumerate(p)}
        idx = [pos.get(int(j), -1) for j in c]
        assert min(idx, default=0) >= 0 and idx == sorted(idx), i
        total_plain += p.size
        total_culled += c.size
    assert total_culled < 0.2 * total_plain, (total_culled, total_plain)


@pytest.mark.parametrize("camera", [False, True])
def test_two_workers_give_the_one_worker_topology(camera):
    scene = site_scene_with_polygons(100, seed=5)
    assert_same_topology(compute_topology(scene, camera=camera),
                         compute_topology(scene, camera=camera, workers=2))


def test_view_from_shadows_with_workers(data_dir):
    scene = load_scene(data_dir / "cube-on-floor.json")
    shadows = compute_shadows(scene, workers=2)
    assert_same_topology(shadows, compute_shadows(scene))
    assert_same_topology(compute_view(scene, shadows, workers=2), compute_topology(scene))


def test_shared_polygons_across_light_sets():
    """One prepared set of polygons under other suns: the same topology as from scratch, and
    its lit areas; polygons of another scene are refused."""
    scene = site_scene_with_polygons(100, seed=2)
    polys = prepare_polygons(scene)
    for d in ([0.3, -0.5, -0.8], [-0.6, 0.2, -0.4]):
        sun = dataclasses.replace(scene, lights=(DirectionalLight(np.array(d), 1.0),))
        got = compute_shadows(sun, polygons=polys)
        ref = compute_shadows(sun)
        assert_same_topology(got, ref)
        assert np.array_equal(lit_areas(sun, got), lit_areas(sun, ref))
    other = site_scene_with_polygons(100, seed=3)
    with pytest.raises(ValueError, match="not this scene's polygons"):
        compute_shadows(other, polygons=polys)


def test_workers_argument_checked():
    scene = site_scene_with_polygons(100, seed=0)
    for bad in (0, -1, 1.5):
        with pytest.raises(ValueError, match="workers"):
            compute_shadows(scene, workers=bad)


def test_chunk_bounds_cover_every_receiver_once():
    for n, w in ((1, 2), (17, 2), (1000, 3), (10001, 2)):
        b = chunk_bounds(n, w)
        assert b[0][0] == 0 and b[-1][1] == n
        assert all(x[1] == y[0] for x, y in zip(b, b[1:], strict=False))


def test_auto_workers_rule():
    """The command line's choice: one process for small scenes, at most AUTO_MAX_WORKERS."""
    from jaxshade.topology.workers import AUTO_MAX_WORKERS, AUTO_MIN_POLYGONS, auto_workers

    assert auto_workers(AUTO_MIN_POLYGONS - 1) == 1
    assert 1 <= auto_workers(10 * AUTO_MIN_POLYGONS) <= AUTO_MAX_WORKERS


def test_whole_receivers_shared_give_the_general_topology(data_dir, monkeypatch):
    """Receivers nothing is cast on (or hides) are labelled once, by their own edges, and
    shared by every light and the camera: the same topology, bit for bit, as labelling each
    through the general path (its shadows' candidate lines included); the shadows of a
    1,000-polygon site too, where about half the lit receivers are whole."""
    scenes = _scenes(data_dir)
    site = site_scene_with_polygons(1000, seed=0)
    new = [compute_topology(s) for _, s in scenes] + [compute_shadows(site)]
    monkeypatch.setattr(pipeline_mod, "SHARE_WHOLE", False)
    for (name, s), t in zip(scenes, new, strict=False):
        try:
            assert_same_topology(t, compute_topology(s))
        except AssertionError as e:
            raise AssertionError(f"{name}: {e}") from None
    assert_same_topology(new[-1], compute_shadows(site))


def test_shared_whole_labels_are_made_once_per_receiver(monkeypatch):
    """A second sun on the same prepared polygons relabels none of the receivers the first
    one lit whole (and the first sun lit many whole): counted by the labeller's own calls,
    jobs whose lines are a receiver's own edges only."""
    import jaxshade.topology.pipeline as pipeline_mod

    scene = site_scene_with_polygons(100, seed=2)
    polys = prepare_polygons(scene)
    made: list[str] = []
    real = pipeline_mod.label_many

    def counting(jobs):
        own = {id(polys.receiver_lines(i)): i for i in range(polys.pd.n_polygons)}
        made.extend(j.where for j in jobs if id(j.lines) in own)
        return real(jobs)

    monkeypatch.setattr(pipeline_mod, "label_many", counting)
    counts = []
    for d in ([0.3, -0.5, -0.8], [0.31, -0.5, -0.8]):
        sun = dataclasses.replace(scene, lights=(DirectionalLight(np.array(d), 1.0),))
        before, kept = len(made), polys.whole_labelled
        compute_shadows(sun, polygons=polys)
        counts.append(len(made) - before)
        assert polys.whole_labelled - kept == counts[-1]  # each one kept for the next sun
    assert counts[0] > 10, counts  # a site under a sun: many receivers lit whole
    assert counts[1] <= 0.1 * counts[0], counts  # almost all of them are reused


def test_batched_frames_and_edge_lines_match_the_per_polygon_ones(data_dir):
    """poly_data's batched planes are the scene's own (``polygon_plane``), bit for bit, and
    the batched own-edge lines equal ``edge_plane_lines`` per polygon (holes, a sphere, a
    site, fuzz scenes)."""
    from jaxshade.scene.model import polygon_plane
    from jaxshade.topology.candidate_lines import LineSet, edge_plane_lines, own_edge_lines
    from jaxshade.topology.polygon_data import frame_of

    scenes = [load_scene(data_dir / f"{p}.json") for p in ("holes", "bump-sphere", "cyclic")]
    scenes += [site_scene_with_polygons(300, seed=4)] + _fuzz_scenes(6, seed=77)
    for scene in scenes:
        pd = poly_data(scene)
        lines = own_edge_lines(pd)
        for i, (_, _, poly, _) in enumerate(scene.flat_polygons()):
            n, o = polygon_plane(poly)
            assert np.array_equal(pd.n[i], n) and pd.o[i] == o, i
            u, v = frame_of(n)
            np.testing.assert_allclose(pd.u[i], u, rtol=0, atol=1e-15)
            np.testing.assert_allclose(pd.v[i], v, rtol=0, atol=1e-15)
            ref = LineSet()
            edge_plane_lines(pd, i, i, ref)
            (a1, s1), (a2, s2) = ref.arrays(), lines[i].arrays()
            assert np.array_equal(a1, a2) and np.array_equal(s1, s2), i
            assert ref.spec == lines[i].spec, i


def test_front_culled_light_candidates_give_the_plain_topology(data_dir, monkeypatch):
    """Dropping the light candidates with no vertex in front of the receiver
    (``broad_phase.in_front``) changes no topology (hard cases, data scenes, sites, fuzz
    scenes, piercing ones among them); and it drops many on a site."""
    from jaxshade.topology.broad_phase import in_front

    scenes = _scenes(data_dir) + [("site-1001", site_scene_with_polygons(1000, seed=0))]
    new = [compute_shadows(s) for _, s in scenes]
    monkeypatch.setattr(pipeline_mod, "in_front", lambda pd, cands, side, tol_h, **kw: cands)
    for (name, s), t in zip(scenes, new, strict=True):
        try:
            assert_same_topology(t, compute_shadows(s))
        except AssertionError as e:
            raise AssertionError(f"{name}: {e}") from None
    scene = site_scene_with_polygons(1000, seed=0)
    pd = poly_data(scene)
    src = pipeline_mod.light_sources(scene)[0]
    side = sides(pd, src)
    plain = occluder_candidates(pd, src, side)
    kept = in_front(pd, plain, side, 1e-9 * pd.diag)
    assert sum(k.size for k in kept) < 0.9 * sum(p.size for p in plain)
    for p, k in zip(plain, kept, strict=True):  # a subsequence, in order
        assert np.array_equal(p[np.isin(p, k)], k)


def test_batched_areas_are_the_ring_by_ring_ones(data_dir):
    """polygon_areas and lit_areas (batched Newell normals) equal the ring-by-ring formula
    (``newell_normal`` of each ring against its polygon's unit normal, by the one-vector
    ``dot3`` / ``norm3``: BLAS's ``@`` sums in a kernel's own order), bit for bit."""
    from jaxshade.scene.model import dot3, newell_normal, norm3
    from jaxshade.topology import polygon_areas
    from jaxshade.topology.types import LIT

    def unit(r):
        n = newell_normal(r)
        return n / norm3(n)

    scenes = [load_scene(data_dir / f"{p}.json") for p in ("holes", "bump-sphere", "four-lights")]
    scenes += [site_scene_with_polygons(300, seed=4)] + _fuzz_scenes(6, seed=78)
    for scene in scenes:
        flat = scene.flat_polygons()
        ref = []
        for _, _, p, _ in flat:
            n = unit(p.vertices)
            a = abs(0.5 * dot3(newell_normal(p.vertices), n))
            ref.append(a - sum(abs(0.5 * dot3(newell_normal(h), n)) for h in p.holes))
        assert np.array_equal(polygon_areas(scene), np.asarray(ref))
        topo = compute_shadows(scene)
        lit = np.zeros((len(flat), len(scene.lights)))
        for f in np.nonzero(topo.frag_kind == LIT)[0]:
            i = int(topo.frag_polygon[f])
            n = unit(flat[i][2].vertices)
            lit[i, topo.frag_light[f]] += sum(0.5 * dot3(newell_normal(topo.vertex_xyz[r]), n)
                                              for r in topo.rings_of(int(f)))
        assert np.array_equal(lit_areas(scene, topo), lit)


def test_the_eye_sees_the_receivers_the_clipper_sees(data_dir):
    """broad_phase's batched depth test decides exactly as the clipper's ring-by-ring one
    (``pipeline._eye_depths``), also at a near distance equal to a ring's deepest vertex to
    the last bit, where a batched product's rounding alone could decide otherwise."""
    from jaxshade.topology.broad_phase import _seen_by_eye

    for name in ("cube-on-floor", "holes", "site"):
        pd = prepare_polygons(load_scene(data_dir / f"{name}.json")).pd
        eye, near = eye_source(load_scene(data_dir / f"{name}.json"), pd)
        own = np.array([np.max((r[0] - eye.p) @ eye.near_f) for r in pd.rings])
        assert np.array_equal(_seen_by_eye(pd, eye, near), own >= near)
        for i in (0, len(own) // 2):
            z = float(own[i])
            assert _seen_by_eye(pd, eye, z)[i]
            assert not _seen_by_eye(pd, eye, float(np.nextafter(z, np.inf)))[i]


def test_frozen_heap_keeps_the_collector_away_and_restores_it():
    """workers.frozen_heap: inside, no cyclic collection and the heap frozen (also what a
    nested block adds); after the outermost, unfrozen (what it made in the oldest generation)
    and the collector as it was; a process that froze objects itself keeps its freeze and
    collector untouched."""
    import gc

    from jaxshade.topology.workers import frozen_heap

    assert gc.get_freeze_count() == 0
    was = gc.isenabled()
    kept = []
    try:
        for enabled in (True, False):
            (gc.enable if enabled else gc.disable)()
            with frozen_heap():
                assert not gc.isenabled() and gc.get_freeze_count() > 0
                outer = gc.get_freeze_count()
                made = [[i] for i in range(1000)]  # made inside: frozen by a nested block
                kept.append(made)  # (kept alive: freeing frozen objects lowers the count)
                with frozen_heap():
                    assert gc.get_freeze_count() >= outer + len(made)
                assert not gc.isenabled() and gc.get_freeze_count() > 0  # still the outer's
                late = [[i] for i in range(100)]  # made after the nested block
                kept.append(late)
            assert gc.get_freeze_count() == 0 and gc.isenabled() == enabled
            # what the block made is in the oldest generation: no young collection walks it
            old = {id(x) for x in gc.get_objects(generation=2)}
            assert all(id(x) in old for x in [made, late, *made, *late])
        gc.enable()
        gc.freeze()  # the process's own freeze
        mine = gc.get_freeze_count()
        with frozen_heap():
            assert gc.isenabled() and gc.get_freeze_count() == mine
        assert gc.get_freeze_count() == mine
    finally:
        gc.unfreeze()
        (gc.enable if was else gc.disable)()


def test_lines_nobody_reads_are_never_made(monkeypatch):
    """``LineSet.add`` only records its arguments and a receiver's own edge lines are made
    when a block labels it: on a site under a sun and seen by the camera, the traces of most
    shadow lines (those of receivers covered wholly or hidden: no part to label) are never
    made, and the topology is the one computed with every line made as it is added."""
    from jaxshade.topology import candidate_lines

    scene = site_scene_with_polygons(400, seed=5)
    counts = {"added": 0, "made": 0}
    traces, made = candidate_lines._Traces.__init__, candidate_lines._Traces.made

    def counting_init(self, *args):
        counts["added"] += 1
        traces(self, *args)

    def counting_made(self):
        counts["made"] += self.args is not None
        return made(self)

    monkeypatch.setattr(candidate_lines._Traces, "__init__", counting_init)
    monkeypatch.setattr(candidate_lines._Traces, "made", counting_made)
    lazy = compute_topology(scene)
    assert counts["added"] > 100 and counts["made"] < 0.8 * counts["added"], counts  # 63 % here

    add = candidate_lines.LineSet.add

    def eager(self, *args):  # every line made as it is added, as before
        add(self, *args)
        self.chunks[-1].made()

    monkeypatch.setattr(candidate_lines.LineSet, "add", eager)
    assert_same_topology(lazy, compute_topology(scene))
