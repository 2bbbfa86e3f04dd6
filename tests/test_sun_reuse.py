"""Topologies reused across suns (jaxshade/sun/_reuse.py, topology/arrangement.py).

Every expected value is the clipper run on each sun by itself (``chunk_fractions`` of a
study that does not reuse, eight suns per call, as before reuse existed): the reuse path must
give the same fractions to 1e-12, over whole years of suns, on buildings with windows,
overhangs, fins and neighbours, on the data scenes and on random scenes.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from jaxshade.scene.document import load_scene
from jaxshade.scene.model import DirectionalLight
from jaxshade.sun import chunk_fractions, study_scene, sun_directions
from jaxshade.sun._chunk import _cached, _polygons
from jaxshade.sun._reuse import reused_fractions
from jaxshade.topology import compute_shadows, lit_areas
from jaxshade.topology.arrangement import receiver_side, signatures
from jaxshade.topology.polygon_data import poly_data

ROOT = Path(__file__).resolve().parents[1]
IDF = ROOT / "tests" / "idf"  # world.json, two_zones.json: `jaxshade import-idf` of the .idf
GOLDEN = dict(lat=39.74, lon=-105.18)


def _suns(freq: str = "60min", every_day: int = 1, lat=GOLDEN["lat"], lon=GOLDEN["lon"],
          tz="America/Denver") -> np.ndarray:
    """A year's suns above the horizon, by time of day then date (as a reusing study takes
    them), every ``every_day``-th day."""
    grid = pd.date_range("2025-01-01", "2026-01-01", freq=freq, inclusive="left", tz=tz)
    grid = grid[(grid.day_of_year - 1) % every_day == 0]
    d, up = sun_directions(grid, lat, lon)
    t = grid[up]
    order = np.lexsort((np.arange(int(up.sum())), t.hour * 60 + t.minute))
    return np.ascontiguousarray(d[up][order])


def _per_sun(scene, d: np.ndarray) -> np.ndarray:
    st = study_scene(scene)  # no reuse: the clipper on every sun
    return np.concatenate([chunk_fractions(st, d[a : a + 8]) for a in range(0, len(d), 8)],
                          axis=1)


def _reused(scene, d: np.ndarray, chunk: int = 512):
    st = _cached(study_scene(scene, reuse=True))
    parts, stats = [], []
    for a in range(0, len(d), chunk):
        fr, s = reused_fractions(st, _polygons(st), d[a : a + chunk])
        parts.append(fr)
        stats.append(s)
    return np.concatenate(parts, axis=1), stats


@pytest.mark.parametrize("model, every_day", [("world", 5), ("two_zones", 15)])
def test_reuse_equals_the_clipper_on_every_sun_of_a_year(model, every_day):
    scene = load_scene(IDF / f"{model}.json")
    d = _suns(every_day=every_day)
    want = _per_sun(scene, d)
    got, stats = _reused(scene, d)
    assert np.max(np.abs(got - want)) <= 1e-12
    partial = (want > 1e-6) & (want < 1 - 1e-6)
    assert partial.sum() > 500  # the year has shadows on these buildings, not just 0 and 1
    # and most receivers' fractions came from another sun's labels (else this proves little)
    borrowed = sum(s.borrowed_pairs for s in stats)
    assert borrowed > 0.5 * sum(s.reused_pairs + s.direct_pairs for s in stats)


@pytest.mark.slow
@pytest.mark.parametrize("model, freq", [("world", "60min"), ("two_zones", "60min"),
                                         ("world", "10min")])
def test_reuse_equals_the_clipper_over_whole_years(model, freq):
    scene = load_scene(IDF / f"{model}.json")
    d = _suns(freq=freq, every_day=1 if freq == "60min" else 5)
    got, _ = _reused(scene, d)
    assert np.max(np.abs(got - _per_sun(scene, d))) <= 1e-12


@pytest.mark.parametrize("name", ["demo.json", "holes.json", "cube-on-floor.json"])
def test_reuse_on_the_data_scenes(name):
    scene = load_scene(ROOT / "data" / name)
    d = _suns(every_day=9, lat=48.86, lon=2.35, tz="Europe/Paris")
    got, _ = _reused(scene, d, chunk=64)
    assert np.max(np.abs(got - _per_sun(scene, d))) <= 1e-12


def test_reuse_on_random_scenes():
    from jaxshade.scene.document import scene_from_dict
    from jaxshade.testing.fuzz.draw import RngDraw
    from jaxshade.testing.fuzz.scenes import GENERATORS, gen_piercing

    rng = np.random.default_rng(7)
    d = _suns(every_day=45)
    checked = 0
    gens = [*GENERATORS.values(), gen_piercing]  # boxes, quads, concave with holes, piercing
    for k in range(8):
        gen = gens[k % len(gens)]
        scene = scene_from_dict(gen(RngDraw(rng)))
        got, _ = _reused(scene, d, chunk=48)
        assert np.max(np.abs(got - _per_sun(scene, d))) <= 1e-12, k
        checked += 1
    assert checked == 8


def _box_over_floor():
    from jaxshade.scene.document import scene_from_dict

    square = [[-1, -1], [1, -1], [1, 1], [-1, 1]]
    floor = {"name": "floor", "material": "m",
             "polygons": [{"vertices": [[2 * x, 2 * y, 0] for x, y in square]}]}
    slab = {"name": "slab", "material": "m",
            "polygons": [{"vertices": [[x / 2, y / 2, 1] for x, y in square],
                          "two_sided": True}]}
    return scene_from_dict({
        "format": "jaxshade.scene/1", "name": "slab-over-floor", "ambient": 0.1,
        "background": 0.0,
        "materials": {"m": {"albedo": [0.8, 0.8, 0.8]}}, "objects": [floor, slab],
        "lights": [{"type": "directional", "direction": [0, 0, -1], "irradiance": 1.0}],
        "camera": {"eye": [0, -6, 4], "target": [0, 0, 0], "up": [0, 0, 1], "fov_y_deg": 40.0,
                   "width": 16, "height": 16}})


def _slab(name: str, cx: float, cy: float, hx: float, hy: float, z: float) -> dict:
    return {"name": name, "material": "m", "polygons": [{"two_sided": True, "vertices": [
        [cx - hx, cy - hy, z], [cx + hx, cy - hy, z], [cx + hx, cy + hy, z],
        [cx - hx, cy + hy, z]]}]}


def test_shadows_crossing_inside_another_shadow_do_not_split_the_signature():
    """Two small slabs under a big one: their shadows stay inside the big slab's on the
    floor, and start crossing each other at a sun between these (the shift 1.0 per unit of
    height); the lit region (the floor less the big shadow) keeps its topology, so every sun
    has one signature, and the lit area is the closed form's."""
    from jaxshade.scene.document import scene_from_dict

    scene = scene_from_dict({
        "format": "jaxshade.scene/1", "name": "covered-crossings", "ambient": 0.1,
        "background": 0.0, "materials": {"m": {"albedo": [0.8, 0.8, 0.8]}},
        "objects": [_slab("floor", 0, 0, 4, 4, 0), _slab("big", 0, 0, 1.3, 1.3, 1.0),
                    _slab("b", 0, 0, 0.2, 0.2, 0.5), _slab("c", 0.35, 0.3, 0.3, 0.2, 0.25)],
        "lights": [{"type": "directional", "direction": [0, 0, -1], "irradiance": 1.0}],
        "camera": {"eye": [0, -9, 6], "target": [0, 0, 0], "up": [0, 0, 1], "fov_y_deg": 40.0,
                   "width": 16, "height": 16}})
    pd = poly_data(scene)
    rs = receiver_side(pd, 0, 1, 1e-9 * pd.diag)
    d = np.stack([_tilted(0.5 + t) for t in (0.5, 0.7, 0.9, 1.1, 1.3, 1.5)])
    ids, amb = signatures(rs, d)
    assert not amb.any() and np.all(ids == ids[0])
    got, stats = _reused(scene, d, chunk=d.shape[0])
    assert np.max(np.abs(got[0] - (64.0 - 2.6 ** 2) / 64.0)) <= 1e-14
    assert np.max(np.abs(got - _per_sun(scene, d))) <= 1e-12


def test_a_receiver_lit_whole_or_dark_needs_no_clipper():
    """A small tile on the floor under a big slab: under steep suns the slab's shadow holds
    the tile's box (DARK, fraction 0), under a low sun from the side it misses it (WHOLE,
    fraction 1); in between the shadow's edge crosses it (a signature). The reuse path runs
    the clipper on no sun for which the tile is whole or dark, and gives the clipper's
    fractions; a receiver whose signature would cost too much gets DARK and WHOLE too."""
    from jaxshade.scene.document import scene_from_dict
    from jaxshade.sun import _reuse
    from jaxshade.topology.arrangement import DARK, WHOLE, plain_suns

    scene = scene_from_dict({
        "format": "jaxshade.scene/1", "name": "tile-under-slab", "ambient": 0.1,
        "background": 0.0, "materials": {"m": {"albedo": [0.8, 0.8, 0.8]}},
        "objects": [_slab("tile", 0, 0, 0.25, 0.25, 0), _slab("big", 0, 0, 1.0, 1.0, 1.0)],
        "lights": [{"type": "directional", "direction": [0, 0, -1], "irradiance": 1.0}],
        "camera": {"eye": [0, -9, 6], "target": [0, 0, 0], "up": [0, 0, 1], "fov_y_deg": 40.0,
                   "width": 16, "height": 16}})
    pd_ = poly_data(scene)
    rs = receiver_side(pd_, 0, 1, 1e-9 * pd_.diag)
    # the slab's shadow shifted by x - 0.5 along +x: its -x edge at x - 1.5 on the floor
    d = np.stack([_tilted(x) for x in (0.5, 0.9, 1.5, 1.6, 2.5, 3.0)])
    ids, amb = signatures(rs, d)
    assert not amb.any()
    assert list(ids[:2]) == [DARK, DARK] and ids[2] >= 0 and ids[3] >= 0
    assert list(ids[4:]) == [WHOLE, WHOLE]
    np.testing.assert_array_equal(plain_suns(rs, d), np.where(ids >= 0, -1, ids))
    want = _per_sun(scene, d)
    np.testing.assert_array_equal(want[0, [0, 1, 4, 5]], [0.0, 0.0, 1.0, 1.0])
    got, stats = _reused(scene, d, chunk=d.shape[0])
    assert np.max(np.abs(got - want)) <= 1e-12
    assert stats[0].clipper_suns == 1  # one sun for the crossing signatures, none for the rest
    # the same receiver left to the clipper (as one with too many caster edges): its dark and
    # whole suns still need none
    old = _reuse.MAX_SEGMENTS
    try:
        _reuse.MAX_SEGMENTS = 0
        got, stats = _reused(scene, d, chunk=d.shape[0])
    finally:
        _reuse.MAX_SEGMENTS = old
    assert np.max(np.abs(got - want)) <= 1e-12
    assert stats[0].clipper_suns == 2 and stats[0].direct_pairs == 2


def test_an_imported_zone_with_its_window_is_a_closed_solid():
    """``import_idf`` gives holes clockwise seen from the front, as a scene file's are, so a
    window and its wall's hole run their edges opposite ways and the zone is one solid
    (whose faces turned to the sun the signature leaves out); the overhang and fins are not."""
    from jaxshade.sun.energyplus import import_idf
    from jaxshade.topology.solids import closed_solids

    scene = import_idf(IDF / "world.idf")
    solid = closed_solids(poly_data(scene)).solid
    of = {o.name: int(solid[k]) for k, o in enumerate(scene.objects)}
    room = {of[n] for n in ("ROOM-ROOF", "ROOM-E", "ROOM-N", "ROOM-S", "ROOM-W",
                            "ROOM-FLOOR", "ROOM-S-WIN")}
    block = {of[n] for n in ("BLOCK-E", "BLOCK-N", "BLOCK-ROOF", "BLOCK-S", "BLOCK-W")}
    assert len(room) == 1 and len(block) == 1 and room != block and -1 not in room | block
    assert {of["ROOM-S-OVH"], of["ROOM-S-FIN Left"], of["ROOM-S-FIN Right"]} == {-1}


def _tilted(x: float) -> np.ndarray:
    """A sun that puts the slab's shadow's +x edge at x on the floor (slab 1 up, 0.5 wide)."""
    v = np.array([x - 0.5, 0.0, -1.0])
    return v / np.linalg.norm(v)


def test_signatures_split_at_a_topology_event_and_flag_its_neighbourhood():
    scene = _box_over_floor()
    pd = poly_data(scene)
    rs = receiver_side(pd, 0, 1, 1e-9 * pd.diag)
    # the shadow's +x edge at x = 1.5, 1.9 (inside the floor), 2.1, 2.5 (past its edge x = 2)
    d = np.stack([_tilted(x) for x in (1.5, 1.9, 2.1, 2.5)])
    ids, amb = signatures(rs, d)
    assert not amb.any()
    assert ids[0] == ids[1] and ids[2] == ids[3] and ids[1] != ids[2]
    # a shadow edge 1e-9 of the diagonal from the floor's edge: ambiguous (the clipper decides)
    near = np.stack([_tilted(2.0 + 1e-9 * pd.diag), _tilted(2.0 - 2e-9 * pd.diag)])
    _, amb = signatures(rs, near)
    assert amb.all()


def test_each_signature_gives_the_clipper_s_lit_area():
    scene = _box_over_floor()
    xs = np.linspace(1.0, 2.9, 39)
    d = np.stack([_tilted(x) for x in xs])
    got, _ = _reused(scene, d, chunk=39)
    # the floor's lit area in closed form: 16 minus the part of the 1 × 1 shadow on it
    shift = xs - 0.5  # the shadow's centre
    on_floor = np.clip(2.0 - (shift - 0.5), 0.0, 1.0)
    assert np.max(np.abs(got[0] - (16.0 - on_floor) / 16.0)) <= 1e-14


def test_wanted_pairs_are_the_full_runs():
    scene = load_scene(IDF / "two_zones.json")
    d = _suns(every_day=60)[:12]
    lit = replace(scene, lights=tuple(DirectionalLight(direction=v, irradiance=1.0) for v in d))
    full = lit_areas(lit, compute_shadows(lit))
    wanted = np.random.default_rng(3).random(full.shape) < 0.3
    part = lit_areas(lit, compute_shadows(lit, wanted=wanted))
    assert np.array_equal(part[wanted], full[wanted])
    assert np.all(part[~wanted] == 0.0)
    with pytest.raises(ValueError, match="shape"):
        compute_shadows(lit, wanted=wanted[:, :3])
