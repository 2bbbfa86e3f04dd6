"""The clipper's batched stages equal their one-receiver forms, bit for bit.

The clipper works on blocks of receivers (``workers.BLOCK``): shadows of every receiver of a
block under one source at once (``shadows_on_many``), the lit regions' snap-rounded
differences (``subtract_many``) and parts (``polygon_parts_many``), the whole receivers'
parts (``Polygons.prefetch_whole``) and the labels of the whole block (``label_many``).
Each is compared here with the one-receiver function it replaces (kept as the reference and
the fallback), on the data scenes, a generated site and fuzz scenes (piercing occluders,
holes); and whole topologies computed in blocks of 1, 7 and 256 receivers are the same.
"""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from test_topology_speed import _fuzz_scenes, _scenes, assert_same_topology

from jaxshade.scene.generators import site_scene_with_polygons
from jaxshade.topology import compute_topology
from jaxshade.topology import pipeline as pipeline_mod
from jaxshade.topology import workers as workers_mod
from jaxshade.topology.candidate_lines import joined
from jaxshade.topology.labels import LabelJob, label_many, polygon_parts, polygon_parts_many
from jaxshade.topology.prepared import prepare_polygons
from jaxshade.topology.shadow_polygons import shadows_on, shadows_on_many
from jaxshade.topology.snap import (
    grid_of,
    grids_of,
    on_grid,
    on_grid_many,
    subtract_many,
    subtract_on_grid,
)


def _cases(data_dir):
    scenes = [s for _, s in _scenes(data_dir)] + _fuzz_scenes(6, seed=11)
    return scenes + [site_scene_with_polygons(300, seed=3)]


def _same_geoms(a, b) -> bool:
    return len(a) == len(b) and all(shapely.to_wkb(x) == shapely.to_wkb(y)
                                    for x, y in zip(a, b, strict=True))


def _same_lines(a, b) -> bool:
    return (a.spec == b.spec
            and all(np.array_equal(x, y) for x, y in zip(a.arrays(), b.arrays(), strict=True)))


def _sources(cl):
    """(source, sides, candidates) of every light and the eye."""
    out = [(s, cl.side[k], cl.cands[k]) for k, s in enumerate(cl.srcs)]
    return out + [(cl.eye, cl.eye_side, cl.eye_cands)]


@pytest.fixture(scope="module")
def clippers(data_dir):
    out = []
    for s in _cases(data_dir):
        polys = prepare_polygons(s)
        out.append(pipeline_mod._clipper(s, polys, True, None))
    return out


def test_shadows_of_a_block_are_each_receivers_shadows(clippers):
    """Polygons (WKB) and candidate lines (arrays, specs, order) of every receiver under
    every light and the eye, in blocks of 13 receivers: those of ``shadows_on`` alone."""
    checked = 0
    for cl in clippers:
        pd = cl.pd
        for src, side, cands in _sources(cl):
            rows = [i for i in range(pd.n_polygons) if side[i] != 0]
            for lo in range(0, len(rows), 13):
                rr = rows[lo : lo + 13]
                got = shadows_on_many(pd, rr, [int(side[i]) for i in rr], src,
                                      [cands[i] for i in rr], cl.tol_h)  # fmt: skip
                for i, (polys, lines) in zip(rr, got, strict=True):
                    want = shadows_on(pd, i, int(side[i]), src, cands[i], cl.tol_h)
                    assert _same_geoms(polys, want[0]) and _same_lines(lines, want[1]), i
                    checked += bool(want[0])
    assert checked > 500  # most of them cast something


def test_batched_differences_parts_and_labels_are_one_receivers(clippers):
    """For every lit receiver with shadows: R - U shadows on its grid, its parts and its
    labels, made for all receivers of a scene at once, equal those made one at a time."""
    for cl in clippers:
        pd = cl.pd
        rows, polys, lines = [], [], []
        for k, src in enumerate(cl.srcs):
            for i in range(pd.n_polygons):
                if cl.side[k][i] > 0:
                    p, ln = shadows_on(pd, i, int(cl.side[k][i]), src, cl.cands[k][i], cl.tol_h)
                    rows.append(i)
                    polys.append(p)
                    lines.append(joined(cl.polys.receiver_lines(i), ln))
        g = np.array([grid_of(pd.own2d[i].bounds) for i in rows])
        own = [pd.own2d[i] for i in rows]
        regions = subtract_many(own, polys, g)
        one = [subtract_on_grid(r, p, gi) for r, p, gi in zip(own, polys, g, strict=True)]
        assert _same_geoms(regions, one)
        parts = polygon_parts_many(regions, g)
        assert all(_same_geoms(a, polygon_parts(r, gi))
                   for a, r, gi in zip(parts, one, g, strict=True))
        jobs = [LabelJob(p, ln, gi, f"receiver {i}")
                for p, ln, gi, i in zip(parts, lines, g, rows, strict=True)]
        together = label_many(jobs)
        for job, lab in zip(jobs, together, strict=True):
            alone = label_many([job])[0]
            assert [[[(v.planes, v.position, v.sin) for v in r] for r in p]
                    for p in lab] == [[[(v.planes, v.position, v.sin) for v in r]
                                       for r in p] for p in alone], job.where


def test_batched_grids_and_rounding_are_one_geometrys(clippers):
    for cl in clippers:
        pd = cl.pd
        b = shapely.bounds(np.asarray(pd.own2d, dtype=object))
        g = grids_of(b)
        assert g.tolist() == [grid_of(r.bounds) for r in pd.own2d]
        assert _same_geoms(on_grid_many(pd.own2d, g),
                           [on_grid([r], gi)[0] for r, gi in zip(pd.own2d, g, strict=True)])


def test_batched_receiver_frames_are_receiver_frame(clippers):
    """receiver_frames of many receivers (either side): each field of each frame is
    receiver_frame's, bit for bit."""
    import dataclasses

    from jaxshade.topology.project import receiver_frame, receiver_frames

    for cl in clippers:
        rows = list(range(cl.pd.n_polygons))
        sgns = [1 if i % 3 else -1 for i in rows]
        for a, b in zip(receiver_frames(cl.pd, rows, sgns),
                        [receiver_frame(cl.pd, i, s) for i, s in zip(rows, sgns, strict=True)],
                        strict=True):
            for f in dataclasses.fields(a):
                x, y = getattr(a, f.name), getattr(b, f.name)
                assert np.array_equal(x, y) and np.asarray(x).dtype == np.asarray(y).dtype


def test_clip_rects_keep_what_geos_clipping_gives():
    """clip_rects skips GEOS for geometries strictly inside their box (kept) or outside it
    (emptied): the same coordinates, in the same order, as clipping each box's geometries
    with GEOS (``clip_rect``), for polygons inside, outside, crossing and touching their
    boxes, either orientation, with holes."""
    from jaxshade.topology.clip import clip_rect, clip_rects

    rng = np.random.default_rng(11)
    geoms, boxes, starts = [], [], [0]
    for _ in range(60):
        x0, y0 = rng.uniform(-2, 2, 2)
        box = (x0, y0, x0 + rng.uniform(0.5, 3), y0 + rng.uniform(0.5, 3))
        for _ in range(int(rng.integers(0, 6))):
            c = rng.uniform(-3, 5, 2)
            r = rng.uniform(0.05, 1.5)
            t = np.sort(rng.uniform(0, 2 * np.pi, 5))[:: int(rng.choice([-1, 1]))]
            ring = c + r * np.c_[np.cos(t), np.sin(t)]
            hole = [c + 0.3 * r * np.c_[np.cos(t), np.sin(t)]] if rng.random() < 0.3 else []
            if rng.random() < 0.15:  # on the box's edge
                ring[:, 0] += box[0] - ring[:, 0].min()
                hole = []
            geoms.append(shapely.Polygon(ring, hole))
        boxes.append(box)
        starts.append(len(geoms))
    # touching the box's edge from inside: GEOS rewrites the ring (here reversed)
    geoms.append(shapely.Polygon([(0, 0.2), (0.5, 0.2), (0.5, 0.5), (0, 0.5)]))
    boxes.append((0.0, 0.0, 1.0, 1.0))
    starts.append(len(geoms))
    got = clip_rects(np.array(geoms, dtype=object), boxes, starts)
    n_kept = 0
    for r, box in enumerate(boxes):
        a, b = starts[r], starts[r + 1]
        want = clip_rect(np.array(geoms[a:b], dtype=object), box)
        for g, w, orig in zip(got[a:b], want, geoms[a:b], strict=True):
            n_kept += g is orig
            assert g.is_empty == w.is_empty
            if not w.is_empty:
                assert g.geom_type == w.geom_type and np.array_equal(
                    shapely.get_coordinates(g), shapely.get_coordinates(w))
    assert 0 < n_kept < len(geoms)


def test_grids_are_the_rounded_logarithm_of_the_diagonal():
    """grids_of reads round(log2 d) off d's exponent; it must be the scalar definition
    2^(round(log2 d) - GRID_BITS) everywhere, squares (log2 d rounds to exactly k + 0.5,
    round() to even) and diagonals within ulps of 2^(k + 1/2) included."""
    from jaxshade.topology.snap import GRID_BITS

    rng = np.random.default_rng(5)
    d = np.concatenate([
        np.exp(rng.uniform(-25.0, 25.0, 20000)),
        np.sqrt(0.5) * 2.0 ** np.arange(-40.0, 40.0)[:, None] * (1 + 1.1e-16 * np.arange(-6, 7)),
    ], axis=None)
    sq = 2.0 ** np.arange(-30.0, 30.0)
    x1 = np.concatenate([d, sq, 3.0 * sq])
    y1 = np.concatenate([np.zeros(d.size), sq, 3.0 * sq])
    b = np.column_stack([np.zeros(x1.size), np.zeros(x1.size), x1, y1])
    want = [2.0 ** (round(np.log2(float(np.hypot(x, y)))) - GRID_BITS)
            for x, y in zip(x1.tolist(), y1.tolist(), strict=True)]
    assert grids_of(b).tolist() == want
    assert [grid_of(r) for r in b[::97].tolist()] == want[::97]


@pytest.mark.parametrize("camera", [False, True])
def test_topology_does_not_depend_on_the_block_size(data_dir, monkeypatch, camera):
    """Blocks of 1 receiver (the one-receiver clipper), 7 and 256: the same topology."""
    scenes = [s for _, s in _scenes(data_dir)][:6] + [site_scene_with_polygons(300, seed=3)]
    want = [compute_topology(s, camera=camera) for s in scenes]
    for size in (1, 7):
        monkeypatch.setattr(workers_mod, "BLOCK", size)
        for s, w in zip(scenes, want, strict=True):
            assert_same_topology(compute_topology(s, camera=camera), w)


def _interned_one_at_a_time(specs, pd):
    """The table's definition, one spec at a time: rows (``plane_row``, compared as values:
    -0.0 equals 0.0) in order of first use, each row's first spec and its provenance
    (``SHARED_OBJ`` once specs of two objects name it)."""
    from jaxshade.topology.plane_table import plane_row, spec_object
    from jaxshade.topology.types import SHARED_OBJ

    rows, obj, first, index, by_row, by_spec = [], [], [], [], {}, {}
    for s in specs:
        if s in by_spec:  # a spec met before: its row, whatever its provenance says
            index.append(by_spec[s])
            continue
        row, ob = plane_row(s, pd), spec_object(s, pd)
        k = by_row.get(row)
        if k is None:
            k = by_row[row] = len(rows)
            rows.append(row)
            obj.append(ob)
            first.append(s)
        elif obj[k] != ob:
            obj[k] = SHARED_OBJ
        index.append(by_spec.setdefault(s, k))
    return index, rows, obj, first


def test_batched_plane_rows_and_interning_are_one_at_a_times(clippers):
    """Every spec of a topology's fragments interned in batches (``intern_many``, the rows
    made as arrays and compared as bytes) gives the table and indices of interning them one
    by one as values; a spec's row is ``plane_row``'s, bit for bit."""
    from jaxshade.topology.plane_table import PlaneTable, plane_row, plane_rows

    for cl in clippers[-3:]:
        frags = pipeline_mod.receiver_block(cl, 0, cl.pd.n_polygons)
        specs = [s for f in frags for r in f.rings for v in r for s in v.planes]
        assert plane_rows(specs, cl.pd) == [plane_row(s, cl.pd) for s in specs]
        index, rows, obj, first = _interned_one_at_a_time(specs, cl.pd)
        many = PlaneTable(cl.pd)
        half = len(specs) // 2  # two batches: the second meets rows the first made
        assert many.intern_many(specs[:half]) + many.intern_many(specs[half:]) == index
        assert many.rows == rows and many.obj == obj and many.specs == first


def test_planes_equal_but_for_the_sign_of_zero_are_one_row():
    """Rows are compared as numbers: a raw row with -0.0 where another has 0.0 names the
    same plane (bytes alone would make two), and the table keeps the first one's numbers.
    A raw spec equal to one met before (its provenance is no part of its identity) is that
    spec; a different spec of another object naming the row makes it shared."""
    from jaxshade.topology.candidate_lines import RawPlane
    from jaxshade.topology.plane_table import PlaneTable
    from jaxshade.topology.polygon_data import poly_data
    from jaxshade.topology.types import FIXED, SHARED_OBJ

    pd = poly_data(site_scene_with_polygons(30, seed=1))
    a = RawPlane(FIXED, -1, (0.0, -0.0, 1.0, 2.0), (0.0,) * 3, (0.0,) * 3, obj=3)
    b = RawPlane(FIXED, -1, (-0.0, 0.0, 1.0, 2.0), (0.0,) * 3, (0.0,) * 3, obj=4)
    c = RawPlane(FIXED, -1, (0.0, 0.0, 1.0, 2.5), (0.0,) * 3, (0.0,) * 3, obj=3)
    t = PlaneTable(pd)
    assert t.intern_many([a]) + t.intern_many([b, c, a]) == [0, 0, 1, 0]
    assert t.table().obj.tolist() == [3, 3]  # b is a (equal specs)
    d = RawPlane(FIXED, 2, (-0.0, -0.0, 1.0, 2.0), (0.0,) * 3, (0.0,) * 3, obj=4)  # light
    assert d != a and t.intern_many([d]) == [0]  # ... of a FIXED row is -1: the same row
    table = t.table()
    assert np.signbit(table.fixed[0, 1]) and not np.signbit(table.fixed[0, 0])
    assert table.obj.tolist() == [SHARED_OBJ, 3] and table.light.tolist() == [-1, -1]


def test_coplanar_candidates_keep_every_coincident_polygon():
    """The batched coplanar filter keeps what coplanar_below keeps: two coincident floors
    and a wall, the upper floor hiding nothing of the lower but itself hidden there."""
    from builders import make_scene, quad

    from jaxshade.topology.coplanar import coplanar_below, coplanar_below_many, coplanar_candidates

    a = quad((0, 0, 0), (4, 0, 0), (0, 4, 0))
    b = quad((1, 1, 0), (4, 0, 0), (0, 4, 0))  # coplanar, overlapping a
    c = quad((0, 0, 1e-3), (4, 0, 0), (0, 4, 0))  # parallel, off the plane
    scene = make_scene([[a], [b], [c]], [("point", (0.3, 0.2, 4.0), 9.0)], eye=(2, -6, 5),
                       target=(2, 2, 0))
    polys = prepare_polygons(scene)
    cl = pipeline_mod._clipper(scene, polys, True, None)
    pd = polys.pd
    rows = list(range(pd.n_polygons))
    kept = coplanar_candidates(pd, rows, [np.arange(pd.n_polygons)] * len(rows), cl.tol_h)
    assert 0 in kept[1].tolist() and 2 not in kept[1].tolist() + kept[0].tolist()
    many = coplanar_below_many(pd, rows, kept, cl.tol_h)
    for i in rows:
        full = coplanar_below(pd, i, np.arange(pd.n_polygons), cl.tol_h)
        for cut in (coplanar_below(pd, i, kept[i], cl.tol_h), many[i]):
            assert _same_geoms(full[0], cut[0]) and _same_lines(full[1], cut[1])
    assert len(many[1][0]) == 1


def test_batched_coplanar_footprints_are_one_receivers(clippers):
    """On every test scene (a site's subdivided walls have many coplanar neighbours), the
    footprints and lines of coplanar_below_many over the filtered candidates equal
    coplanar_below's over the plain ones."""
    from jaxshade.topology.coplanar import coplanar_below, coplanar_below_many, coplanar_candidates

    for cl in clippers:
        pd = cl.pd
        rows = [i for i in range(pd.n_polygons) if cl.eye_side[i] != 0]
        kept = coplanar_candidates(pd, rows, [cl.eye_cands[i] for i in rows], cl.tol_h)
        for i, got in zip(rows, coplanar_below_many(pd, rows, kept, cl.tol_h), strict=True):
            want = coplanar_below(pd, i, cl.eye_cands[i], cl.tol_h)
            assert _same_geoms(got[0], want[0]) and _same_lines(got[1], want[1]), i


def test_covered_receivers_have_no_parts_either_way(clippers):
    """Skipping the union of what covers a receiver wholly changes no parts: on every test
    scene, under every light and from the eye, the parts with ``covered_empty`` equal the
    exact ones, and the skip is taken (a site seen from above is mostly hidden)."""
    from jaxshade.topology.snap import covered_many

    skipped = 0
    for cl in clippers:
        pd = cl.pd
        for src, side, cands in _sources(cl):
            rows = [i for i in range(pd.n_polygons) if side[i] != 0]
            got = shadows_on_many(pd, rows, [int(side[i]) for i in rows], src,
                                  [cands[i] for i in rows], cl.tol_h)  # fmt: skip
            keep = [q for q, (p, _) in enumerate(got) if p]
            own = [pd.own2d[rows[q]] for q in keep]
            polys = [got[q][0] for q in keep]
            g = grids_of(shapely.bounds(np.asarray(own, dtype=object).reshape(-1)))
            fast = polygon_parts_many(subtract_many(own, polys, g, covered_empty=True), g)
            slow = polygon_parts_many(subtract_many(own, polys, g), g)
            assert all(_same_geoms(a, b) for a, b in zip(fast, slow, strict=True))
            R = on_grid_many(own, g)
            flat = [x for p in polys for x in p]
            S = on_grid_many(flat, np.repeat(g, [len(p) for p in polys]))
            off = np.r_[0, np.cumsum([len(p) for p in polys])]
            skipped += int(covered_many(R, S, off, g).sum()) if keep else 0
    assert skipped > 100


def test_covered_many_needs_the_whole_receiver_covered():
    """Two shadows sharing an edge cover a square exactly; one of them, or both with a gap
    of a hundredth, do not."""
    from jaxshade.topology.snap import covered_many

    R = np.array([shapely.box(0, 0, 1, 1)] * 3, dtype=object)
    left, right = shapely.box(-1, -1, 0.5, 2), shapely.box(0.5, -1, 2, 2)
    gap = shapely.box(0.51, -1, 2, 2)
    S = np.array([left, right, left, left, gap], dtype=object)
    off = np.array([0, 2, 3, 5])
    assert covered_many(R, S, off, np.full(3, 2.0**-32)).tolist() == [True, False, False]


def test_batched_polygon_planes_are_polygon_plane(data_dir):
    """The renderer's surface table takes every polygon's plane from ``polygon_planes``:
    bit for bit ``polygon_plane`` of each (data scenes, fuzz scenes, a site)."""
    from jaxshade.scene.model import polygon_plane, polygon_planes

    for s in _cases(data_dir):
        polys = [p for _, _, p, _ in s.flat_polygons()]
        n, o = polygon_planes(polys)
        for k, p in enumerate(polys):
            nk, ok = polygon_plane(p)
            assert np.array_equal(n[k], nk) and o[k] == ok, k


def test_ring_means_are_each_rings_mean(data_dir):
    """``scene.ring_means`` (the clipper's centroids, the renderer's plane offsets) is each
    ring's ``mean(axis=0)`` bit for bit: data and fuzz scenes, a site, and random rings of
    3-40 vertices far from the origin."""
    from jaxshade.scene.model import ring_means

    rng = np.random.default_rng(11)
    sets = [[p.vertices for _, _, p, _ in s.flat_polygons()] for s in _cases(data_dir)]
    sets.append([rng.normal(size=(k, 3)) * 10.0 ** rng.uniform(-3, 6) + 1e6 * rng.normal(size=3)
                 for k in rng.integers(3, 41, size=2000)])  # fmt: skip
    for rings in sets:
        got = ring_means(rings)
        for k, r in enumerate(rings):
            assert np.array_equal(got[k], r.mean(axis=0)), k


def test_grown_boxes_are_each_rows_grown_box(data_dir):
    """``clip.grown_boxes`` (the camera set-up's boxes of all receivers) is ``grown_box`` of
    each row bit for bit: every data scene's and a site's receiver bounds, two factors."""
    import shapely

    from jaxshade.topology.clip import grown_box, grown_boxes

    for s in _cases(data_dir):
        b = shapely.bounds(np.asarray(prepare_polygons(s).pd.own2d, dtype=object))
        for k in (0.1, 0.1 * 1.01):
            got = grown_boxes(b, k)
            for row, want in zip(got, (grown_box(bb, k) for bb in b), strict=True):
                assert tuple(row.tolist()) == tuple(float(x) for x in want)


def test_line_specs_are_a_sequence_made_when_read():
    """LineSet.spec keeps its chunks' spec sequences (EdgeSpecs make theirs when read): it
    indexes, iterates, slices and compares like the flat list of the same specs."""
    from jaxshade.topology.candidate_lines import EdgePlane, EdgeSpecs, SourceEdgePlane, Specs
    from jaxshade.topology.types import SHADOW

    lazy = EdgeSpecs(SHADOW, 2, np.array([7, 3, 9]))
    flat = [EdgePlane(0, 1), *[SourceEdgePlane(SHADOW, 2, e) for e in (7, 3, 9)], EdgePlane(0, 2)]
    s = Specs()
    for part in ([EdgePlane(0, 1)], lazy, [], [EdgePlane(0, 2)]):
        s.append_part(part)
    assert len(s) == 5 and list(s) == flat and s == flat and s[1:4] == flat[1:4]
    assert [s[k] for k in range(-5, 5)] == flat + flat
    assert type(s[2].edge) is int and hash(s[2]) == hash(flat[2])
    for k in (5, -6):
        with pytest.raises(IndexError):
            s[k]
    assert len(Specs()) == 0 and list(Specs()) == []


def test_directional_lights_in_one_pass_are_each_lights(data_dir, monkeypatch):
    """Every (receiver, light) pair of a block under several directional lights in one pass
    (``_block_light_shadows``, in passes of ``BATCH_PAIRS`` pairs): the same topology, bit
    for bit, as a pass per light; on the data scenes, a generated site and fuzz scenes, with
    one pass or many small ones."""
    from dataclasses import replace

    from jaxshade.scene.model import DirectionalLight

    rng = np.random.default_rng(5)
    dirs = rng.normal(size=(5, 3))
    dirs[:, 2] = -np.abs(dirs[:, 2]) - 0.3  # from above, some low
    lights = tuple(DirectionalLight(direction=v / np.linalg.norm(v), irradiance=1.0)
                   for v in dirs)
    scenes = [replace(s, lights=lights) for s in
              [s for _, s in _scenes(data_dir)][:4] + _fuzz_scenes(3, seed=7)
              + [site_scene_with_polygons(300, seed=3)]]
    batched = [compute_topology(s, camera=False) for s in scenes]
    with monkeypatch.context() as m:
        m.setattr(pipeline_mod, "BATCH_PAIRS", 7)  # many passes
        for s, b in zip(scenes, batched, strict=True):
            assert_same_topology(compute_topology(s, camera=False), b)
    monkeypatch.setattr(pipeline_mod, "_directional", lambda cl: False)  # a pass per light
    for s, b in zip(scenes, batched, strict=True):
        assert_same_topology(compute_topology(s, camera=False), b)
