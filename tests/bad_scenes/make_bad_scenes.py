"""Regenerate the catalogue of malformed scenes.

    .venv/bin/python tests/bad_scenes/make_bad_scenes.py

Each case is a small valid base scene with one flaw; ``catalogue.json`` maps the file name to a
fragment that the SceneError message must contain (written by hand here, from the spec's rules,
not copied from the validator's output). Hand-made files (truncated JSON, binary garbage, ...)
are written at the end.
"""

from __future__ import annotations

import copy
import json
from pathlib import Path

HERE = Path(__file__).resolve().parent

BASE = {
    "format": "jaxshade.scene/1",
    "name": "bad",
    "ambient": 0.1,
    "background": 0.0,
    "materials": {
        "floor": {"albedo": [0.8, 0.8, 0.8]},
        "bumpy": {
            "albedo": [0.7, 0.6, 0.5],
            "bump": {
                "table": [[0.0, 1.0], [1.0, 0.0]],
                "repeat": [2, 2],
                "scale": 0.05,
                "mode": "blinn",
            },
        },
    },
    "objects": [
        {
            "name": "floor",
            "material": "floor",
            "polygons": [{"vertices": [[-2, -2, 0], [2, -2, 0], [2, 2, 0], [-2, 2, 0]]}],
        },
        {
            "name": "tile",
            "material": "bumpy",
            "polygons": [
                {
                    "vertices": [[-0.5, -0.5, 1], [0.5, -0.5, 1], [0.5, 0.5, 1], [-0.5, 0.5, 1]],
                    "uv": [[0, 0], [1, 0], [1, 1], [0, 1]],
                }
            ],
        },
    ],
    "lights": [
        {"type": "point", "position": [1, 1, 4], "intensity": 10},
        {"type": "directional", "direction": [0, 0, -1], "irradiance": 0.5},
    ],
    "camera": {
        "eye": [0, -6, 4],
        "target": [0, 0, 0.5],
        "up": [0, 0, 1],
        "fov_y_deg": 40,
        "width": 64,
        "height": 48,
    },
}

F = "object 'floor' polygon 0: "
T = "object 'tile' polygon 0: "


def floor_poly(d):
    return d["objects"][0]["polygons"][0]


def tile_poly(d):
    return d["objects"][1]["polygons"][0]


def setp(path, value):
    """A mutation that sets d[path...] = value."""

    def f(d):
        x = d
        for k in path[:-1]:
            x = x[k]
        x[path[-1]] = value

    return f


def area(**fields):
    """Light 0 replaced by a valid 1 × 1 area light facing down from z = 4, then ``fields``."""

    def f(d):
        light = {"type": "area", "radiance": 10.0,
                 "vertices": [[-0.5, -0.5, 4], [-0.5, 0.5, 4], [0.5, 0.5, 4], [0.5, -0.5, 4]]}
        light.update(fields)
        d["lights"][0] = light

    return f


def delp(path):
    def f(d):
        x = d
        for k in path[:-1]:
            x = x[k]
        del x[path[-1]]

    return f


FLOOR = ("objects", 0, "polygons", 0)
TILE = ("objects", 1, "polygons", 0)
SQUARE_HOLE = [[-1, -1, 0], [-1, 1, 0], [1, 1, 0], [1, -1, 0]]

CASES = {
    # fields, types, format
    "unknown-field-top.json": (setp(("colour",), 1), "unknown field 'colour'"),
    "unknown-field-polygon.json": (setp(FLOOR + ("holse",), []), F + "unknown field 'holse'"),
    "unknown-field-light.json": (
        setp(("lights", 0, "colour"), 1),
        "light 0: unknown field 'colour'",
    ),
    "unknown-field-camera.json": (setp(("camera", "near"), 0.1), "camera: unknown field 'near'"),
    "unknown-field-bump.json": (
        setp(("materials", "bumpy", "bump", "height"), 1),
        "material 'bumpy' bump: unknown field 'height'",
    ),
    "missing-format.json": (delp(("format",)), "missing required field 'format'"),
    "wrong-format.json": (setp(("format",), "jaxshade.scene/2"), "is not 'jaxshade.scene/1'"),
    "missing-vertices.json": (delp(FLOOR + ("vertices",)), F + "missing required field 'vertices'"),
    "missing-camera.json": (delp(("camera",)), "missing required field 'camera'"),
    "missing-albedo.json": (
        delp(("materials", "floor", "albedo")),
        "material 'floor': missing required field 'albedo'",
    ),
    "string-number.json": (setp(("ambient",), "0.1"), "ambient must be a number, got string"),
    "bool-number.json": (
        setp(("lights", 0, "intensity"), True),
        "intensity must be a number, got bool",
    ),
    "name-not-string.json": (setp(("objects", 0, "name"), 7), "name must be a string"),
    "two-sided-string.json": (
        setp(FLOOR + ("two_sided",), "yes"),
        F + "two_sided must be true or false",
    ),
    # polygon shape
    "two-vertices.json": (
        setp(FLOOR + ("vertices",), [[0, 0, 0], [1, 0, 0]]),
        F + "vertices: fewer than 3 vertices (2)",
    ),
    "vertex-2d.json": (setp(FLOOR + ("vertices", 2), [2, 2]), F + "vertex 2 must be a 3-vector"),
    "nan-vertex.json": (
        setp(FLOOR + ("vertices", 1, 2), float("nan")),
        F + "vertex 1 component 2 is nan, not finite",
    ),
    "inf-intensity.json": (
        setp(("lights", 0, "intensity"), float("inf")),
        "intensity must be finite",
    ),
    # JSON integers have no size limit; one beyond float64 is no finite coordinate
    "huge-int-vertex.json": (
        setp(FLOOR + ("vertices", 1, 0), 10**400),
        F + "vertex 1 component 0 is 1" + "0" * 36 + "..., not finite",
    ),
    "huge-int-intensity.json": (
        setp(("lights", 0, "intensity"), 10**400),
        "intensity must be finite",
    ),
    "huge-coordinate.json": (
        setp(FLOOR + ("vertices", 1, 0), 1e13),
        F + "vertex 1 component 0 is beyond ±1e+12: 1e+13",
    ),
    # polygon geometry
    "non-planar.json": (setp(FLOOR + ("vertices", 2, 2), 0.1), F + "not planar: vertex"),
    "zero-area.json": (
        setp(FLOOR + ("vertices",), [[0, 0, 0], [1, 0, 0], [2, 0, 0]]),
        F + "zero area",
    ),
    "repeated-vertex.json": (
        setp(FLOOR + ("vertices",), [[-2, -2, 0], [2, -2, 0], [2, -2, 0], [2, 2, 0], [-2, 2, 0]]),
        F + "repeated consecutive vertices",
    ),
    "closed-ring.json": (
        setp(FLOOR + ("vertices",), [[-2, -2, 0], [2, -2, 0], [2, 2, 0], [-2, 2, 0], [-2, -2, 0]]),
        "the last vertex must not repeat the first",
    ),
    "bowtie.json": (
        setp(FLOOR + ("vertices",), [[-2, -2, 0], [2, 2, 0], [2, -2, 0], [-2, 2, 0]]),
        F + "self-intersecting ring",
    ),
    "hole-outside.json": (
        setp(FLOOR + ("holes",), [[[3, 3, 0], [4, 3, 0], [4, 4, 0]]]),
        F + "hole 0 is not inside the outer ring",
    ),
    "holes-overlap.json": (
        setp(
            FLOOR + ("holes",), [SQUARE_HOLE, [[0, 0, 0], [0, 1.5, 0], [1.5, 1.5, 0], [1.5, 0, 0]]]
        ),
        F + "holes 0 and 1 overlap",
    ),
    "hole-off-plane.json": (
        setp(FLOOR + ("holes",), [[[-1, -1, 0.2], [-1, 1, 0.2], [1, 1, 0.2], [1, -1, 0.2]]]),
        F + "hole 0 not in the polygon's plane",
    ),
    "hole-self-intersecting.json": (
        setp(FLOOR + ("holes",), [[[-1, -1, 0], [1, 1, 0], [1, -1, 0], [-1, 1, 0]]]),
        F + "hole 0 is a self-intersecting ring",
    ),
    # uv, normals
    "uv-count.json": (setp(TILE + ("uv",), [[0, 0], [1, 0], [1, 1]]), T + "uv count mismatch"),
    "holes-uv-count.json": (
        lambda d: tile_poly(d).update(
            holes=[[[-0.2, -0.2, 1], [-0.2, 0.2, 1], [0.2, 0.2, 1], [0.2, -0.2, 1]]],
            holes_uv=[[[0.3, 0.3], [0.3, 0.7], [0.7, 0.7]]],
        ),
        T + "holes_uv mismatch",
    ),
    "holes-uv-without-uv.json": (
        lambda d: floor_poly(d).update(
            holes=[SQUARE_HOLE], holes_uv=[[[0, 0], [0, 1], [1, 1], [1, 0]]]
        ),
        F + "holes_uv given without uv",
    ),
    "normals-count.json": (
        setp(FLOOR + ("normals",), [[0, 0, 1]] * 3),
        F + "normals count mismatch",
    ),
    "zero-normal.json": (
        setp(FLOOR + ("normals",), [[0, 0, 1], [0, 0, 0], [0, 0, 1], [0, 0, 1]]),
        F + "normal 1 is zero",
    ),
    "nan-normal.json": (
        setp(FLOOR + ("normals",), [[0, 0, 1], [0, 0, 1], [0, float("nan"), 1], [0, 0, 1]]),
        F + "normals vertex 2 component 1 is nan, not finite",
    ),
    "inf-background.json": (setp(("background",), float("inf")), "background must be finite"),
    "non-affine-uv.json": (
        setp(TILE + ("uv",), [[0, 0], [1, 0], [1.5, 1], [0, 1]]),
        T + "non-affine uv",
    ),
    "collinear-uv.json": (
        setp(TILE + ("uv",), [[0, 0], [1, 1], [2, 2], [3, 3]]),
        T + "degenerate uv",
    ),
    "bump-without-uv.json": (delp(TILE + ("uv",)), T + "material 'bumpy' has a bump table but"),
    # materials, objects
    "unknown-material.json": (
        setp(("objects", 0, "material"), "steel"),
        "unknown material 'steel'",
    ),
    "empty-materials.json": (
        lambda d: (d.update(materials={}), d["objects"].pop()),
        "object 'floor': unknown material 'floor' (known: none",
    ),
    "duplicate-object.json": (
        setp(("objects", 1, "name"), "floor"),
        "object 'floor': duplicate object name",
    ),
    "albedo-range.json": (
        setp(("materials", "floor", "albedo"), [1.2, 0.5, 0.5]),
        "albedo [1.2, 0.5, 0.5] outside [0, 1]",
    ),
    "albedo-length.json": (
        setp(("materials", "floor", "albedo"), [0.5, 0.5]),
        "albedo must be a list of 3 numbers",
    ),
    "negative-specular.json": (
        setp(("materials", "floor", "specular"), -0.1),
        "specular must be >= 0",
    ),
    "zero-shininess.json": (setp(("materials", "floor", "shininess"), 0), "shininess must be > 0"),
    "negative-ambient.json": (setp(("ambient",), -0.1), "ambient must be a finite number >= 0"),
    "negative-background.json": (
        setp(("background",), -1),
        "background must be a finite number >= 0",
    ),
    # bump tables
    "bump-repeat.json": (
        setp(("materials", "bumpy", "bump", "repeat"), [4, 0]),
        "repeat must be two positive numbers",
    ),
    "bump-repeat-length.json": (
        setp(("materials", "bumpy", "bump", "repeat"), [4]),
        "repeat must be a list of 2 numbers",
    ),
    "bump-scale-nan.json": (
        setp(("materials", "bumpy", "bump", "scale"), float("nan")),
        "scale must be finite",
    ),
    "bump-mode.json": (
        setp(("materials", "bumpy", "bump", "mode"), "phong"),
        "mode 'phong' is not one of",
    ),
    "bump-filter.json": (setp(("materials", "bumpy", "bump", "filter"), -1), "filter must be >= 0"),
    "bump-table-empty.json": (setp(("materials", "bumpy", "bump", "table"), []), "table is empty"),
    "bump-table-ragged.json": (
        setp(("materials", "bumpy", "bump", "table"), [[0, 1], [1]]),
        "table is ragged: row 1",
    ),
    "bump-table-one-row.json": (
        setp(("materials", "bumpy", "bump", "table"), [[0, 0.5, 1, 0.5]]),
        "table must be at least 2 x 2",
    ),
    "bump-table-nan.json": (
        setp(("materials", "bumpy", "bump", "table"), [[0, float("nan")], [1, 0]]),
        "table[0][1] must be finite",
    ),
    "bump-png-missing.json": (
        setp(("materials", "bumpy", "bump", "table"), "bumps/missing.png"),
        "'bumps/missing.png' not found",
    ),
    "bump-png-garbage.json": (
        setp(("materials", "bumpy", "bump", "table"), "bumps/garbage.png"),
        "'bumps/garbage.png' is unreadable",
    ),
    # lights
    "light-type.json": (setp(("lights", 0, "type"), "spot"), "light 0: unknown light type 'spot'"),
    "light-intensity.json": (setp(("lights", 0, "intensity"), 0), "light 0: intensity must be > 0"),
    "light-irradiance.json": (
        setp(("lights", 1, "irradiance"), -1),
        "light 1: irradiance must be > 0",
    ),
    "light-direction-zero.json": (
        setp(("lights", 1, "direction"), [0, 0, 0]),
        "light 1: direction [0, 0, 0] has zero length",
    ),
    "light-position-2.json": (
        setp(("lights", 0, "position"), [1, 2]),
        "light 0: position must be a list of 3 numbers",
    ),
    # area lights (light 0 replaced by an emitter facing down from z = 4)
    "area-not-planar.json": (
        area(vertices=[[-0.5, -0.5, 4], [0.5, -0.5, 4.3], [0.5, 0.5, 4], [-0.5, 0.5, 4]]),
        "light 0: not planar",
    ),
    "area-zero-area.json": (
        area(vertices=[[-0.5, 0, 4], [0, 0, 4], [0.5, 0, 4]]),
        "light 0: zero area",
    ),
    "area-bowtie.json": (
        area(vertices=[[-0.5, -0.5, 4], [0.5, 0.5, 4], [0.5, -0.5, 4], [-0.5, 0.5, 4]]),
        "light 0: self-intersecting",
    ),
    "area-nonfinite.json": (
        area(vertices=[[-0.5, -0.5, 4], [0.5, -0.5, float("inf")], [0.5, 0.5, 4]]),
        "light 0: vertex 1 component 2 is inf",
    ),
    "area-radiance-negative.json": (area(radiance=-2.0), "light 0: radiance must be >= 0"),
    "area-hole-outside.json": (
        area(holes=[[[2, 2, 4], [2, 3, 4], [3, 3, 4]]]),
        "light 0: hole 0 is not inside the outer ring",
    ),
    "area-two-vertices.json": (
        area(vertices=[[-0.5, -0.5, 4], [0.5, -0.5, 4]]),
        "light 0: vertices: fewer than 3 vertices",
    ),
    # camera
    "camera-eye-target.json": (
        setp(("camera", "target"), [0, -6, 4]),
        "camera: eye [0, -6, 4] equals target",
    ),
    "camera-up-parallel.json": (
        setp(("camera", "up"), [0, 6, -3.5]),
        "camera: up [0, 6, -3.5] is parallel to the view direction",
    ),
    "camera-up-zero.json": (setp(("camera", "up"), [0, 0, 0]), "camera: up has zero length"),
    "camera-fov.json": (setp(("camera", "fov_y_deg"), 180), "fov_y_deg 180.0 is not in (0, 180)"),
    "camera-fov-zero.json": (setp(("camera", "fov_y_deg"), 0), "fov_y_deg 0.0 is not in (0, 180)"),
    "camera-width-zero.json": (
        setp(("camera", "width"), 0),
        "width must be a positive integer, got 0",
    ),
    "camera-height-float.json": (
        setp(("camera", "height"), 48.5),
        "height must be an integer, got number 48.5",
    ),
    "camera-huge.json": (
        setp(("camera", "width"), 10000),
        "image 10000x48 is larger than 8192x8192",
    ),
    # scene level, shadowed scenes
    "no-polygons.json": (
        lambda d: [o.update(polygons=[]) for o in d["objects"]],
        "the scene has no polygons",
    ),
    "no-objects.json": (setp(("objects",), []), "the scene has no polygons"),
    "lit-light-index.json": (
        setp(FLOOR + ("lit",), [{"light": 5, "polygons": []}]),
        "object 'floor' polygon 0 lit[0]: light index 5 out of range",
    ),
    "lit-unknown-field.json": (
        setp(FLOOR + ("lit",), [{"light": 0, "polygons": [], "area": 1}]),
        "lit[0]: unknown field 'area'",
    ),
}

RAW = {
    "truncated.json": (
        b'{"format": "jaxshade.scene/1", "name": "cut", "objects": [',
        "invalid JSON at line 1",
    ),
    "not-object.json": (b"[1, 2, 3]\n", "the document is a JSON list, not an object"),
    "garbage.bin": (bytes(range(256)) * 4, "not a UTF-8 text file"),
    "empty.json": (b"", "the file is empty"),
    "duplicate-key.json": (
        b'{"format": "jaxshade.scene/1", "name": "a", "name": "b"}\n',
        "duplicate key 'name' in a JSON object",
    ),
    "whitespace.json": (b"  \n\n", "the file is empty"),
    "string-document.json": (b'"jaxshade.scene/1"\n', "the document is a JSON string"),
    # Python refuses to read an integer of more than 4300 digits (a ValueError, no JSON error)
    "integer-digits.json": (
        b'{"format": "jaxshade.scene/1", "ambient": 1' + b"0" * 5000 + b"}\n",
        "invalid JSON: Exceeds the limit (4300 digits)",
    ),
}


def main() -> None:
    catalogue = {}
    for name, (mutate, fragment) in CASES.items():
        d = copy.deepcopy(BASE)
        mutate(d)
        (HERE / name).write_text(json.dumps(d) + "\n")
        catalogue[name] = fragment
    for name, (data, fragment) in RAW.items():
        (HERE / name).write_bytes(data)
        catalogue[name] = fragment
    (HERE / "bumps").mkdir(exist_ok=True)
    (HERE / "bumps" / "garbage.png").write_bytes(b"this is not a PNG file\n")
    (HERE / "base.json").write_text(json.dumps(BASE, indent=1) + "\n")
    (HERE / "catalogue.json").write_text(json.dumps(catalogue, indent=1, sort_keys=True) + "\n")


if __name__ == "__main__":
    main()
