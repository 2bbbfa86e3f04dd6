"""Corruptions of a scene document that every reading of the format must reject.

:func:`corrupt` applies one of :data:`CORRUPTIONS` (picked through a
:class:`~jaxshade.testing.fuzz.draw.Draw`) in place; the loader must then raise ``SceneError``.
"""

from __future__ import annotations

import copy
import math
from typing import Any

import numpy as np

from .draw import Draw
from .scenes import as_list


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
    p["vertices"] = as_list(v)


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
    from ...scene.validate import _json_type  # the validator's own names of JSON types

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
