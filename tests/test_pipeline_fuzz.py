"""End-to-end fuzzing: random scenes and perturbed data scenes through the whole pipeline.

Each case is a scene *document* (a JSON-like dict), so that corruptions go through the real
validator (``scene_from_dict``). Per case (:func:`run_case`):

1. ``scene_from_dict``: a corrupted document must raise exactly ``SceneError``; a valid one
   must load;
2. ``compute_topology``; invariants: polygon areas positive, 0 ≤ lit area ≤ area, finite
   vertices, no ring edge shorter than ``ZERO_EDGE`` × the scene diagonal; a few ray-cast
   oracle points (``test_topology.oracle_check``) where cheap;
3. the reference image at 8 × 8 pixels: finite and non-negative;
4. on a sample of cases (every ``JAX_EVERY``-th, and only for scenes whose padded sizes fall in
   an already compiled bucket or while the bucket budget lasts): the JAX image and its
   Jacobian with respect to light 0 (position or direction), one compiled ``jacfwd`` per
   bucket; the image must match the reference to 1e-9 and the Jacobian be finite.

The generators draw through a tiny :class:`Draw` protocol so that the same code serves
hypothesis (shrinking, in this file) and a seeded numpy generator (``experiments/
fuzz_campaign.py``: deterministic per case index, resumable, fast).

Families: random scenes (:data:`GENERATORS`), piercing scenes (:func:`gen_piercing`:
polygons cutting through the floor and one another), perturbed data scenes, corruptions.

Counts (read at import time): ``JAXSHADE_FUZZ_EXAMPLES`` (default 60) is the number of
hypothesis examples of the random and of the perturbed test (the piercing test runs half as
many, the corrupted test three times as many: they are cheap);
``JAXSHADE_FUZZ_JAX_BUCKETS`` (default 1) the number of distinct JAX compilations allowed in
this module (each costs 15–30 s on 2 cores).
The long campaign: ``.venv/bin/python experiments/fuzz_campaign.py --cases 100000``.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "data"
EXAMPLES = int(os.environ.get("JAXSHADE_FUZZ_EXAMPLES", "60"))
JAX_BUCKETS = int(os.environ.get("JAXSHADE_FUZZ_JAX_BUCKETS", "1"))
JAX_EVERY = 10
ORACLE_EVERY = 3
SIZE = 8  # image side for the reference and JAX renders: exactness does not need pixels
# the data scenes cheap enough for every case (site and bump-sphere take 1.5-3 s of clipping)
LIGHT_SCENES = ("cube-on-floor", "two-lights", "three-lights", "four-lights", "cyclic",
                "interpenetrating", "holes", "bump-plane", "demo")
HEAVY_SCENES = ("site", "bump-sphere")  # used for corruption cases only (validation is cheap)


# ----------------------------------------------------------------------------- drawing


class Draw(Protocol):
    def float(self, lo: float, hi: float) -> float: ...
    def int(self, lo: int, hi: int) -> int: ...  # inclusive
    def bool(self, p: float = 0.5) -> bool: ...
    def choice(self, seq: Sequence[Any]) -> Any: ...


class RngDraw:
    """A :class:`Draw` over a numpy generator (the campaign)."""

    def __init__(self, rng: np.random.Generator):
        self.rng = rng

    def float(self, lo, hi):
        return float(self.rng.uniform(lo, hi))

    def int(self, lo, hi):
        return int(self.rng.integers(lo, hi + 1))

    def bool(self, p=0.5):
        return bool(self.rng.random() < p)

    def choice(self, seq):
        return seq[int(self.rng.integers(len(seq)))]


class HypDraw:
    """A :class:`Draw` over hypothesis' ``draw`` (shrinkable)."""

    def __init__(self, draw):
        self.draw = draw

    def float(self, lo, hi):
        return self.draw(st.floats(lo, hi, allow_nan=False, allow_infinity=False))

    def int(self, lo, hi):
        return self.draw(st.integers(lo, hi))

    def bool(self, p=0.5):
        # hypothesis shrinks booleans towards False; p only matters for the numpy generator
        return self.draw(st.booleans())

    def choice(self, seq):
        return seq[self.draw(st.integers(0, len(seq) - 1))]


# ----------------------------------------------------------------------------- geometry helpers


def rotation(d: Draw, max_angle: float = math.pi) -> np.ndarray:
    """A rotation matrix about a random axis by an angle in [-max_angle, max_angle]."""
    axis = np.array([d.float(-1, 1), d.float(-1, 1), d.float(-1, 1)])
    n = np.linalg.norm(axis)
    axis = axis / n if n > 1e-3 else np.array([0.0, 0.0, 1.0])
    a = d.float(-max_angle, max_angle)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(a) * k + (1 - math.cos(a)) * (k @ k)


def _l(a) -> list:
    return np.asarray(a, dtype=np.float64).tolist()


def quad_doc(o, a, b, two_sided=False, uv=False) -> dict:
    o, a, b = (np.asarray(x, dtype=np.float64) for x in (o, a, b))
    p = {"vertices": _l([o, o + a, o + a + b, o + b])}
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
        return _l(c + xy[:, :1] * e1 + xy[:, 1:2] * e2)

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


# the mixed "random" family; gen_piercing is a family of its own ("piercing"), so that adding
# it left the campaign's case numbering unchanged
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
        p["vertices"] = _l(c + (np.asarray(p["vertices"], float) - c) @ R.T + t)
        if "holes" in p:
            p["holes"] = [_l(c + (np.asarray(h, float) - c) @ R.T + t) for h in p["holes"]]
        if "normals" in p:
            p["normals"] = _l(np.asarray(p["normals"], float) @ R.T)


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
                lt[key] = _l(v)
                done.append(f"light {k}")
    if d.bool(0.5):
        cam = doc["camera"]
        eye = np.asarray(cam["eye"], float) + [d.float(-1.5, 1.5) for _ in range(3)]
        f = np.asarray(cam["target"], float) - eye
        up = np.asarray(cam["up"], float)
        # keep the camera valid: eye != target and up not parallel to the view
        if np.linalg.norm(np.cross(f, up)) > 1e-3 * np.linalg.norm(f) * np.linalg.norm(up):
            cam["eye"] = _l(eye)
            done.append("camera")
    return done


def _nodes(doc: dict) -> list[tuple[Any, Any]]:
    """(container, key) of every value in the document (dict keys and list indices)."""
    out = []
    stack = [doc]
    while stack:
        x = stack.pop()
        items = x.items() if isinstance(x, dict) else enumerate(x)
        for k, v in items:
            out.append((x, k))
            if isinstance(v, dict | list):
                stack.append(v)
    return out


_OTHER_TYPE = {
    "number": ("a string", None, True, [1.0], {"x": 1}),
    "string": (3.0, None, False, ["s"], {"x": 1}),
    "bool": (1, "true", None, [True]),
    "list": (1.0, "list", None, {"x": 1}, True),
    "object": (1.0, "object", None, [1], False),
}


def _polys(doc):
    return [p for o in doc["objects"] for p in o["polygons"]]


def _bad_vertex(doc, d):
    p = d.choice(_polys(doc))
    v = p["vertices"][d.int(0, len(p["vertices"]) - 1)]
    v[d.int(0, 2)] = d.choice((math.nan, math.inf, -math.inf, 1e13, -3e15, "1", None, True))


def _bad_vertex_len(doc, d):
    p = d.choice(_polys(doc))
    i = d.int(0, len(p["vertices"]) - 1)
    p["vertices"][i] = p["vertices"][i][:2] if d.bool() else p["vertices"][i] + [0.0]


def _two_vertices(doc, d):
    d.choice(_polys(doc))["vertices"][2:] = []


def _closed_ring(doc, d):
    p = d.choice(_polys(doc))
    p["vertices"].append(list(p["vertices"][0]))


def _non_planar(doc, d):
    polys = [p for p in _polys(doc) if len(p["vertices"]) >= 4]
    if not polys:
        return _two_vertices(doc, d)
    p = d.choice(polys)
    v = np.asarray(p["vertices"], float)
    n = np.cross(v[1] - v[0], v[2] - v[0])
    n /= np.linalg.norm(n)
    lo, hi = v.min(axis=0), v.max(axis=0)
    # off the plane by a tenth of the polygon's size: far beyond 1e-9 x the scene diagonal
    v[0] += n * 0.1 * max(float(np.linalg.norm(hi - lo)), 1e-3)
    p["vertices"] = _l(v)


def _delete_required(doc, d):
    where = d.choice(("top", "camera", "light", "object", "polygon", "material"))
    if where == "top":
        del doc[d.choice(("format", "name", "ambient", "background", "materials", "objects",
                          "lights", "camera"))]
    elif where == "camera":
        del doc["camera"][d.choice(("eye", "target", "up", "fov_y_deg", "width", "height"))]
    elif where == "light" and doc["lights"]:
        lt = d.choice(doc["lights"])
        del lt[d.choice(sorted(lt))]
    elif where == "object":
        del d.choice(doc["objects"])[d.choice(("name", "material", "polygons"))]
    elif where == "polygon":
        del d.choice(_polys(doc))["vertices"]
    else:
        del d.choice(list(doc["materials"].values()))["albedo"]


def _unknown_field(doc, d):
    dicts = [x for x, k in _nodes(doc) if isinstance(x, dict)] + [doc]
    target = d.choice(dicts)
    if "pattern" in target:  # a pattern spec: an unknown parameter, also an error
        target["no_such_parameter"] = 1
    else:
        target["zz_unknown"] = 1


def _type_confusion(doc, d):
    from jaxshade.validate import _json_type  # the validator's own names of JSON types

    nodes = [(x, k) for x, k in _nodes(doc) if _json_type(x[k]) in _OTHER_TYPE]
    x, k = d.choice(nodes)
    x[k] = copy.deepcopy(d.choice(_OTHER_TYPE[_json_type(x[k])]))


def _bad_value(doc, d):
    what = d.int(0, 9)
    cam = doc["camera"]
    if what == 0:
        d.choice(list(doc["materials"].values()))["albedo"][d.int(0, 2)] = d.choice(
            (1.5, -0.1, math.nan))
    elif what == 1:
        cam[d.choice(("width", "height"))] = d.choice((0, -3, 2.5, 10000, 1e6))
    elif what == 2:
        cam["fov_y_deg"] = d.choice((0.0, 180.0, -5.0, math.nan, 1e9))
    elif what == 3 and doc["lights"]:
        lt = d.choice(doc["lights"])
        lt["intensity" if lt["type"] == "point" else "irradiance"] = d.choice(
            (0.0, -1.0, math.nan, math.inf))
    elif what == 4 and doc["lights"]:
        d.choice(doc["lights"])["type"] = d.choice(("spot", "Point", ""))
    elif what == 5:
        d.choice(doc["objects"])["material"] = "no-such-material"
    elif what == 6 and len(doc["objects"]) >= 2:
        doc["objects"][1]["name"] = doc["objects"][0]["name"]
    elif what == 7:
        doc[d.choice(("ambient", "background"))] = d.choice((-1.0, math.nan, math.inf))
    elif what == 8:
        doc["format"] = d.choice(("jaxshade.scene/2", "", "JAXSHADE.SCENE/1"))
    else:
        cam["target"] = list(cam["eye"])


CORRUPTIONS = {
    "bad_vertex": _bad_vertex,
    "bad_vertex_len": _bad_vertex_len,
    "two_vertices": _two_vertices,
    "closed_ring": _closed_ring,
    "non_planar": _non_planar,
    "delete_required": _delete_required,
    "unknown_field": _unknown_field,
    "type_confusion": _type_confusion,
    "bad_value": _bad_value,
}


def corrupt(doc: dict, d: Draw) -> str:
    """Apply one corruption that every reading of the format rejects; returns its name."""
    name = d.choice(sorted(CORRUPTIONS))
    CORRUPTIONS[name](doc, d)
    return name


# ----------------------------------------------------------------------------- one case


class CaseFailure(AssertionError):
    """A case broke a rule; ``kind`` names which (for the campaign's tally)."""

    def __init__(self, kind: str, message: str):
        super().__init__(f"[{kind}] {message}")
        self.kind = kind


@dataclasses.dataclass
class CaseResult:
    outcome: str  # "ok" | "scene_error" (expected, from corruption)
    jax: str = "not_sampled"  # "ok" | "not_sampled" | "skipped_bucket"
    fragments: int = 0


# Generous padded sizes (Renderer(min_sizes=...)): most fuzz scenes fall into one bucket per
# light set, so one compilation serves many different scenes.
FUZZ_MIN_SIZES = dict(polygons=64, planes=256, vertices=1024, edges=512, fragments=128,
                      slots=512)


class JaxChecker:
    """The JAX stage, one compiled function per renderer size bucket, at most ``budget``."""

    def __init__(self, budget: int):
        self.budget = budget
        self.fns: dict[Any, Any] = {}
        self.compiled = 0
        self.tally = {"ok": 0, "skipped_bucket": 0}

    def __call__(self, scene, topo, ref) -> str:
        state = self._check(scene, topo, ref)
        self.tally[state] += 1
        return state

    def _check(self, scene, topo, ref) -> str:
        import equinox as eqx
        import jax
        import jax.numpy as jnp

        from jaxshade import Renderer
        from jaxshade.scene import PointLight

        r = Renderer(scene, topo, dtype=jnp.float64, min_sizes=FUZZ_MIN_SIZES)
        key, dynamic, apply = r.split()
        point = isinstance(scene.lights[0], PointLight)
        # the spec is jit's static key; shapes of the traced arrays (polygon counts, bump
        # tables, light kinds) are part of the compiled program too
        leaves = jax.tree_util.tree_leaves((dynamic, r.params0))
        key = (key, point, jax.tree_util.tree_structure((dynamic, r.params0)),
               tuple((a.shape, str(a.dtype)) for a in leaves))
        fn = self.fns.get(key)
        if fn is None:
            if self.compiled >= self.budget:
                return "skipped_bucket"
            self.compiled += 1

            def where(p):
                return p.lights[0].position if point else p.lights[0].direction

            def image(x, dyn, params):
                img = apply(dyn, eqx.tree_at(where, params, x))
                return img, img

            # jacfwd with the image as aux: one compilation gives the image and d image / d x
            fn = jax.jit(jax.jacfwd(image, has_aux=True))
            self.fns[key] = fn
        lt = scene.lights[0]
        x0 = jnp.asarray(lt.position if point else lt.direction, dtype=jnp.float64)
        jac, img = fn(x0, dynamic, r.params0)
        img, jac = np.asarray(img), np.asarray(jac)
        err = float(np.max(np.abs(img - ref)))
        if not np.all(np.isfinite(img)) or not err <= 1e-9:
            raise CaseFailure("jax_vs_reference", f"max |JAX - reference| = {err:.3e}")
        if not np.all(np.isfinite(jac)):
            raise CaseFailure("jax_gradient", f"{int((~np.isfinite(jac)).sum())} non-finite "
                              "entries in d image / d light 0")
        return "ok"


# no ring edge may be shorter than this, x the scene diagonal, in exact coordinates: the
# shortest in 300 fuzz scenes and the 11 data scenes is 8.8e-6; the clipper's grid is ~2e-10
ZERO_EDGE = 1e-10


def shortest_ring_edge(topo) -> float:
    """The shortest edge of any fragment ring (closing edges included), exact coordinates."""
    x, rs = topo.vertex_xyz, np.asarray(topo.ring_start)
    if x.shape[0] == 0:
        return np.inf
    nxt = np.arange(1, x.shape[0] + 1)
    nxt[rs[1:] - 1] = rs[:-1]  # the last vertex of each ring closes to its first
    return float(np.min(np.linalg.norm(x[nxt] - x, axis=1)))


def check_topology(scene, topo, *, oracle_points: int = 0) -> None:
    """The clipper's invariants (and the ray-cast oracle at ``oracle_points`` points)."""
    from jaxshade.topology import lit_areas, polygon_areas

    la, pa = lit_areas(scene, topo), polygon_areas(scene)
    if not (np.all(np.isfinite(pa)) and np.all(pa > 0)):
        raise CaseFailure("polygon_area", f"polygon areas {pa.tolist()}")
    if not np.all(np.isfinite(la)):
        raise CaseFailure("lit_area", "non-finite lit area")
    over = la - pa[:, None] * (1 + 1e-12)
    if np.any(over > 0) or np.any(la < -1e-12 * pa[:, None]):
        i = int(np.argmax(np.max(np.abs(la - np.clip(la, 0, pa[:, None])), axis=1)))
        raise CaseFailure("lit_area", f"polygon {i}: lit {la[i].tolist()} area {pa[i]}")
    if not np.all(np.isfinite(topo.vertex_xyz)):
        raise CaseFailure("vertices", "non-finite fragment vertices")
    short = shortest_ring_edge(topo) / scene.diagonal
    if short < ZERO_EDGE:
        # two labels for one point (case 26545): rounding can fold the ring there
        raise CaseFailure("zero_length_edge", f"a ring edge of {short:.3g} x the scene diagonal")
    if oracle_points:
        from test_topology import oracle_check

        try:
            oracle_check(scene, topo, oracle_points, camera=True)
        except AssertionError as e:
            raise CaseFailure("oracle", str(e)) from None


def run_case(doc: dict, *, corrupted: bool, base_dir: str | None = None, oracle_points: int = 0,
             jax_checker: JaxChecker | None = None) -> CaseResult:
    """One end-to-end case (see the module docstring). Raises :class:`CaseFailure`."""
    from jaxshade.io import scene_from_dict
    from jaxshade.reference import render_reference
    from jaxshade.scene import SceneError
    from jaxshade.topology import compute_topology

    try:
        scene = scene_from_dict(doc, source="<fuzz>", base_dir=base_dir)
    except SceneError as e:
        if corrupted:
            if not str(e).strip():
                raise CaseFailure("empty_message", "SceneError with an empty message") from None
            return CaseResult("scene_error")
        raise CaseFailure("valid_rejected", str(e)) from None
    except Exception as e:  # noqa: BLE001 -- anything but SceneError is the bug we look for
        raise CaseFailure(f"load_{type(e).__name__}", str(e)[:300]) from None
    if corrupted:
        raise CaseFailure("corruption_accepted", "a corrupted document loaded without error")
    try:
        topo = compute_topology(scene)
        check_topology(scene, topo, oracle_points=oracle_points)
        ref = render_reference(scene, topo)
        if ref.shape != (SIZE, SIZE, 3) or not np.all(np.isfinite(ref)) or ref.min() < -1e-12:
            raise CaseFailure("reference", f"reference image shape {ref.shape}, "
                              f"range {np.nanmin(ref)}..{np.nanmax(ref)}")
        jax_state = jax_checker(scene, topo, ref) if jax_checker is not None else "not_sampled"
    except CaseFailure:
        raise
    except Exception as e:  # noqa: BLE001
        raise CaseFailure(f"pipeline_{type(e).__name__}", str(e)[:300]) from None
    return CaseResult("ok", jax_state, topo.n_fragments)


def make_case(d: Draw, family: str) -> tuple[dict, bool, str | None, str]:
    """A case of one family: ``(doc, corrupted, base_dir, description)``.

    Families: ``random`` (one of :data:`GENERATORS`), ``piercing`` (:func:`gen_piercing`),
    ``perturbed`` (a light data scene, valid perturbations), ``corrupted`` (any data scene or
    a random one, one corruption after optional perturbations).
    """
    if family == "piercing":
        return gen_piercing(d), False, None, "piercing"
    if family == "random":
        g = d.choice(sorted(GENERATORS))
        return GENERATORS[g](d), False, None, f"random {g}"
    if family == "perturbed":
        name = d.choice(LIGHT_SCENES)
        doc = data_doc(name)
        what = perturb(doc, d)
        return doc, False, str(DATA), f"perturbed {name}: {', '.join(what) or 'unchanged'}"
    src = d.choice(LIGHT_SCENES + HEAVY_SCENES + ("random",))
    if src == "random":
        doc, base = GENERATORS[d.choice(sorted(GENERATORS))](d), None
    else:
        doc, base = data_doc(src), str(DATA)
        if d.bool():
            perturb(doc, d)
    how = corrupt(doc, d)
    return doc, True, base, f"corrupted {src}: {how}"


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
    from jaxshade.io import scene_from_dict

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


@pytest.mark.slow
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
    from jaxshade.io import load_scene
    from jaxshade.reference import render_reference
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
    from jaxshade.io import load_scene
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
