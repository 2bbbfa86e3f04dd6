"""Scene documents for fuzzing: random generators and valid perturbations of the data scenes.

Every generator returns a scene *document* (decoded JSON, ``jaxshade.scene/1``) drawn through
a :class:`~jaxshade.testing.fuzz.draw.Draw`, so that corruptions (:mod:`.corrupt`) and the
real validator see the same thing a user's file would give. Families: the mixed random family
(:data:`GENERATORS`: boxes, tilted quads and convex polygons, concave polygons with holes),
:func:`gen_piercing` (polygons cutting through the floor and one another), and
:func:`perturb` of a data scene (:func:`data_doc`; needs a source checkout: ``data/`` is not
installed with the package).
"""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from .draw import Draw

DATA = Path(__file__).resolve().parents[3] / "data"  # the checkout's data/ folder
SIZE = 8  # image side for the reference and JAX renders: exactness does not need pixels
# the data scenes cheap enough for every case (site and bump-sphere take 1.5-3 s of clipping)
LIGHT_SCENES = ("cube-on-floor", "two-lights", "three-lights", "four-lights", "cyclic",
                "interpenetrating", "holes", "bump-plane", "demo")
HEAVY_SCENES = ("site", "bump-sphere")  # used for corruption cases only (validation is cheap)


# ----------------------------------------------------------------------------- geometry helpers


def rotation(d: Draw, max_angle: float = math.pi) -> np.ndarray:
    """A rotation matrix about a random axis by an angle in [-max_angle, max_angle]."""
    axis = np.array([d.float(-1, 1), d.float(-1, 1), d.float(-1, 1)])
    n = np.linalg.norm(axis)
    axis = axis / n if n > 1e-3 else np.array([0.0, 0.0, 1.0])
    a = d.float(-max_angle, max_angle)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(a) * k + (1 - math.cos(a)) * (k @ k)


def as_list(a) -> list:
    """An array-like as nested lists of floats (for a JSON document)."""
    return np.asarray(a, dtype=np.float64).tolist()


def quad_doc(o, a, b, two_sided=False, uv=False) -> dict:
    o, a, b = (np.asarray(x, dtype=np.float64) for x in (o, a, b))
    p = {"vertices": as_list([o, o + a, o + a + b, o + b])}
    if uv:
        p["uv"] = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]
    if two_sided:
        p["two_sided"] = True
    return p


def box_docs(lo, hi, R=None) -> list[dict]:
    """Six outward faces of a box [lo, hi], optionally rotated by R about its centre."""
    x0, y0, z0 = lo
    x1, y1, z1 = hi
    dx, dy, dz = x1 - x0, y1 - y0, z1 - z0
    faces = [
        ((x0, y0, z0), (0, dy, 0), (dx, 0, 0)),
        ((x0, y0, z1), (dx, 0, 0), (0, dy, 0)),
        ((x0, y0, z0), (dx, 0, 0), (0, 0, dz)),
        ((x0, y1, z0), (0, 0, dz), (dx, 0, 0)),
        ((x0, y0, z0), (0, 0, dz), (0, dy, 0)),
        ((x1, y0, z0), (0, dy, 0), (0, 0, dz)),
    ]
    out = []
    c = 0.5 * (np.asarray(lo, float) + np.asarray(hi, float))
    for o, a, b in faces:
        o, a, b = np.asarray(o, float), np.asarray(a, float), np.asarray(b, float)
        if R is not None:
            o, a, b = c + R @ (o - c), R @ a, R @ b
        out.append(quad_doc(o, a, b))
    return out


def star_ring(d: Draw, n: int, radius: float, concave: bool) -> np.ndarray:
    """A simple ring in the plane (n, 2): sorted jittered angles, radii in [0.6, 1]·radius
    (concave) or on the circle (convex). Star-shaped about the origin, hence simple."""
    base = 2 * math.pi / n
    ang = [k * base + d.float(-0.3, 0.3) * base for k in range(n)]
    rad = [radius * (d.float(0.6, 1.0) if concave else 1.0) for _ in range(n)]
    return np.array([[r * math.cos(a), r * math.sin(a)] for a, r in zip(ang, rad, strict=True)])


def planar_polygon_doc(d: Draw, centre, R, radius: float, *, holes: bool, concave: bool) -> dict:
    import shapely

    n = d.int(5, 9) if concave else d.int(3, 7)
    ring = star_ring(d, n, radius, concave)
    hole_rings = []
    if holes:
        # a small square about the centre: inside every star ring (the nearest chord of a
        # ring with radii >= 0.6 r and gaps <= 1.6 * 2pi/5 is >= 0.32 r from the centre)
        h = radius * d.float(0.08, 0.2)
        sq = np.array([[-h, -h], [-h, h], [h, h], [h, -h]])
        if shapely.Polygon(ring).contains(shapely.Polygon(sq)):
            hole_rings.append(sq)
    e1, e2 = R[:, 0], R[:, 1]
    c = np.asarray(centre, float)

    def to3(xy):
        return as_list(c + xy[:, :1] * e1 + xy[:, 1:2] * e2)

    p: dict[str, Any] = {"vertices": to3(ring)}
    if hole_rings:
        p["holes"] = [to3(r) for r in hole_rings]
    if d.bool(0.3):
        p["two_sided"] = True
    return p


# ----------------------------------------------------------------------------- scene generators


def _lights(d: Draw) -> list[dict]:
    out = []
    for _ in range(d.int(1, 2)):
        if d.bool():
            out.append({"type": "point",
                        "position": [d.float(-3, 3), d.float(-3, 3), d.float(2.5, 6.0)],
                        "intensity": d.float(2.0, 30.0)})
        else:
            out.append({"type": "directional",
                        "direction": [d.float(-1, 1), d.float(-1, 1), d.float(-1.0, -0.2)],
                        "irradiance": d.float(0.2, 1.5)})
    return out


def _camera(d: Draw) -> dict:
    az, el, dist = d.float(-math.pi, math.pi), d.float(-0.3, 1.3), d.float(4.0, 12.0)
    target = [d.float(-1, 1), d.float(-1, 1), d.float(0, 1)]
    eye = [target[0] + dist * math.cos(el) * math.cos(az),
           target[1] + dist * math.cos(el) * math.sin(az),
           target[2] + dist * math.sin(el)]
    return {"eye": eye, "target": target, "up": [0.0, 0.0, 1.0],
            "fov_y_deg": d.float(25.0, 80.0), "width": SIZE, "height": SIZE}


def _document(objects: list[dict], d: Draw) -> dict:
    spec = d.float(0.0, 0.5) if d.bool(0.3) else 0.0
    mats = {"floor": {"albedo": [0.8, 0.8, 0.8]},
            "m": {"albedo": [d.float(0, 1), d.float(0, 1), d.float(0, 1)]}}
    if spec > 0:
        mats["m"].update(specular=spec, shininess=d.float(1.0, 60.0))
    return {"format": "jaxshade.scene/1", "name": "fuzz", "ambient": d.float(0.0, 0.3),
            "background": d.float(0.0, 0.2), "materials": mats, "objects": objects,
            "lights": _lights(d), "camera": _camera(d)}


def _floor() -> dict:
    return {"name": "floor", "material": "floor",
            "polygons": [quad_doc((-4, -4, 0), (8, 0, 0), (0, 8, 0))]}


def gen_boxes(d: Draw) -> dict:
    """Axis-aligned or rotated boxes over a floor."""
    objs = [_floor()]
    for k in range(d.int(1, 3)):
        x, y, z = d.float(-2, 2), d.float(-2, 2), d.float(0.0, 1.0)
        s = (d.float(0.1, 1.5), d.float(0.1, 1.5), d.float(0.1, 1.5))
        R = rotation(d) if d.bool(0.4) else None
        z = z + (0.9 if R is not None else 0.0)  # a rotated box kept above the floor
        objs.append({"name": f"box{k}", "material": "m",
                     "polygons": box_docs((x, y, z), (x + s[0], y + s[1], z + s[2]), R)})
    return _document(objs, d)


def gen_quads(d: Draw) -> dict:
    """Tilted quads and convex polygons floating over a floor (some two-sided)."""
    objs = [_floor()]
    for k in range(d.int(1, 4)):
        c = (d.float(-2, 2), d.float(-2, 2), d.float(0.3, 2.0))
        R = rotation(d, 1.2)
        if d.bool():
            a, b = R[:, 0] * d.float(0.2, 1.5), R[:, 1] * d.float(0.2, 1.5)
            poly = quad_doc(np.asarray(c) - 0.5 * (a + b), a, b, two_sided=d.bool(0.3))
        else:
            poly = planar_polygon_doc(d, c, R, d.float(0.2, 1.0), holes=False, concave=False)
        objs.append({"name": f"q{k}", "material": "m", "polygons": [poly]})
    return _document(objs, d)


def gen_concave_holes(d: Draw) -> dict:
    """Concave star polygons with (usually) a hole, tilted, over a floor and maybe a box."""
    objs = [_floor()]
    for k in range(d.int(1, 3)):
        c = (d.float(-2, 2), d.float(-2, 2), d.float(0.6, 2.2))
        R = rotation(d, 0.8)
        poly = planar_polygon_doc(d, c, R, d.float(0.3, 1.2), holes=d.bool(0.8), concave=True)
        objs.append({"name": f"c{k}", "material": "m", "polygons": [poly]})
    if d.bool(0.4):
        x, y = d.float(-2, 2), d.float(-2, 2)
        objs.append({"name": "box", "material": "m",
                     "polygons": box_docs((x, y, 0.0), (x + 0.5, y + 0.5, 0.5))})
    return _document(objs, d)


def gen_piercing(d: Draw) -> dict:
    """Rotated boxes and tilted quads that cut through the floor and one another.

    Where an edge pierces a receiver, three planes (the piercer's own, the edge's shadow plane
    and its sight plane) meet the receiver at one point for every light and eye: the
    configuration of campaign case 26545, which the mixed families reach once in ~50,000.
    """
    objs = [_floor()]
    for k in range(d.int(1, 3)):
        c = np.array([d.float(-1.5, 1.5), d.float(-1.5, 1.5), d.float(-0.3, 0.8)])
        R = rotation(d)
        if d.bool():
            s = np.array([d.float(0.3, 1.5), d.float(0.3, 1.5), d.float(0.3, 1.5)])
            objs.append({"name": f"box{k}", "material": "m",
                         "polygons": box_docs(c - s / 2, c + s / 2, R)})
        else:
            a, b = R[:, 0] * d.float(0.4, 2.0), R[:, 1] * d.float(0.4, 2.0)
            poly = quad_doc(c - 0.5 * (a + b), a, b, two_sided=d.bool(0.5))
            objs.append({"name": f"q{k}", "material": "m", "polygons": [poly]})
    return _document(objs, d)


def _grazing_component(d: Draw) -> float:
    """A sun direction's horizontal component that grazes axis-aligned walls: 0, or ±2^-k
    (k in 10..40: a few grid units to a thousandth of a radian off the walls' planes)."""
    if d.bool(0.2):
        return 0.0
    return (1.0 if d.bool() else -1.0) * 2.0 ** -d.int(10, 40)


def gen_grazing(d: Draw) -> dict:
    """Axis-aligned boxes on a dyadic grid (eighths; heights in sixteenths, some lifted off
    the floor) under one sun that grazes their walls' planes.

    The shadow lines of such walls lie a few grid units from each other, from the walls' own
    lines and from the eye's, at angles down to 1e-12: the labeller's short steps between
    nearly parallel runs, and three shadow lines meeting at one point (the scenes of
    ``tests/test_topology_fuzz.py::test_regression_near_grazing_*``, which hypothesis found
    once in a few thousand random scenes, come up here about once in 300)."""
    objs = [_floor()]
    for k in range(d.int(1, 3)):
        x, y = d.int(-8, 8) / 8, d.int(-8, 8) / 8
        z = d.int(0, 16) / 64 if d.bool(0.3) else 0.0
        w, dep, h = d.int(1, 8) / 8, d.int(1, 8) / 8, d.int(1, 16) / 16
        objs.append({"name": f"box{k}", "material": "m",
                     "polygons": box_docs((x, y, z), (x + w, y + dep, z + h))})
    doc = _document(objs, d)
    g = _grazing_component(d)
    other = d.choice((1.0, -1.0, 0.5, _grazing_component(d), d.float(-1.0, 1.0)))
    direction = [g, other, -1.0] if d.bool() else [other, g, -1.0]
    doc["lights"] = [{"type": "directional", "direction": direction,
                      "irradiance": d.float(0.2, 1.5)}]
    return doc


# the mixed "random" family; gen_piercing and gen_grazing are families of their own
# ("piercing", "grazing"), so that adding them left the campaign's case numbering unchanged
GENERATORS = {"boxes": gen_boxes, "quads": gen_quads, "concave_holes": gen_concave_holes}


# ----------------------------------------------------------------------------- data scenes


_DOCS: dict[str, dict] = {}


def data_doc(name: str) -> dict:
    """A deep copy of ``data/<name>.json`` as decoded JSON."""
    if name not in _DOCS:
        _DOCS[name] = json.loads((DATA / f"{name}.json").read_text())
    return copy.deepcopy(_DOCS[name])


def _object_centre(obj: dict) -> np.ndarray:
    pts = np.concatenate([np.asarray(p["vertices"], float) for p in obj["polygons"]])
    return pts.mean(axis=0)


def _rigid(obj: dict, R: np.ndarray, t: np.ndarray) -> None:
    """Move one object rigidly (vertices, holes, normals) in place; uv stay valid."""
    c = _object_centre(obj)
    for p in obj["polygons"]:
        p["vertices"] = as_list(c + (np.asarray(p["vertices"], float) - c) @ R.T + t)
        if "holes" in p:
            p["holes"] = [as_list(c + (np.asarray(h, float) - c) @ R.T + t) for h in p["holes"]]
        if "normals" in p:
            p["normals"] = as_list(np.asarray(p["normals"], float) @ R.T)


def perturb(doc: dict, d: Draw) -> list[str]:
    """Valid random perturbations of a data scene, in place; returns what was done."""
    done = []
    doc["camera"]["width"] = doc["camera"]["height"] = SIZE
    for obj in doc["objects"]:
        if d.bool(0.35):
            _rigid(obj, rotation(d, d.choice((1e-9, 1e-3, 0.3))),
                   np.array([d.float(-0.5, 0.5), d.float(-0.5, 0.5), d.float(-0.3, 0.3)]))
            done.append(f"move {obj['name']}")
    for k, lt in enumerate(doc["lights"]):
        if d.bool(0.5):
            key = "position" if lt["type"] == "point" else "direction"
            s = 1.0 if key == "position" else 0.4
            v = np.asarray(lt[key], float) + [d.float(-s, s) for _ in range(3)]
            if key == "position" or np.linalg.norm(v) > 0.1:
                lt[key] = as_list(v)
                done.append(f"light {k}")
    if d.bool(0.5):
        cam = doc["camera"]
        eye = np.asarray(cam["eye"], float) + [d.float(-1.5, 1.5) for _ in range(3)]
        f = np.asarray(cam["target"], float) - eye
        up = np.asarray(cam["up"], float)
        # keep the camera valid: eye != target and up not parallel to the view
        if np.linalg.norm(np.cross(f, up)) > 1e-3 * np.linalg.norm(f) * np.linalg.norm(up):
            cam["eye"] = as_list(eye)
            done.append("camera")
    return done
