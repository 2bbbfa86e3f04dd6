"""Validation: the catalogue of malformed scenes, generators, random valid and corrupted scenes."""

from __future__ import annotations

import copy
import dataclasses
import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from jaxshade.scene import generators as gen
from jaxshade.scene.document import scene_from_dict
from jaxshade.scene.model import FORMAT, SceneError, newell_normal
from jaxshade.scene.validate import validate_scene

# ---- the catalogue --------------------------------------------------------------------------


def _catalogue(bad_scenes_dir):
    return json.loads((bad_scenes_dir / "catalogue.json").read_text())


def _catalogue_names():
    from pathlib import Path

    here = Path(__file__).resolve().parent / "bad_scenes"
    return sorted(json.loads((here / "catalogue.json").read_text()))


def test_catalogue_is_large_and_complete(bad_scenes_dir):
    cat = _catalogue(bad_scenes_dir)
    assert len(cat) >= 25
    for name in cat:
        assert (bad_scenes_dir / name).is_file(), name


def test_catalogue_base_is_valid(bad_scenes_dir):
    from jaxshade.scene.document import load_scene

    load_scene(bad_scenes_dir / "base.json")


@pytest.mark.parametrize("name", _catalogue_names())
def test_bad_scene_message(name, bad_scenes_dir):
    from jaxshade.scene.document import load_scene

    fragment = _catalogue(bad_scenes_dir)[name]
    path = str(bad_scenes_dir / name)
    with pytest.raises(SceneError) as info:
        load_scene(path)
    msg = str(info.value)
    assert msg.startswith(path + ": "), msg  # names the file
    assert "\n" not in msg
    assert fragment in msg, f"{name}: expected {fragment!r} in {msg!r}"


# ---- generators -----------------------------------------------------------------------------


def test_box_is_closed_and_outward():
    c = np.array([1.0, -2.0, 0.5])
    obj = gen.box(c, (2.0, 1.0, 3.0), subdivide=2)
    assert len(obj.polygons) == 6 * 4
    edges = {}
    area = 0.0
    for p in obj.polygons:
        n = newell_normal(p.vertices)
        area += np.linalg.norm(n) / 2
        assert n @ (p.vertices.mean(axis=0) - c) > 0  # outward
        for a, b in zip(p.vertices, np.roll(p.vertices, -1, axis=0), strict=True):
            key = (tuple(a), tuple(b))
            edges[key] = edges.get(key, 0) + 1
    # closed and consistently oriented: every directed edge is matched by its reverse
    for a, b in edges:
        assert edges.get((b, a), 0) == edges[(a, b)] == 1
    assert area == pytest.approx(2 * (2 * 1 + 2 * 3 + 1 * 3))
    assert len(gen.box(c, 1.0, bottom=False).polygons) == 5


def test_uv_sphere():
    obj = gen.uv_sphere((0.0, 0.0, 2.0), 1.5, 10, 6)
    assert len(obj.polygons) == 10 * (2 * 6 - 2)
    area = 0.0
    for p in obj.polygons:
        n = newell_normal(p.vertices)
        area += np.linalg.norm(n) / 2
        centre = np.array([0.0, 0.0, 2.0])
        assert n @ (p.vertices.mean(axis=0) - centre) > 0
        radial = (p.vertices - centre) / 1.5
        np.testing.assert_allclose(p.normals, radial, atol=1e-12)
        np.testing.assert_allclose(np.linalg.norm(p.vertices - centre, axis=1), 1.5)
    # an inscribed polyhedron: a little less than the sphere's area 4 pi r^2
    assert 0.85 * 4 * math.pi * 1.5**2 < area < 4 * math.pi * 1.5**2
    mats = {"sphere": gen.material((1, 1, 1)), "floor": gen.material((1, 1, 1))}
    gen.make_scene("s", [obj, gen.floor()], mats, [])  # validates (uv affine on every triangle)


@pytest.mark.parametrize("n_buildings, subdivide", [(1, 1), (7, 1), (12, 3)])
def test_site_polygon_count_formula(n_buildings, subdivide):
    s = gen.site_scene(n_buildings, seed=3, subdivide=subdivide)
    assert sum(len(o.polygons) for o in s.objects) == 1 + 5 * subdivide**2 * n_buildings
    assert len(s.objects) == 1 + n_buildings
    assert [lt.type for lt in s.lights] == ["directional"]


def test_site_is_seeded():
    from jaxshade.scene.document import scene_to_dict

    a, b = gen.site_scene(9, seed=1), gen.site_scene(9, seed=1)
    assert scene_to_dict(a) == scene_to_dict(b)
    assert scene_to_dict(gen.site_scene(9, seed=2)) != scene_to_dict(a)


@pytest.mark.parametrize("n, expected", [(100, 101), (1000, 1001), (10_000, 10_001)])
def test_site_with_polygons(n, expected):
    s = gen.site_scene_with_polygons(n, seed=0)
    assert sum(len(o.polygons) for o in s.objects) == expected


def test_generated_scene_validation_catches_bad_values():
    s = gen.site_scene(2)
    bad = dataclasses.replace(s, materials={**s.materials, "ground": gen.material((1.5, 0.5, 0.5))})
    with pytest.raises(SceneError, match=r"<scene>: material 'ground': albedo \[1.5, 0.5, 0.5\]"):
        validate_scene(bad)
    cam = dataclasses.replace(s.camera, width=0)
    with pytest.raises(SceneError, match="width must be a positive integer"):
        validate_scene(dataclasses.replace(s, camera=cam), source="x.json")


def test_built_scene_nan_vertex_located():
    s = gen.site_scene(2)
    obj = s.objects[2]
    v = obj.polygons[1].vertices.copy()
    v[3, 2] = np.nan
    polys = (obj.polygons[0], dataclasses.replace(obj.polygons[1], vertices=v), *obj.polygons[2:])
    bad = dataclasses.replace(s, objects=(*s.objects[:2], dataclasses.replace(obj, polygons=polys)))
    with pytest.raises(
        SceneError, match="object 'building-1' polygon 1: vertex 3 component 2 is nan, not finite"
    ):
        validate_scene(bad)


def test_generator_argument_errors():
    with pytest.raises(ValueError, match="size"):
        gen.box((0, 0, 0), -1.0)
    with pytest.raises(ValueError, match="n_buildings"):
        gen.site_scene(0)
    with pytest.raises(ValueError, match="n_lon"):
        gen.uv_sphere(n_lon=2)


# ---- random valid polygons ------------------------------------------------------------------


def _rotation(q):
    q = np.asarray(q, dtype=np.float64)
    w, x, y, z = q / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def _scene_doc(polygons, **extra_material):
    return {
        "format": FORMAT,
        "name": "random",
        "ambient": 0.1,
        "background": 0.0,
        "materials": {"m": {"albedo": [0.5, 0.5, 0.5], **extra_material}},
        "objects": [{"name": "o", "material": "m", "polygons": polygons}],
        "lights": [{"type": "directional", "direction": [0.0, 0.0, -1.0], "irradiance": 1.0}],
        "camera": {
            "eye": [0.0, -10.0, 5.0],
            "target": [0.0, 0.0, 0.0],
            "up": [0.0, 0.0, 1.0],
            "fov_y_deg": 40.0,
            "width": 16,
            "height": 16,
        },
    }


quaternions = st.lists(st.floats(-1, 1), min_size=4, max_size=4).filter(
    lambda q: sum(v * v for v in q) > 0.01
)


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    n=st.integers(3, 12),
    gaps=st.lists(st.floats(1.0, 3.0), min_size=12, max_size=12),
    radius=st.floats(1e-2, 1e2),
    offset=st.lists(st.floats(-1e3, 1e3), min_size=3, max_size=3),
    q=quaternions,
    hole=st.sampled_from([None, "ccw", "cw"]),
    uv_map=st.lists(st.floats(-2, 2), min_size=6, max_size=6),
)
def test_random_convex_polygon_loads(n, gaps, radius, offset, q, hole, uv_map):
    g = np.cumsum(gaps[:n])
    ang = 2 * np.pi * np.concatenate([[0.0], g[:-1]]) / g[-1]
    xy = radius * np.stack([np.cos(ang), np.sin(ang)], axis=1)  # counter-clockwise
    R = _rotation(q)
    off = np.array(offset)

    def place(pts2):
        return np.concatenate([pts2, np.zeros((len(pts2), 1))], axis=1) @ R.T + off

    poly = {"vertices": place(xy).tolist()}
    A = np.array(uv_map).reshape(2, 3)
    if abs(np.linalg.det(A[:, :2])) > 1e-3:
        poly["uv"] = (xy / radius @ A[:, :2].T + A[:, 2]).tolist()
    if hole is not None:
        c = xy.mean(axis=0)  # inside a convex polygon: shrinking about it keeps the hole inside
        hxy = c + 0.4 * (xy - c)
        hxy = hxy[::-1] if hole == "cw" else hxy
        poly["holes"] = [place(hxy).tolist()]
    s = scene_from_dict(_scene_doc([poly]))
    p = s.objects[0].polygons[0]
    np.testing.assert_array_equal(p.vertices, np.array(poly["vertices"]))
    n_front = newell_normal(p.vertices)
    np.testing.assert_allclose(n_front / np.linalg.norm(n_front), R[:, 2], atol=1e-9)
    if hole is not None:
        assert newell_normal(p.holes[0]) @ n_front < 0


# ---- random corruptions ---------------------------------------------------------------------

RICH = _scene_doc(
    [
        {
            "vertices": [[-2.0, -2.0, 0.0], [2.0, -2.0, 0.0], [2.0, 2.0, 0.0], [-2.0, 2.0, 0.0]],
            "holes": [[[-1.0, -1.0, 0.0], [-1.0, 1.0, 0.0], [1.0, 1.0, 0.0], [1.0, -1.0, 0.0]]],
            "uv": [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]],
            "holes_uv": [[[0.25, 0.25], [0.25, 0.75], [0.75, 0.75], [0.75, 0.25]]],
            "normals": [[0.0, 0.0, 1.0], [0.1, 0.0, 1.0], [0.0, 0.1, 1.0], [0.0, 0.0, 1.0]],
            "two_sided": True,
            "lit": [
                {
                    "light": 0,
                    "polygons": [
                        {"vertices": [[-2.0, -2.0, 0.0], [2.0, -2.0, 0.0], [2.0, 2.0, 0.0]]}
                    ],
                }
            ],
        },
        {
            "vertices": [[0.0, 0.0, 1.0], [1.0, 0.0, 1.0], [0.0, 1.0, 1.0]],
            "uv": [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]],
        },
    ],
    specular=0.2,
    shininess=10,
    bump={"table": [[0.0, 1.0], [1.0, 0.0]], "repeat": [2, 2], "scale": 0.1, "mode": "blinn"},
)
RICH["lights"].append({"type": "point", "position": [0.0, 0.0, 5.0], "intensity": 3.0})


def test_rich_base_is_valid():
    scene_from_dict(copy.deepcopy(RICH))


def _paths(node, prefix=()):
    """Every path into the document (dict keys and list indices), containers and leaves."""
    yield prefix, node
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _paths(v, prefix + (i,))


ALL_PATHS = [p for p, _ in _paths(RICH)]
LEAF_NUMBERS = [
    p for p, v in _paths(RICH) if isinstance(v, int | float) and not isinstance(v, bool)
]
DICTS = [p for p, v in _paths(RICH) if isinstance(v, dict)]
RINGS = [
    p
    for p, _ in _paths(RICH)
    if p and (p[-1] == "vertices" or (len(p) >= 2 and p[-2] == "holes")) and "lit" not in p
]
# required fields, from the spec (scene-format.md), by hand
REQUIRED = [
    ("format",), ("name",), ("ambient",), ("background",), ("materials",), ("objects",),
    ("lights",), ("camera",), ("materials", "m", "albedo"), ("materials", "m", "bump", "table"),
    ("materials", "m", "bump", "repeat"), ("materials", "m", "bump", "scale"),
    ("materials", "m", "bump", "mode"), ("objects", 0, "name"), ("objects", 0, "material"),
    ("objects", 0, "polygons"), ("objects", 0, "polygons", 0, "vertices"),
    ("objects", 0, "polygons", 1, "uv"),  # its material has a bump table
    ("lights", 0, "type"), ("lights", 0, "direction"), ("lights", 0, "irradiance"),
    ("lights", 1, "position"), ("lights", 1, "intensity"), ("camera", "eye"),
    ("camera", "target"), ("camera", "up"), ("camera", "fov_y_deg"), ("camera", "width"),
    ("camera", "height"), ("objects", 0, "polygons", 0, "lit", 0, "light"),
    ("objects", 0, "polygons", 0, "lit", 0, "polygons"),
]  # fmt: skip


def _get(doc, path):
    for k in path:
        doc = doc[k]
    return doc


def _set(doc, path, value):
    if not path:
        return value
    _get(doc, path[:-1])[path[-1]] = value
    return doc


def _wrong_type(v):
    if isinstance(v, bool):
        return 1.5
    if isinstance(v, int | float):
        return "1"
    if isinstance(v, str):
        return 1.5
    if isinstance(v, list):
        return "x"
    return [1]


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_corruptions_raise_scene_error(data):
    doc = copy.deepcopy(RICH)
    kind = data.draw(st.sampled_from(["delete", "type", "nan", "unknown", "duplicate"]))
    if kind == "delete":
        path = data.draw(st.sampled_from(REQUIRED))
        del _get(doc, path[:-1])[path[-1]]
    elif kind == "type":
        path = data.draw(st.sampled_from(ALL_PATHS))
        doc = _set(doc, path, _wrong_type(_get(doc, path)))
    elif kind == "nan":
        path = data.draw(st.sampled_from(LEAF_NUMBERS))
        doc = _set(doc, path, data.draw(st.sampled_from([math.nan, math.inf, -math.inf])))
    elif kind == "unknown":
        path = data.draw(st.sampled_from(DICTS))
        _get(doc, path)["zz_unknown"] = 1
    else:
        path = data.draw(st.sampled_from(RINGS))
        ring = _get(doc, path)
        i = data.draw(st.integers(0, len(ring) - 1))
        ring.insert(i + 1, list(ring[i]))
    with pytest.raises(SceneError):
        scene_from_dict(doc)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_any_edit_gives_scene_or_scene_error(data):
    """Arbitrary edits (optional deletions, list shortening, odd values): a Scene or a
    SceneError, never another exception."""
    doc = copy.deepcopy(RICH)
    for _ in range(data.draw(st.integers(1, 3))):
        paths = [p for p, _ in _paths(doc) if p]
        path = data.draw(st.sampled_from(paths))
        parent = _get(doc, path[:-1])
        action = data.draw(st.sampled_from(["delete", "value"]))
        if action == "delete":
            del parent[path[-1]]
        else:
            parent[path[-1]] = data.draw(
                st.one_of(
                    st.none(), st.booleans(), st.integers(-3, 3), st.floats(), st.text(max_size=3),
                    st.just([]), st.just({}), st.just([[0, 0, 0]] * 3), st.just([0, 0]),
                )
            )  # fmt: skip
    try:
        scene_from_dict(doc)
    except SceneError:
        pass
