"""Scene I/O: the bundled data scenes, exact round trips, bump tables, atomic writes."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from jaxshade.io.atomic import atomic_output, atomic_write_bytes, atomic_write_text
from jaxshade.scene import generators as gen
from jaxshade.scene.document import (
    dumps,
    load_scene,
    read_table,
    save_scene,
    scene_from_dict,
    scene_to_dict,
)
from jaxshade.scene.model import FORMAT, SceneError, newell_normal

DATA_SCENES = (
    "cube-on-floor.json",
    "two-lights.json",
    "three-lights.json",
    "four-lights.json",
    "site.json",
    "cyclic.json",
    "interpenetrating.json",
    "holes.json",
    "bump-plane.json",
    "bump-sphere.json",
    "penumbra.json",
)
# the demo's bump table is a pattern spec: loading it needs jaxshade.scene.patterns
ALL_SCENES = DATA_SCENES + ("demo.json",)


def _needs_patterns(name: str) -> None:
    if name == "demo.json":
        pytest.importorskip("jaxshade.scene.patterns")


def _mini_doc(**polygon) -> dict:
    """A one-polygon scene document (a unit square at z = 0 unless ``vertices`` is given)."""
    poly = {"vertices": [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]]}
    poly.update(polygon)
    return {
        "format": FORMAT,
        "name": "mini",
        "ambient": 0.1,
        "background": 0.0,
        "materials": {"m": {"albedo": [0.5, 0.5, 0.5]}},
        "objects": [{"name": "o", "material": "m", "polygons": [poly]}],
        "lights": [{"type": "point", "position": [0.5, 0.5, 3.0], "intensity": 1.0}],
        "camera": {
            "eye": [0.5, -3.0, 3.0],
            "target": [0.5, 0.5, 0.0],
            "up": [0.0, 0.0, 1.0],
            "fov_y_deg": 40.0,
            "width": 32,
            "height": 32,
        },
    }


# ---- data scenes ----------------------------------------------------------------------------


@pytest.mark.parametrize("name", ALL_SCENES)
def test_data_scene_loads_and_round_trips(name, data_dir, tmp_path):
    _needs_patterns(name)
    path = data_dir / name
    raw = path.read_bytes()
    scene = load_scene(path)
    # the document written back is the JSON that was read ...
    assert scene_to_dict(scene) == json.loads(raw)
    # ... byte for byte (the data files are in canonical form)
    assert dumps(scene_to_dict(scene)).encode() == raw
    # save -> load -> save gives identical bytes (relative bump paths still resolve from data/)
    out = tmp_path / name
    save_scene(scene, out)
    again = load_scene(out, base_dir=str(data_dir))
    out2 = tmp_path / ("again-" + name)
    save_scene(again, out2)
    assert out.read_bytes() == out2.read_bytes() == raw


def _camera_coords(scene, pts):
    c = scene.camera
    f = (c.target - c.eye) / np.linalg.norm(c.target - c.eye)
    r = np.cross(f, c.up)
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    q = pts - c.eye
    zc = q @ f
    F = (c.height / 2) / math.tan(math.radians(c.fov_y_deg) / 2)
    px = c.width / 2 + F * (q @ r) / zc
    py = c.height / 2 - F * (q @ u) / zc
    return zc, px, py


@pytest.mark.parametrize("name", ALL_SCENES)
def test_data_scene_camera_sees_everything(name, data_dir):
    _needs_patterns(name)
    scene = load_scene(data_dir / name)
    pts = np.concatenate([r for o in scene.objects for p in o.polygons for r in p.rings])
    zc, px, py = _camera_coords(scene, pts)
    near = 1e-4 * scene.diagonal
    assert (zc > near).all(), f"{name}: geometry behind the near plane"
    c = scene.camera
    assert ((px >= 0) & (px <= c.width) & (py >= 0) & (py <= c.height)).all(), (
        f"{name}: geometry outside the picture"
    )


GROUND = {"floor", "ground", "wall"}


@pytest.mark.parametrize("name", ALL_SCENES)
def test_data_scene_shadows_fall_on_the_ground_in_view(name, data_dir):
    """Every light casts the shadow of most occluder vertices onto the ground, inside the image:
    a necessary condition for visible shadows (computed here by ray casting to z = 0)."""
    _needs_patterns(name)
    scene = load_scene(data_dir / name)
    ground = [o for o in scene.objects if o.name in GROUND]
    assert len(ground) == 1
    g = np.concatenate([p.vertices for p in ground[0].polygons])
    assert np.allclose(g[:, 2], 0.0)
    lo, hi = g.min(axis=0), g.max(axis=0)
    occ = np.concatenate(
        [p.vertices for o in scene.objects if o.name not in GROUND for p in o.polygons]
    )
    occ = occ[occ[:, 2] > 1e-9]
    assert len(scene.lights) >= 1
    for k, light in enumerate(scene.lights):
        if light.type == "point":
            d = occ - light.position
        elif light.type == "area":  # from the emitter's centre
            d = occ - np.asarray(light.vertices).mean(axis=0)
        else:
            d = np.broadcast_to(light.direction, occ.shape)
        t = -occ[:, 2] / d[:, 2]
        assert (t > 0).all(), f"{name}: light {k} is below an occluder vertex"
        hit = occ + t[:, None] * d
        on = (
            (hit[:, 0] >= lo[0])
            & (hit[:, 0] <= hi[0])
            & (hit[:, 1] >= lo[1])
            & (hit[:, 1] <= hi[1])
        )
        _, px, py = _camera_coords(scene, hit)
        seen = on & (px >= 0) & (px <= scene.camera.width) & (py >= 0) & (py <= scene.camera.height)
        assert seen.mean() >= 0.5, f"{name}: light {k}: only {seen.mean():.0%} of shadows in view"


def test_data_scene_contents(data_dir):
    """The scenes are what data/README.md says (counts written by hand from the recipes)."""

    def counts(name):
        s = load_scene(data_dir / name)
        kinds = sorted(light.type for light in s.lights)
        return sum(len(o.polygons) for o in s.objects), kinds

    assert counts("cube-on-floor.json") == (7, ["point"])
    assert counts("two-lights.json")[1] == ["directional", "point"]
    assert counts("three-lights.json")[1] == ["directional", "point", "point"]
    assert counts("four-lights.json")[1] == ["directional", "directional", "point", "point"]
    n_site, kinds = counts("site.json")
    assert 500 <= n_site <= 2000 and kinds == ["directional"]
    assert counts("cyclic.json")[0] == 4
    assert counts("interpenetrating.json")[0] == 3
    holes = load_scene(data_dir / "holes.json")
    assert sum(len(p.holes) for o in holes.objects for p in o.polygons) == 2
    sphere = load_scene(data_dir / "bump-sphere.json")
    body = [o for o in sphere.objects if o.name == "sphere"][0]
    assert len(body.polygons) == 24 * (2 * 12 - 2)
    assert all(len(p.vertices) == 3 and p.normals is not None for p in body.polygons)
    assert sphere.materials[body.material].bump is not None
    plane = load_scene(data_dir / "bump-plane.json")
    assert plane.materials["bricks"].bump.source == "bumps/bricks.png"
    assert counts("penumbra.json") == (7, ["area"])


def test_demo_document_matches_data_file(data_dir):
    assert gen.demo_document() == json.loads((data_dir / "demo.json").read_text())


def test_demo_scene():
    pytest.importorskip("jaxshade.scene.patterns")
    s = gen.demo_scene()
    assert (s.camera.width, s.camera.height) == (256, 256)
    assert {lt.type for lt in s.lights} == {"point", "directional"}
    assert any(m.bump is not None for m in s.materials.values())
    plain = gen.demo_scene(bump=False)
    assert all(m.bump is None for m in plain.materials.values())


# ---- round trips ----------------------------------------------------------------------------

finite = st.floats(allow_nan=False, allow_infinity=False, min_value=-1e6, max_value=1e6)


@settings(max_examples=60, deadline=None)
@given(st.lists(finite, min_size=3, max_size=3), finite)
def test_floats_round_trip_exactly(offset, ambient_bits):
    """Any float64 coordinate survives save/load exactly (repr formatting)."""
    off = np.array(offset)
    doc = _mini_doc()
    doc["objects"][0]["polygons"][0]["vertices"] = (
        np.array(doc["objects"][0]["polygons"][0]["vertices"]) * 0.1 + off
    ).tolist()
    doc["ambient"] = abs(ambient_bits)
    s1 = scene_from_dict(doc)
    s2 = scene_from_dict(json.loads(dumps(scene_to_dict(s1))))
    assert np.array_equal(s1.objects[0].polygons[0].vertices, s2.objects[0].polygons[0].vertices)
    assert s1.ambient == s2.ambient


def test_defaults_are_omitted_and_optional_fields_kept():
    doc = _mini_doc(
        uv=[[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]],
        normals=[[0.0, 0.0, 1.0]] * 4,
        two_sided=True,
    )
    doc["materials"]["m"].update(specular=0.0, shininess=1.0)
    out = scene_to_dict(scene_from_dict(doc))
    assert "specular" not in out["materials"]["m"] and "shininess" not in out["materials"]["m"]
    p = out["objects"][0]["polygons"][0]
    assert p["two_sided"] is True and p["normals"] == [[0.0, 0.0, 1.0]] * 4
    assert p["uv"] == doc["objects"][0]["polygons"][0]["uv"]
    assert "holes" not in p and "lit" not in p


def test_lit_field_round_trips():
    lit = [
        {
            "light": 0,
            "polygons": [{"vertices": [[0.0, 0.0, 0.0], [0.5, 0.0, 0.0], [0.5, 1.0, 0.0]]}],
        }
    ]
    doc = _mini_doc(lit=lit)
    s = scene_from_dict(doc)
    region = s.objects[0].polygons[0].lit[0]
    assert region.light == 0 and region.polygons[0][1] == ()
    assert scene_to_dict(s)["objects"][0]["polygons"][0]["lit"] == lit
    # an empty list (fully in shadow) survives too
    doc = _mini_doc(lit=[{"light": 0, "polygons": []}])
    assert scene_to_dict(scene_from_dict(doc))["objects"][0]["polygons"][0]["lit"] == [
        {"light": 0, "polygons": []}
    ]


def test_holes_normalised_clockwise_with_uv_aligned():
    square = [[0.0, 0.0, 0.0], [4.0, 0.0, 0.0], [4.0, 4.0, 0.0], [0.0, 4.0, 0.0]]
    ccw_hole = [[1.0, 1.0, 0.0], [2.0, 1.0, 0.0], [2.0, 2.0, 0.0], [1.0, 2.0, 0.0]]
    uv = [[x / 4, y / 4] for x, y, _ in square]
    hole_uv = [[x / 4, y / 4] for x, y, _ in ccw_hole]
    s = scene_from_dict(_mini_doc(vertices=square, holes=[ccw_hole], uv=uv, holes_uv=[hole_uv]))
    p = s.objects[0].polygons[0]
    h, huv = p.holes[0], p.holes_uv[0]
    assert newell_normal(h) @ newell_normal(p.vertices) < 0  # clockwise seen from the front
    assert sorted(map(tuple, h.tolist())) == sorted(map(tuple, ccw_hole))
    # each hole vertex keeps its own uv
    np.testing.assert_array_equal(huv, h[:, :2] / 4)
    # an already clockwise hole is left as it is
    cw = ccw_hole[::-1]
    p2 = scene_from_dict(_mini_doc(vertices=square, holes=[cw])).objects[0].polygons[0]
    np.testing.assert_array_equal(p2.holes[0], np.array(cw))


# ---- bump tables ----------------------------------------------------------------------------


def _bump_doc(table) -> dict:
    doc = _mini_doc(uv=[[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    doc["materials"]["m"]["bump"] = {
        "table": table,
        "repeat": [2, 3],
        "scale": 0.1,
        "mode": "blinn",
    }
    return doc


def test_png_tables_8_and_16_bit(tmp_path):
    from skimage import io as skio

    img8 = np.array([[0, 255, 51], [102, 0, 255]], dtype=np.uint8)
    img16 = np.array([[0, 65535], [13107, 65535]], dtype=np.uint16)
    skio.imsave(tmp_path / "t8.png", img8, check_contrast=False)
    skio.imsave(tmp_path / "t16.png", img16, check_contrast=False)
    b8 = scene_from_dict(_bump_doc("t8.png"), base_dir=str(tmp_path)).materials["m"].bump
    np.testing.assert_allclose(b8.table, [[0, 1, 0.2], [0.4, 0, 1]], rtol=0, atol=1e-15)
    assert b8.repeat == (2.0, 3.0) and b8.scale == 0.1 and b8.mode == "blinn"
    # relative to the scene file when loading from disk
    path = tmp_path / "scene.json"
    path.write_text(json.dumps(_bump_doc("t16.png")))
    b16 = load_scene(path).materials["m"].bump
    np.testing.assert_allclose(b16.table, [[0, 1], [0.2, 1]], rtol=0, atol=1e-15)
    assert scene_to_dict(load_scene(path))["materials"]["m"]["bump"]["table"] == "t16.png"


def test_png_table_rgb_rejected_unless_gray(tmp_path):
    from skimage import io as skio

    gray = np.zeros((2, 2, 3), dtype=np.uint8)
    gray[0, 0] = 255
    skio.imsave(tmp_path / "gray.png", gray, check_contrast=False)
    t = read_table("gray.png", base_dir=str(tmp_path))
    np.testing.assert_array_equal(t, [[1.0, 0.0], [0.0, 0.0]])
    colour = gray.copy()
    colour[1, 1] = (255, 0, 0)
    skio.imsave(tmp_path / "colour.png", colour, check_contrast=False)
    with pytest.raises(SceneError, match="not grayscale"):
        read_table("colour.png", base_dir=str(tmp_path))


def test_inline_table_and_source_kept():
    rows = [[0, 0.5, 1], [1, 0.5, 0]]
    s = scene_from_dict(_bump_doc(rows))
    b = s.materials["m"].bump
    np.testing.assert_array_equal(b.table, np.array(rows, dtype=float))
    assert b.source == rows
    assert scene_to_dict(s)["materials"]["m"]["bump"]["table"] == rows


def test_pattern_table_delegates_and_wraps_errors():
    patterns = pytest.importorskip("jaxshade.scene.patterns")
    spec = {"pattern": "bricks"}
    b = scene_from_dict(_bump_doc(spec)).materials["m"].bump
    np.testing.assert_array_equal(b.table, patterns.from_spec(dict(spec)))
    assert b.source == spec
    with pytest.raises(SceneError, match="material 'm' bump: bad pattern 'no-such-pattern'"):
        scene_from_dict(_bump_doc({"pattern": "no-such-pattern"}))


# ---- reading failures -----------------------------------------------------------------------


def test_missing_file_names_the_file(tmp_path):
    path = tmp_path / "nope.json"
    with pytest.raises(SceneError, match=r"nope\.json: cannot read the file"):
        load_scene(path)


def test_directory_is_not_a_scene(tmp_path):
    with pytest.raises(SceneError, match="cannot read the file"):
        load_scene(tmp_path)


def test_non_dict_document():
    with pytest.raises(SceneError, match="<dict>: not a scene"):
        scene_from_dict([1, 2])


def test_vertex_cap_rejects_before_reading_coordinates():
    # 1,000,001 references to one list: cheap to build; the cap must trip on the count
    doc = _mini_doc(vertices=[[0.0, 0.0, 0.0]] * 1_000_001)
    with pytest.raises(SceneError, match="too many vertices: more than 1000000"):
        scene_from_dict(doc)


# ---- atomic writes --------------------------------------------------------------------------


def test_atomic_output_replaces_on_success(tmp_path):
    target = tmp_path / "out.png"
    target.write_bytes(b"old")
    with atomic_output(target) as tmp:
        assert tmp.parent == tmp_path and tmp.suffix == ".png" and tmp != target
        tmp.write_bytes(b"new")
        assert target.read_bytes() == b"old"  # not visible before the block ends
    assert target.read_bytes() == b"new"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.png"]
    mode = os.stat(target).st_mode & 0o777
    umask = os.umask(0)
    os.umask(umask)
    assert mode == 0o666 & ~umask


def test_atomic_output_keeps_old_file_on_failure(tmp_path):
    target = tmp_path / "out.json"
    target.write_text("old")
    with pytest.raises(RuntimeError, match="boom"):
        with atomic_output(target) as tmp:
            tmp.write_text("half")
            raise RuntimeError("boom")
    assert target.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.json"]


def test_atomic_write_helpers(tmp_path):
    atomic_write_bytes(tmp_path / "a.bin", b"\x00\x01")
    atomic_write_text(tmp_path / "b.txt", "héllo\n")
    assert (tmp_path / "a.bin").read_bytes() == b"\x00\x01"
    assert (tmp_path / "b.txt").read_bytes() == "héllo\n".encode()


def test_save_scene_failure_keeps_existing_file(tmp_path, data_dir):
    target = tmp_path / "s.json"
    target.write_text("keep me")
    scene = load_scene(data_dir / "cube-on-floor.json")
    bad = scene_to_dict(scene)
    bad["ambient"] = float("nan")  # the writer refuses non-finite numbers
    with pytest.raises(ValueError, match="non-finite"):
        save_scene(bad, target)
    assert target.read_text() == "keep me"
    assert [p.name for p in Path(tmp_path).iterdir()] == ["s.json"]


def test_the_first_flaw_is_reported_when_finiteness_is_checked_in_one_pass(data_dir):
    """The document pass checks the points' finiteness for all lists at once, after their
    shapes and types: the reported flaw is still the first in document order — a NaN
    vertex of polygon 0 before a missing field of polygon 1, a missing field of polygon 0
    before a NaN of polygon 1, a string component after an earlier polygon's infinity."""
    base = json.loads((data_dir / "cube-on-floor.json").read_text())

    def first(*edits):
        d = json.loads(json.dumps(base))
        polys = [p for o in d["objects"] for p in o["polygons"]]
        for k, path, value in edits:
            if value is None:
                del polys[k][path]
            else:
                polys[k]["vertices"][path[0]][path[1]] = value
        with pytest.raises(SceneError) as e:
            scene_from_dict(d)
        return str(e.value)

    names = [f"object {o['name']!r} polygon {i}" for o in base["objects"]
             for i in range(len(o["polygons"]))]
    got = first((0, (1, 2), math.nan), (1, "vertices", None))
    assert names[0] in got and "vertex 1 component 2 is nan, not finite" in got
    got = first((0, "vertices", None), (1, (0, 0), math.inf))
    assert names[0] in got and "missing required field 'vertices'" in got
    got = first((1, (2, 1), math.inf), (3, (0, 0), "x"))
    assert names[1] in got and "vertex 2 component 1 is inf, not finite" in got
    got = first((2, (0, 1), 10**400))
    assert names[2] in got and "vertex 0 component 1 is 1000" in got and "not finite" in got
