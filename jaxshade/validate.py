"""Validation of `jaxshade.scene/1` documents and scenes (``shared/spec/scene-format.md``).

Two passes, both raising :class:`jaxshade.scene.SceneError` with a one-line message
``<file>: <where>: <rule broken, with the offending value>``, e.g.
``cube.json: object 'box' polygon 3: not planar: vertex 2 is 0.013 from the best-fit plane
(tolerance 5.2e-09)``:

* :func:`check_document` checks the JSON structure before anything is built: the format tag,
  unknown and missing fields, JSON types (a bool is not a number), nested list shapes, finite
  numbers, known material and light types, unique object names, and the size caps (so a huge
  document is rejected before any array is allocated).
* :func:`validate_scene` checks a built :class:`~jaxshade.scene.Scene` (from a file or from
  :mod:`jaxshade.generators`): value ranges, camera geometry, and the polygon rules (planarity,
  area, repeated vertices, simplicity, holes, uv maps, normals). Geometric tests are vectorised
  with numpy over polygons of equal vertex count; simplicity uses shapely on each ring projected
  to its plane. The run time is bounded by the vertex cap.

Tolerances: lengths use ``1e-9 × scene bounding-box diagonal``; uv residuals use
``1e-9 × the polygon's uv bounding-box diagonal``. Nothing is repaired here.
"""

from __future__ import annotations

import math
import re
from collections import defaultdict
from typing import Any

import numpy as np
import shapely
from jaxtyping import Float

from .scene import FORMAT, DirectionalLight, PointLight, Polygon, Scene, SceneError

MAX_VERTICES = 1_000_000  # all rings of all polygons (and lit detail) together
MAX_COORD = 1e12  # |x| above this is rejected: float64 geometry there has no usable precision
MAX_IMAGE_SIDE = 8192
MAX_TABLE_ENTRIES = 16_777_216  # 4096 x 4096
REL_TOL = 1e-9  # planarity / area / repeated-vertex tolerance, relative to the scene diagonal
BUMP_MODES = ("blinn", "scale_invariant")
LIGHT_TYPES = ("point", "directional")

_TOP = (("format", "name", "ambient", "background", "materials", "objects", "lights", "camera"), ())
_MATERIAL = (("albedo",), ("specular", "shininess", "bump"))
_BUMP = (("table", "repeat", "scale", "mode"), ("filter",))
_OBJECT = (("name", "material", "polygons"), ())
_POLYGON = (("vertices",), ("holes", "uv", "holes_uv", "normals", "two_sided", "lit"))
_LIT = (("light", "polygons"), ())
_LIT_POLYGON = (("vertices",), ("holes",))
_LIGHTS = {
    "point": (("type", "position", "intensity"), ()),
    "directional": (("type", "direction", "irradiance"), ()),
}
_CAMERA = (("eye", "target", "up", "fov_y_deg", "width", "height"), ())


def fail(source: str, where: str, message: str) -> SceneError:
    """Build the one-line :class:`SceneError` ``source: where: message`` (``where`` may be "")."""
    text = f"{source}: {where}: {message}" if where else f"{source}: {message}"
    return SceneError(" ".join(text.split("\n")))


def _g(x: float) -> str:
    return f"{x:.3g}"


def _vec(a: Any) -> str:
    return "[" + ", ".join(_g(float(v)) for v in np.ravel(a)) + "]"


def _json_type(v: Any) -> str:
    if v is None:
        return "null"
    if isinstance(v, bool):
        return "bool"
    if isinstance(v, int | float):
        return "number"
    if isinstance(v, str):
        return "string"
    if isinstance(v, list):
        return "list"
    if isinstance(v, dict):
        return "object"
    return type(v).__name__


def _show(v: Any) -> str:
    r = repr(v)
    return r if len(r) <= 40 else r[:37] + "..."


# --------------------------------------------------------------------------------------------
# pass 1: the JSON document
# --------------------------------------------------------------------------------------------


class _Doc:
    """Walks a decoded JSON document, raising at the first structural problem."""

    def __init__(self, source: str):
        self.src = source
        self.n_vertices = 0

    def err(self, where: str, msg: str) -> SceneError:
        return fail(self.src, where, msg)

    def fields(self, d: Any, spec: tuple[tuple[str, ...], tuple[str, ...]], where: str) -> None:
        req, opt = spec
        if not isinstance(d, dict):
            raise self.err(where, f"must be a JSON object, got {_json_type(d)} {_show(d)}")
        for k in d:
            if k not in req and k not in opt:
                allowed = ", ".join(req + opt)
                raise self.err(where, f"unknown field {k!r} (allowed: {allowed})")
        for k in req:
            if k not in d:
                raise self.err(where, f"missing required field {k!r}")

    def number(self, v: Any, where: str, name: str) -> float:
        # bool is an int subclass in Python but not a number in the format
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise self.err(where, f"{name} must be a number, got {_json_type(v)} {_show(v)}")
        if not math.isfinite(v):
            raise self.err(where, f"{name} must be finite, got {v!r}")
        return float(v)

    def integer(self, v: Any, where: str, name: str) -> int:
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.err(where, f"{name} must be an integer, got {_json_type(v)} {_show(v)}")
        return v

    def string(self, v: Any, where: str, name: str) -> str:
        if not isinstance(v, str):
            raise self.err(where, f"{name} must be a string, got {_json_type(v)} {_show(v)}")
        return v

    def list_(self, v: Any, where: str, name: str) -> list:
        if not isinstance(v, list):
            raise self.err(where, f"{name} must be a list, got {_json_type(v)} {_show(v)}")
        return v

    def vector(self, v: Any, n: int, where: str, name: str) -> None:
        if not isinstance(v, list) or len(v) != n:
            what = f"length {len(v)}" if isinstance(v, list) else f"{_json_type(v)} {_show(v)}"
            raise self.err(where, f"{name} must be a list of {n} numbers, got {what}")
        for i, x in enumerate(v):
            self.number(x, where, f"{name}[{i}]")

    def points(self, v: Any, dim: int, where: str, name: str, *, min_len: int = 0) -> int:
        """A list of ``dim``-vectors; counts toward the vertex cap when dim == 3."""
        self.list_(v, where, name)
        if len(v) < min_len:
            raise self.err(where, f"{name}: fewer than {min_len} vertices ({len(v)})")
        if dim == 3:
            self.n_vertices += len(v)
            if self.n_vertices > MAX_VERTICES:
                raise self.err(
                    where, f"too many vertices: more than {MAX_VERTICES} in the scene (cap)"
                )
        # fast path (one pass in C-speed comprehensions, finiteness in numpy); the loop below
        # only runs to word the message once something is wrong
        if (
            all(type(p) is list and len(p) == dim for p in v)
            and {type(x) for p in v for x in p} <= {int, float}
            and (not v or np.isfinite(np.array(v, dtype=np.float64)).all())
        ):
            return len(v)
        what = (
            ("vertex" if name == "vertices" else f"{name} vertex") if dim == 3 else f"{name} point"
        )
        for i, p in enumerate(v):
            if not isinstance(p, list) or len(p) != dim:
                got = f"length {len(p)}" if isinstance(p, list) else f"{_json_type(p)} {_show(p)}"
                raise self.err(where, f"{what} {i} must be a {dim}-vector, got {got}")
            for j, x in enumerate(p):
                if isinstance(x, bool) or not isinstance(x, int | float):
                    raise self.err(
                        where,
                        f"{what} {i} component {j} must be a number, "
                        f"got {_json_type(x)} {_show(x)}",
                    )
                if not math.isfinite(x):
                    raise self.err(where, f"{what} {i} component {j} is {x!r}, not finite")
        return len(v)

    def rings(self, v: Any, where: str, name: str) -> list[int]:
        self.list_(v, where, name)
        return [self.points(r, 3, where, f"{name}[{k}]", min_len=3) for k, r in enumerate(v)]

    # ---- sections --------------------------------------------------------------------------

    def document(self, d: Any) -> None:
        if not isinstance(d, dict):
            raise self.err(
                "", f"not a scene: the document is a JSON {_json_type(d)}, not an object"
            )
        if "format" not in d:
            raise self.err("", f"missing required field 'format' (expected {FORMAT!r})")
        if d["format"] != FORMAT:
            raise self.err("", f"format {_show(d['format'])} is not {FORMAT!r}")
        self.fields(d, _TOP, "")
        self.string(d["name"], "", "name")
        self.number(d["ambient"], "", "ambient")
        self.number(d["background"], "", "background")
        mats = d["materials"]
        if not isinstance(mats, dict):
            raise self.err("", f"materials must be a JSON object, got {_json_type(mats)}")
        for mname, m in mats.items():
            self.material(m, f"material {mname!r}")
        lights = self.list_(d["lights"], "", "lights")
        for k, light in enumerate(lights):
            self.light(light, f"light {k}")
        self.camera(d["camera"])
        objs = self.list_(d["objects"], "", "objects")
        seen: dict[str, int] = {}
        for oi, o in enumerate(objs):
            where = f"objects[{oi}]"
            self.fields(o, _OBJECT, where)
            name = self.string(o["name"], where, "name")
            if name in seen:
                raise self.err(
                    f"object {name!r}", f"duplicate object name (objects {seen[name]} and {oi})"
                )
            seen[name] = oi
            where = f"object {name!r}"
            mat = self.string(o["material"], where, "material")
            if mat not in mats:
                known = ", ".join(repr(m) for m in mats) or "none: materials is empty"
                raise self.err(where, f"unknown material {mat!r} (known: {known})")
            polys = self.list_(o["polygons"], where, "polygons")
            for pi, p in enumerate(polys):
                self.polygon(p, f"{where} polygon {pi}", len(lights))

    def material(self, m: Any, where: str) -> None:
        self.fields(m, _MATERIAL, where)
        self.vector(m["albedo"], 3, where, "albedo")
        for k in ("specular", "shininess"):
            if k in m:
                self.number(m[k], where, k)
        if "bump" in m:
            b = m["bump"]
            bw = f"{where} bump"
            self.fields(b, _BUMP, bw)
            self.vector(b["repeat"], 2, bw, "repeat")
            self.number(b["scale"], bw, "scale")
            mode = self.string(b["mode"], bw, "mode")
            if mode not in BUMP_MODES:
                raise self.err(bw, f"mode {mode!r} is not one of {', '.join(BUMP_MODES)}")
            if "filter" in b:
                self.number(b["filter"], bw, "filter")
            self.table(b["table"], bw)

    def table(self, t: Any, where: str) -> None:
        if isinstance(t, str):
            if not t:
                raise self.err(where, "table path is empty")
            return
        if isinstance(t, dict):
            if "pattern" not in t:
                raise self.err(where, "table object needs a 'pattern' field")
            self.string(t["pattern"], where, "table pattern")
            return
        if not isinstance(t, list):
            raise self.err(
                where,
                "table must be a path, a list of rows or {'pattern': ...}, got "
                f"{_json_type(t)} {_show(t)}",
            )
        if not t:
            raise self.err(where, "table is empty (no rows)")
        if not isinstance(t[0], list) or not t[0]:
            raise self.err(
                where, f"table row 0 must be a non-empty list of numbers, got {_show(t[0])}"
            )
        w = len(t[0])
        if len(t) * w > MAX_TABLE_ENTRIES:
            raise self.err(where, f"table of {len(t)}x{w} exceeds {MAX_TABLE_ENTRIES} entries")
        for r, row in enumerate(t):
            if not isinstance(row, list):
                raise self.err(where, f"table row {r} must be a list, got {_json_type(row)}")
            if len(row) != w:
                raise self.err(where, f"table is ragged: row {r} has {len(row)} entries, row 0 {w}")
            for c, x in enumerate(row):
                self.number(x, where, f"table[{r}][{c}]")

    def light(self, light: Any, where: str) -> None:
        if not isinstance(light, dict):
            raise self.err(where, f"must be a JSON object, got {_json_type(light)}")
        if "type" not in light:
            raise self.err(where, "missing required field 'type'")
        t = self.string(light["type"], where, "type")
        if t not in _LIGHTS:
            raise self.err(where, f"unknown light type {t!r} (known: {', '.join(LIGHT_TYPES)})")
        self.fields(light, _LIGHTS[t], where)
        if t == "point":
            self.vector(light["position"], 3, where, "position")
            self.number(light["intensity"], where, "intensity")
        else:
            self.vector(light["direction"], 3, where, "direction")
            self.number(light["irradiance"], where, "irradiance")

    def camera(self, c: Any) -> None:
        self.fields(c, _CAMERA, "camera")
        for k in ("eye", "target", "up"):
            self.vector(c[k], 3, "camera", k)
        self.number(c["fov_y_deg"], "camera", "fov_y_deg")
        self.integer(c["width"], "camera", "width")
        self.integer(c["height"], "camera", "height")

    def polygon(self, p: Any, where: str, n_lights: int) -> None:
        self.fields(p, _POLYGON, where)
        n = self.points(p["vertices"], 3, where, "vertices", min_len=3)
        holes = self.rings(p["holes"], where, "holes") if "holes" in p else []
        if "uv" in p:
            m = self.points(p["uv"], 2, where, "uv")
            if m != n:
                raise self.err(where, f"uv count mismatch: {m} uv for {n} vertices")
        if "holes_uv" in p:
            huv = self.list_(p["holes_uv"], where, "holes_uv")
            if "uv" not in p:
                raise self.err(where, "holes_uv given without uv")
            if len(huv) != len(holes):
                raise self.err(where, f"holes_uv mismatch: {len(huv)} rings for {len(holes)} holes")
            for k, r in enumerate(huv):
                m = self.points(r, 2, where, f"holes_uv[{k}]")
                if m != holes[k]:
                    raise self.err(
                        where, f"holes_uv mismatch: hole {k} has {holes[k]} vertices, {m} uv"
                    )
        if "normals" in p:
            m = self.points(p["normals"], 3, where, "normals")
            self.n_vertices -= m  # normals are not extra vertices
            if m != n:
                raise self.err(where, f"normals count mismatch: {m} normals for {n} vertices")
        if "two_sided" in p and not isinstance(p["two_sided"], bool):
            raise self.err(where, f"two_sided must be true or false, got {_show(p['two_sided'])}")
        if "lit" in p:
            seen = set()
            for k, region in enumerate(self.list_(p["lit"], where, "lit")):
                lw = f"{where} lit[{k}]"
                self.fields(region, _LIT, lw)
                li = self.integer(region["light"], lw, "light")
                if not 0 <= li < n_lights:
                    raise self.err(lw, f"light index {li} out of range (the scene has {n_lights})")
                if li in seen:
                    raise self.err(lw, f"light {li} listed twice")
                seen.add(li)
                for j, lp in enumerate(self.list_(region["polygons"], lw, "polygons")):
                    self.fields(lp, _LIT_POLYGON, f"{lw} polygons[{j}]")
                    self.points(lp["vertices"], 3, f"{lw} polygons[{j}]", "vertices", min_len=3)
                    if "holes" in lp:
                        self.rings(lp["holes"], f"{lw} polygons[{j}]", "holes")


def check_document(doc: Any, source: str = "<dict>") -> None:
    """Check the structure of a decoded JSON scene document; raise SceneError at the first flaw.

    Args:
        doc: the value of ``json.load`` (anything).
        source: the file name used in messages.
    """
    _Doc(source).document(doc)


# --------------------------------------------------------------------------------------------
# pass 2: the built scene
# --------------------------------------------------------------------------------------------


def _is_int(v: Any) -> bool:
    return isinstance(v, int | np.integer) and not isinstance(v, bool | np.bool_)


def _finite_num(v: Any) -> bool:
    return isinstance(v, int | float | np.number) and not isinstance(v, bool) and math.isfinite(v)


def _check_array(a: Any, shape: tuple, src: str, where: str, name: str) -> np.ndarray:
    """``a`` as a float64 array of ``shape`` (None = any length) with finite entries."""
    arr = np.asarray(a)
    if (
        arr.dtype.kind not in "fiu"
        or arr.ndim != len(shape)
        or any(s is not None and s != t for s, t in zip(shape, arr.shape, strict=True))
    ):
        want = "(" + ", ".join("n" if s is None else str(s) for s in shape) + ")"
        raise fail(src, where, f"{name} must be a float array of shape {want}, got {arr.shape}")
    arr = arr.astype(np.float64)
    bad = ~np.isfinite(arr)
    if bad.any():
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        raise fail(src, where, f"{name}{list(idx)} is {arr[idx]!r}, not finite")
    return arr


def _check_scene_values(scene: Scene, src: str) -> None:
    if not _finite_num(scene.ambient) or scene.ambient < 0:
        raise fail(src, "", f"ambient must be a finite number >= 0, got {scene.ambient!r}")
    if not _finite_num(scene.background) or scene.background < 0:
        raise fail(src, "", f"background must be a finite number >= 0, got {scene.background!r}")
    for name, m in scene.materials.items():
        w = f"material {name!r}"
        alb = _check_array(m.albedo, (3,), src, w, "albedo")
        if (alb < 0).any() or (alb > 1).any():
            raise fail(src, w, f"albedo {_vec(alb)} outside [0, 1]")
        if not _finite_num(m.specular) or m.specular < 0:
            raise fail(src, w, f"specular must be >= 0, got {m.specular!r}")
        if not _finite_num(m.shininess) or m.shininess <= 0:
            raise fail(src, w, f"shininess must be > 0, got {m.shininess!r}")
        b = m.bump
        if b is None:
            continue
        w = f"{w} bump"
        t = np.asarray(b.table)
        if t.ndim != 2 or t.size == 0:
            raise fail(src, w, f"table must be a non-empty 2-D array, got shape {t.shape}")
        _check_array(t, (None, None), src, w, "table")
        rep = np.asarray(b.repeat, dtype=object)
        if rep.shape != (2,) or not all(_finite_num(r) and r > 0 for r in rep):
            raise fail(src, w, f"repeat must be two positive numbers, got {b.repeat!r}")
        if not _finite_num(b.scale):
            raise fail(src, w, f"scale must be finite, got {b.scale!r}")
        if b.mode not in BUMP_MODES:
            raise fail(src, w, f"mode {b.mode!r} is not one of {', '.join(BUMP_MODES)}")
        if not _finite_num(b.filter) or b.filter < 0:
            raise fail(src, w, f"filter must be >= 0, got {b.filter!r}")
    for k, light in enumerate(scene.lights):
        w = f"light {k}"
        if isinstance(light, PointLight):
            _check_array(light.position, (3,), src, w, "position")
            if not _finite_num(light.intensity) or light.intensity <= 0:
                raise fail(src, w, f"intensity must be > 0, got {light.intensity!r}")
        elif isinstance(light, DirectionalLight):
            d = _check_array(light.direction, (3,), src, w, "direction")
            if not np.any(d):
                raise fail(src, w, f"direction {_vec(d)} has zero length")
            if not _finite_num(light.irradiance) or light.irradiance <= 0:
                raise fail(src, w, f"irradiance must be > 0, got {light.irradiance!r}")
        else:
            raise fail(src, w, f"unknown light type {type(light).__name__}")
    _check_camera(scene, src)


def _check_camera(scene: Scene, src: str) -> None:
    c = scene.camera
    w = "camera"
    eye = _check_array(c.eye, (3,), src, w, "eye")
    target = _check_array(c.target, (3,), src, w, "target")
    up = _check_array(c.up, (3,), src, w, "up")
    f = target - eye
    if np.linalg.norm(f) <= 1e-12 * max(1.0, float(np.linalg.norm(eye))):
        raise fail(src, w, f"eye {_vec(eye)} equals target {_vec(target)}")
    nu = float(np.linalg.norm(up))
    if nu == 0:
        raise fail(src, w, "up has zero length")
    s = float(np.linalg.norm(np.cross(f / np.linalg.norm(f), up / nu)))
    if s <= 1e-9:
        raise fail(src, w, f"up {_vec(up)} is parallel to the view direction {_vec(f)}")
    if not _finite_num(c.fov_y_deg) or not 0 < c.fov_y_deg < 180:
        raise fail(src, w, f"fov_y_deg {c.fov_y_deg!r} is not in (0, 180)")
    for k in ("width", "height"):
        v = getattr(c, k)
        if not _is_int(v) or v <= 0:
            raise fail(src, w, f"{k} must be a positive integer, got {v!r}")
        if v > MAX_IMAGE_SIDE:
            raise fail(
                src,
                w,
                f"image {c.width}x{c.height} is larger than {MAX_IMAGE_SIDE}x{MAX_IMAGE_SIDE}",
            )


class _Ring:
    """Flattened rings for vectorised checks."""

    def __init__(self, rings: list[np.ndarray]):
        lens = np.array([len(r) for r in rings], dtype=np.int64)
        self.start = np.concatenate([[0], np.cumsum(lens)[:-1]]).astype(np.int64)
        self.lens = lens
        self.pts = np.concatenate(rings) if rings else np.zeros((0, 3))
        ring_of = np.repeat(np.arange(len(rings)), lens)
        self.ring_of = ring_of
        idx = np.arange(len(self.pts))
        nxt = idx + 1
        ends = self.start + lens - 1
        nxt[ends] = self.start
        self.nxt = nxt

    def newell(self) -> np.ndarray:
        r = self.pts - self.pts[self.start][self.ring_of]
        c = np.cross(r, r[self.nxt])
        return np.add.reduceat(c, self.start, axis=0) if len(c) else np.zeros((0, 3))


def _basis(n: Float[np.ndarray, "k 3"]) -> tuple[np.ndarray, np.ndarray]:
    """Orthonormal in-plane axes (e1, e2) with e1 × e2 = n for unit normals n (k, 3)."""
    helper = np.where(np.abs(n[:, :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]])
    e1 = np.cross(helper, n)
    e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
    return e1, np.cross(n, e1)


_POINT_RE = re.compile(r"\[([-+0-9.eE]+)\s+([-+0-9.eE]+)\]")


def validate_scene(scene: Scene, source: str | None = None) -> None:
    """Check every rule of the scene format on a built scene; raise SceneError at the first flaw.

    Args:
        scene: the scene (from :func:`jaxshade.io.load_scene` or built in code).
        source: the file name for messages (default: ``scene.source_path`` or ``"<scene>"``).
    """
    src = source or scene.source_path or "<scene>"
    _check_scene_values(scene, src)
    names: dict[str, int] = {}
    polys: list[tuple[str, int, Polygon]] = []
    n_vert = 0
    for oi, obj in enumerate(scene.objects):
        if obj.name in names:
            raise fail(
                src,
                f"object {obj.name!r}",
                f"duplicate object name (objects {names[obj.name]} and {oi})",
            )
        names[obj.name] = oi
        if obj.material not in scene.materials:
            known = ", ".join(repr(m) for m in scene.materials) or "none: materials is empty"
            raise fail(
                src, f"object {obj.name!r}", f"unknown material {obj.material!r} (known: {known})"
            )
        bump = scene.materials[obj.material].bump is not None
        for pi, p in enumerate(obj.polygons):
            w = f"object {obj.name!r} polygon {pi}"
            n_vert += _check_polygon_arrays(p, src, w, len(scene.lights))
            if n_vert > MAX_VERTICES:
                raise fail(
                    src, w, f"too many vertices: more than {MAX_VERTICES} in the scene (cap)"
                )
            if bump and p.uv is None:
                raise fail(
                    src, w, f"material {obj.material!r} has a bump table but the polygon has no uv"
                )
            polys.append((obj.name, pi, p))
    if not polys:
        raise fail(src, "", "the scene has no polygons")
    _check_geometry(polys, src)


def _points_shape(a: Any, src: str, w: str, name: str) -> np.ndarray:
    """An (n, 3) numeric array; finiteness and magnitude are checked in bulk later."""
    if isinstance(a, np.ndarray) and a.ndim == 2 and a.shape[1] == 3 and a.dtype.kind in "fiu":
        return a
    return _check_array(a, (None, 3), src, w, name)


def _check_polygon_arrays(p: Polygon, src: str, w: str, n_lights: int) -> int:
    v = _points_shape(p.vertices, src, w, "vertices")
    if len(v) < 3:
        raise fail(src, w, f"fewer than 3 vertices ({len(v)})")
    count = len(v)
    for k, h in enumerate(p.holes):
        h = _points_shape(h, src, w, f"hole {k}")
        if len(h) < 3:
            raise fail(src, w, f"hole {k} has fewer than 3 vertices ({len(h)})")
        count += len(h)
    if p.uv is not None:
        uv = _check_array(p.uv, (None, 2), src, w, "uv")
        if len(uv) != len(v):
            raise fail(src, w, f"uv count mismatch: {len(uv)} uv for {len(v)} vertices")
    if p.holes_uv is not None:
        if p.uv is None:
            raise fail(src, w, "holes_uv given without uv")
        if len(p.holes_uv) != len(p.holes):
            raise fail(
                src, w, f"holes_uv mismatch: {len(p.holes_uv)} rings for {len(p.holes)} holes"
            )
        for k, (h, huv) in enumerate(zip(p.holes, p.holes_uv, strict=True)):
            huv = _check_array(huv, (None, 2), src, w, f"holes_uv[{k}]")
            if len(huv) != len(h):
                raise fail(
                    src, w, f"holes_uv mismatch: hole {k} has {len(h)} vertices, {len(huv)} uv"
                )
    if p.normals is not None:
        nn = _check_array(p.normals, (None, 3), src, w, "normals")
        if len(nn) != len(v):
            raise fail(src, w, f"normals count mismatch: {len(nn)} normals for {len(v)} vertices")
        zero = ~np.any(nn, axis=1)
        if zero.any():
            raise fail(src, w, f"normal {int(np.argmax(zero))} is zero")
    if p.lit is not None:
        seen = set()
        for k, region in enumerate(p.lit):
            lw = f"{w} lit[{k}]"
            if not _is_int(region.light) or not 0 <= region.light < n_lights:
                raise fail(
                    src, lw, f"light index {region.light!r} out of range (the scene has {n_lights})"
                )
            if region.light in seen:
                raise fail(src, lw, f"light {region.light} listed twice")
            seen.add(region.light)
            for j, (outer, holes) in enumerate(region.polygons):
                for r in (outer, *holes):
                    r = _check_array(r, (None, 3), src, f"{lw} polygons[{j}]", "ring")
                    if len(r) < 3:
                        raise fail(src, f"{lw} polygons[{j}]", f"ring with {len(r)} vertices")
                    count += len(r)
    return count


def _ring_name(k: int) -> str:
    return "" if k == 0 else f"hole {k - 1}: "


def _check_geometry(polys: list[tuple[str, int, Polygon]], src: str) -> None:
    where = [f"object {name!r} polygon {pi}" for name, pi, _ in polys]
    rings: list[np.ndarray] = []
    ring_poly: list[int] = []
    ring_k: list[int] = []
    for i, (_, _, p) in enumerate(polys):
        for k, r in enumerate(p.rings):
            rings.append(np.asarray(r, dtype=np.float64))
            ring_poly.append(i)
            ring_k.append(k)
    R = _Ring(rings)

    # finite, and not so large that float64 geometry loses all precision
    for bad, what in (
        (~np.isfinite(R.pts), "is {x!r}, not finite"),
        (np.abs(R.pts) > MAX_COORD, f"is beyond ±{MAX_COORD:g}: {{x:.6g}}"),
    ):
        if bad.any():
            j, c = (int(t) for t in np.argwhere(bad)[0])
            r = int(R.ring_of[j])
            ring = "vertex" if ring_k[r] == 0 else f"hole {ring_k[r] - 1} vertex"
            x = float(R.pts[j, c])
            raise fail(
                src,
                where[ring_poly[r]],
                f"{ring} {j - int(R.start[r])} component {c} " + what.format(x=x),
            )
    lo, hi = R.pts.min(axis=0), R.pts.max(axis=0)
    tol = REL_TOL * float(np.linalg.norm(hi - lo))

    # repeated consecutive vertices (also last == first)
    d = np.linalg.norm(R.pts[R.nxt] - R.pts, axis=1)
    bad = np.nonzero(d <= tol)[0]
    if len(bad):
        j = int(bad[0])
        r = int(R.ring_of[j])
        a, b = j - R.start[r], R.nxt[j] - R.start[r]
        extra = " (the last vertex must not repeat the first)" if b == 0 else ""
        raise fail(
            src,
            where[ring_poly[r]],
            f"{_ring_name(ring_k[r])}repeated consecutive vertices: vertex {b} repeats vertex {a} "
            f"(distance {_g(d[j])}, tolerance {_g(tol)}){extra}",
        )

    # least-squares plane and principal line of every ring (batched by vertex count)
    N = R.newell()
    n_ring = len(rings)
    r_normal = np.zeros((n_ring, 3))
    r_centre = np.zeros((n_ring, 3))
    r_width = np.zeros(n_ring)  # distance of the farthest vertex from the best-fit line
    r_dev = np.zeros(n_ring)  # distance of the farthest vertex from the best-fit plane
    r_worst = np.zeros(n_ring, dtype=np.int64)
    by_len: dict[int, list[int]] = defaultdict(list)
    for ri in range(n_ring):
        by_len[int(R.lens[ri])].append(ri)
    for m, ris in by_len.items():
        ris_a = np.array(ris)
        P = R.pts[R.start[ris_a][:, None] + np.arange(m)[None, :]]  # (k, m, 3)
        c = P.mean(axis=1)
        Q = P - c[:, None, :]
        _, vecs = np.linalg.eigh(np.einsum("kmi,kmj->kij", Q, Q))
        nrm = vecs[:, :, 0]
        # orient like the Newell normal (the front)
        sgn = np.sign(np.einsum("ki,ki->k", nrm, N[ris_a]))
        nrm = nrm * np.where(sgn == 0, 1.0, sgn)[:, None]
        dev = np.abs(np.einsum("kmi,ki->km", Q, nrm))
        wid = np.abs(np.einsum("kmi,ki->km", Q, vecs[:, :, 1]))
        r_normal[ris_a], r_centre[ris_a] = nrm, c
        r_worst[ris_a] = dev.argmax(axis=1)
        r_dev[ris_a] = dev.max(axis=1)
        r_width[ris_a] = wid.max(axis=1)

    # zero area: all vertices of a ring within the tolerance of one line. (A simple ring that is
    # not collinear has non-zero area; a self-intersecting one is reported below as such.)
    bad = np.nonzero(r_width <= tol)[0]
    if len(bad):
        r = int(bad[0])
        raise fail(
            src,
            where[ring_poly[r]],
            f"{_ring_name(ring_k[r])}zero area: area {_g(0.5 * np.linalg.norm(N[r]))}, the "
            f"vertices lie within {_g(r_width[r])} of a line (tolerance {_g(tol)})",
        )

    # planarity of the outer ring against its own least-squares plane
    outer = np.array([ri for ri, k in enumerate(ring_k) if k == 0])
    bad = np.nonzero(r_dev[outer] > tol)[0]
    if len(bad):
        r = int(outer[bad[0]])
        raise fail(
            src,
            where[ring_poly[r]],
            f"not planar: vertex {int(r_worst[r])} is {_g(r_dev[r])} from the best-fit plane "
            f"(tolerance {_g(tol)})",
        )
    normal, centre = r_normal[outer], r_centre[outer]  # outer rings come in polygon order

    # holes in the plane
    for ri, k in enumerate(ring_k):
        if k == 0:
            continue
        i = ring_poly[ri]
        h = rings[ri]
        dev = np.abs((h - centre[i]) @ normal[i])
        j = int(dev.argmax())
        if dev[j] > tol:
            raise fail(
                src,
                where[i],
                f"hole {k - 1} not in the polygon's plane: vertex {j} is {_g(dev[j])} from it "
                f"(tolerance {_g(tol)})",
            )

    e1, e2 = _basis(normal)

    def to2d(i: int, pts: np.ndarray) -> np.ndarray:
        q = pts - centre[i]
        return np.stack([q @ e1[i], q @ e2[i]], axis=-1)

    def to3d(i: int, xy: tuple[float, float]) -> np.ndarray:
        return centre[i] + xy[0] * e1[i] + xy[1] * e2[i]

    def where_txt(i: int, reason: str) -> str:
        m = _POINT_RE.search(reason)
        if m:
            return f"{reason.split('[')[0]} near {_vec(to3d(i, (float(m[1]), float(m[2]))))}"
        return reason

    # simplicity: outer rings of hole-free polygons in batches, polygons with holes one by one
    simple_by_len: dict[int, list[int]] = defaultdict(list)
    with_holes = []
    for i, (_, _, p) in enumerate(polys):
        if p.holes:
            with_holes.append(i)
        else:
            simple_by_len[len(p.vertices)].append(i)
    for m, ids in simple_by_len.items():
        ids_a = np.array(ids)
        V = np.stack([np.asarray(polys[i][2].vertices, dtype=np.float64) for i in ids])
        Q = V - centre[ids_a][:, None, :]
        XY = np.stack(
            [np.einsum("kmi,ki->km", Q, e1[ids_a]), np.einsum("kmi,ki->km", Q, e2[ids_a])], axis=-1
        )
        geoms = shapely.polygons(shapely.linearrings(XY))
        ok = shapely.is_valid(geoms)
        if not ok.all():
            b = int(np.argmin(ok))
            i = ids[b]
            reason = shapely.is_valid_reason(geoms[b])
            raise fail(src, where[i], f"self-intersecting ring: {where_txt(i, reason)}")
    for i in with_holes:
        p = polys[i][2]
        shell = shapely.Polygon(to2d(i, np.asarray(p.vertices, dtype=np.float64)))
        if not shell.is_valid:
            reason = shapely.is_valid_reason(shell)
            raise fail(src, where[i], f"self-intersecting ring: {where_txt(i, reason)}")
        hs = []
        for k, h in enumerate(p.holes):
            hp = shapely.Polygon(to2d(i, np.asarray(h, dtype=np.float64)))
            if not hp.is_valid:
                reason = shapely.is_valid_reason(hp)
                raise fail(
                    src, where[i], f"hole {k} is a self-intersecting ring: {where_txt(i, reason)}"
                )
            if not shell.covers(hp):
                raise fail(src, where[i], f"hole {k} is not inside the outer ring")
            hs.append(hp)
        for a in range(len(hs)):
            for b in range(a + 1, len(hs)):
                if hs[a].intersection(hs[b]).area > tol * max(hs[a].length, hs[b].length):
                    raise fail(src, where[i], f"holes {a} and {b} overlap")
        full = shapely.Polygon(shell.exterior.coords, [h.exterior.coords for h in hs])
        if not full.is_valid:
            raise fail(
                src,
                where[i],
                f"invalid polygon with holes: {where_txt(i, shapely.is_valid_reason(full))}",
            )

    # uv maps: non-degenerate and affine on the plane (least-squares fit, worst residual)
    uv_by_len: dict[int, list[int]] = defaultdict(list)
    for i, (_, _, p) in enumerate(polys):
        if p.uv is None:
            continue
        if p.holes_uv:
            uv_by_len[-1 - i].append(i)  # its own batch: the hole points join the fit
        else:
            uv_by_len[len(p.vertices)].append(i)
    for ids in uv_by_len.values():
        ids_a = np.array(ids)
        pts, uvs = [], []
        for i in ids:
            p = polys[i][2]
            pr = [np.asarray(p.vertices, dtype=np.float64)]
            ur = [np.asarray(p.uv, dtype=np.float64)]
            if p.holes_uv:
                pr += [np.asarray(h, dtype=np.float64) for h in p.holes]
                ur += [np.asarray(h, dtype=np.float64) for h in p.holes_uv]
            pts.append(np.concatenate(pr))
            uvs.append(np.concatenate(ur))
        P, U = np.stack(pts), np.stack(uvs)
        Q = P - centre[ids_a][:, None, :]
        X = np.stack(
            [np.einsum("kmi,ki->km", Q, e1[ids_a]), np.einsum("kmi,ki->km", Q, e2[ids_a])], axis=-1
        )
        Uc = U - U.mean(axis=1, keepdims=True)
        s = np.linalg.svd(Uc, compute_uv=False)  # (k, 2)
        degen = s[:, 1] <= REL_TOL * s[:, 0]
        if degen.any():
            b = int(np.argmax(degen))
            raise fail(
                src,
                where[ids[b]],
                f"degenerate uv: the uv coordinates are collinear (singular values "
                f"{_g(s[b, 0])}, {_g(s[b, 1])})",
            )
        D = np.concatenate([X, np.ones(X.shape[:2] + (1,))], axis=-1)
        coef = np.linalg.pinv(D) @ U
        res = np.linalg.norm(D @ coef - U, axis=-1)  # (k, m)
        rng = np.linalg.norm(U.max(axis=1) - U.min(axis=1), axis=1)
        utol = REL_TOL * rng
        worst = res.argmax(axis=1)
        wv = res[np.arange(len(ids)), worst]
        badk = np.nonzero(wv > utol)[0]
        if len(badk):
            b = int(badk[0])
            raise fail(
                src,
                where[ids[b]],
                f"non-affine uv: uv of vertex {int(worst[b])} is {_g(wv[b])} from the affine map "
                f"fitted to the polygon (tolerance {_g(utol[b])})",
            )
