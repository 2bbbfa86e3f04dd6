"""Pass 1: the structure of a decoded JSON scene document, before anything is built.

The format tag, unknown and missing fields, JSON types (a bool is not a number), nested list
shapes, finite numbers, known material and light types, unique object names and the size caps
(so a huge document is rejected before any array is allocated). Value ranges and geometry are
pass 2 (:func:`jaxshade.scene.validate.validate_scene`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..model import FORMAT, SceneError
from . import limits
from .messages import fail, json_type, show

Spec = tuple[tuple[str, ...], tuple[str, ...]]  # (required fields, optional fields)

_TOP: Spec = (
    ("format", "name", "ambient", "background", "materials", "objects", "lights", "camera"),
    (),
)
_MATERIAL: Spec = (("albedo",), ("specular", "shininess", "bump"))
_BUMP: Spec = (("table", "repeat", "scale", "mode"), ("filter",))
_OBJECT: Spec = (("name", "material", "polygons"), ())
_POLYGON: Spec = (("vertices",), ("holes", "uv", "holes_uv", "normals", "two_sided", "lit"))
_LIT: Spec = (("light", "polygons"), ())
_LIT_POLYGON: Spec = (("vertices",), ("holes",))
_LIGHTS: dict[str, Spec] = {
    "point": (("type", "position", "intensity"), ()),
    "directional": (("type", "direction", "irradiance"), ()),
    "area": (("type", "vertices", "radiance"), ("holes", "two_sided")),
}
_CAMERA: Spec = (("eye", "target", "up", "fov_y_deg", "width", "height"), ())


def check_document(doc: Any, source: str = "<dict>") -> None:
    """Check the structure of a decoded JSON scene document; raise SceneError at the first flaw.

    Args:
        doc: the value of ``json.load`` (anything).
        source: the file name used in messages.
    """
    walker = DocumentWalker(source)
    try:
        walker.document(doc)
    except SceneError:
        walker.finite_points()  # a non-finite point seen before this flaw is the first flaw
        raise
    walker.finite_points()


def _finite(x: float) -> bool:
    """math.isfinite of a JSON number; an integer beyond float64's range is not finite
    (JSON integers have no size limit: math.isfinite would raise OverflowError)."""
    try:
        return math.isfinite(x)
    except OverflowError:
        return False


class DocumentWalker:
    """Walks a decoded JSON document, raising at the first structural problem.

    The typed readers (:meth:`number`, :meth:`vector`, :meth:`points`, ...) check one value;
    the section methods (:meth:`document`, :meth:`material`, :meth:`polygon`, ...) one part of
    the format. ``n_vertices`` counts the 3-D points seen, against ``limits.MAX_VERTICES``.
    """

    def __init__(self, source: str):
        self.src = source
        self.n_vertices = 0
        # point lists of the right shape and types whose finiteness is not checked yet:
        # (points, dim, where, name), in the order met (finite_points checks them at once)
        self._unchecked: list[tuple[list, int, str, str]] = []

    def err(self, where: str, msg: str) -> SceneError:
        return fail(self.src, where, msg)

    # ---- typed values ----------------------------------------------------------------------

    def fields(self, d: Any, spec: Spec, where: str) -> None:
        req, opt = spec
        if not isinstance(d, dict):
            raise self.err(where, f"must be a JSON object, got {json_type(d)} {show(d)}")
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
            raise self.err(where, f"{name} must be a number, got {json_type(v)} {show(v)}")
        if not _finite(v):
            raise self.err(where, f"{name} must be finite, got {show(v)}")
        return float(v)

    def integer(self, v: Any, where: str, name: str) -> int:
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.err(where, f"{name} must be an integer, got {json_type(v)} {show(v)}")
        return v

    def string(self, v: Any, where: str, name: str) -> str:
        if not isinstance(v, str):
            raise self.err(where, f"{name} must be a string, got {json_type(v)} {show(v)}")
        return v

    def list_(self, v: Any, where: str, name: str) -> list:
        if not isinstance(v, list):
            raise self.err(where, f"{name} must be a list, got {json_type(v)} {show(v)}")
        return v

    def vector(self, v: Any, n: int, where: str, name: str) -> None:
        if not isinstance(v, list) or len(v) != n:
            what = f"length {len(v)}" if isinstance(v, list) else f"{json_type(v)} {show(v)}"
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
            if self.n_vertices > limits.MAX_VERTICES:
                raise self.err(
                    where, f"too many vertices: more than {limits.MAX_VERTICES} in the scene (cap)"
                )
        # fast path (one pass in C-speed comprehensions; finiteness later, in one numpy call
        # for all lists: finite_points); the loop in _point_flaw only runs to word the
        # message once something is wrong
        if (
            all(type(p) is list and len(p) == dim for p in v)
            and {type(x) for p in v for x in p} <= {int, float}
        ):
            self._unchecked.append((v, dim, where, name))
            return len(v)
        self.finite_points()  # an earlier list's non-finite point comes first
        self._point_flaw(v, dim, where, name)
        return len(v)

    def finite_points(self) -> None:
        """Check the point lists met so far for non-finite numbers, all at once; raise for
        the first (in the order met) that has one."""
        todo, self._unchecked = self._unchecked, []
        for dim in (2, 3):
            lists = [t for t in todo if t[1] == dim]
            flat = [x for v, *_ in lists for p in v for x in p]
            try:
                ok = np.isfinite(np.array(flat, dtype=np.float64)).all()
            except OverflowError:  # an integer beyond float64
                ok = False
            if not ok:
                todo = [t for t in todo if not all(_finite(x) for p in t[0] for x in p)]
                break
        else:
            return
        v, dim, where, name = todo[0]
        self._point_flaw(v, dim, where, name)

    def _point_flaw(self, v: list, dim: int, where: str, name: str) -> None:
        """Raise for the first point of ``v`` that is not a ``dim``-vector of finite numbers."""
        what = (
            ("vertex" if name == "vertices" else f"{name} vertex") if dim == 3 else f"{name} point"
        )
        for i, p in enumerate(v):
            if not isinstance(p, list) or len(p) != dim:
                got = f"length {len(p)}" if isinstance(p, list) else f"{json_type(p)} {show(p)}"
                raise self.err(where, f"{what} {i} must be a {dim}-vector, got {got}")
            for j, x in enumerate(p):
                if isinstance(x, bool) or not isinstance(x, int | float):
                    raise self.err(
                        where,
                        f"{what} {i} component {j} must be a number, "
                        f"got {json_type(x)} {show(x)}",
                    )
                if not _finite(x):
                    raise self.err(where, f"{what} {i} component {j} is {show(x)}, not finite")

    def rings(self, v: Any, where: str, name: str) -> list[int]:
        self.list_(v, where, name)
        return [self.points(r, 3, where, f"{name}[{k}]", min_len=3) for k, r in enumerate(v)]

    # ---- sections --------------------------------------------------------------------------

    def document(self, d: Any) -> None:
        if not isinstance(d, dict):
            raise self.err(
                "", f"not a scene: the document is a JSON {json_type(d)}, not an object"
            )
        if "format" not in d:
            raise self.err("", f"missing required field 'format' (expected {FORMAT!r})")
        if d["format"] != FORMAT:
            raise self.err("", f"format {show(d['format'])} is not {FORMAT!r}")
        self.fields(d, _TOP, "")
        self.string(d["name"], "", "name")
        self.number(d["ambient"], "", "ambient")
        self.number(d["background"], "", "background")
        mats = d["materials"]
        if not isinstance(mats, dict):
            raise self.err("", f"materials must be a JSON object, got {json_type(mats)}")
        for mname, m in mats.items():
            self.material(m, f"material {mname!r}")
        lights = self.list_(d["lights"], "", "lights")
        for k, light in enumerate(lights):
            self.light(light, f"light {k}")
        self.camera(d["camera"])
        self.objects(self.list_(d["objects"], "", "objects"), mats, len(lights))

    def objects(self, objs: list, mats: dict, n_lights: int) -> None:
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
                self.polygon(p, f"{where} polygon {pi}", n_lights)

    def material(self, m: Any, where: str) -> None:
        self.fields(m, _MATERIAL, where)
        self.vector(m["albedo"], 3, where, "albedo")
        for k in ("specular", "shininess"):
            if k in m:
                self.number(m[k], where, k)
        if "bump" in m:
            self.bump(m["bump"], f"{where} bump")

    def bump(self, b: Any, bw: str) -> None:
        self.fields(b, _BUMP, bw)
        self.vector(b["repeat"], 2, bw, "repeat")
        self.number(b["scale"], bw, "scale")
        mode = self.string(b["mode"], bw, "mode")
        if mode not in limits.BUMP_MODES:
            raise self.err(bw, f"mode {mode!r} is not one of {', '.join(limits.BUMP_MODES)}")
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
                f"{json_type(t)} {show(t)}",
            )
        self.table_rows(t, where)

    def table_rows(self, t: list, where: str) -> None:
        if not t:
            raise self.err(where, "table is empty (no rows)")
        if not isinstance(t[0], list) or not t[0]:
            raise self.err(
                where, f"table row 0 must be a non-empty list of numbers, got {show(t[0])}"
            )
        w = len(t[0])
        if len(t) * w > limits.MAX_TABLE_ENTRIES:
            raise self.err(
                where, f"table of {len(t)}x{w} exceeds {limits.MAX_TABLE_ENTRIES} entries"
            )
        for r, row in enumerate(t):
            if not isinstance(row, list):
                raise self.err(where, f"table row {r} must be a list, got {json_type(row)}")
            if len(row) != w:
                raise self.err(where, f"table is ragged: row {r} has {len(row)} entries, row 0 {w}")
            for c, x in enumerate(row):
                self.number(x, where, f"table[{r}][{c}]")

    def light(self, light: Any, where: str) -> None:
        if not isinstance(light, dict):
            raise self.err(where, f"must be a JSON object, got {json_type(light)}")
        if "type" not in light:
            raise self.err(where, "missing required field 'type'")
        t = self.string(light["type"], where, "type")
        if t not in _LIGHTS:
            known = ", ".join(limits.LIGHT_TYPES)
            raise self.err(where, f"unknown light type {t!r} (known: {known})")
        self.fields(light, _LIGHTS[t], where)
        if t == "point":
            self.vector(light["position"], 3, where, "position")
            self.number(light["intensity"], where, "intensity")
        elif t == "area":
            self.points(light["vertices"], 3, where, "vertices", min_len=3)
            if "holes" in light:
                self.rings(light["holes"], where, "holes")
            self.number(light["radiance"], where, "radiance")
            if "two_sided" in light and not isinstance(light["two_sided"], bool):
                raise self.err(where, f"two_sided must be true or false, got "
                                      f"{show(light['two_sided'])}")  # fmt: skip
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
        self.uv_maps(p, where, n, holes)
        if "normals" in p:
            m = self.points(p["normals"], 3, where, "normals")
            self.n_vertices -= m  # normals are not extra vertices
            if m != n:
                raise self.err(where, f"normals count mismatch: {m} normals for {n} vertices")
        if "two_sided" in p and not isinstance(p["two_sided"], bool):
            raise self.err(where, f"two_sided must be true or false, got {show(p['two_sided'])}")
        if "lit" in p:
            self.lit(p["lit"], where, n_lights)

    def uv_maps(self, p: dict, where: str, n: int, holes: list[int]) -> None:
        """``uv`` (one per vertex) and ``holes_uv`` (one ring per hole, one point per vertex)."""
        if "uv" in p:
            m = self.points(p["uv"], 2, where, "uv")
            if m != n:
                raise self.err(where, f"uv count mismatch: {m} uv for {n} vertices")
        if "holes_uv" not in p:
            return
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

    def lit(self, lit: Any, where: str, n_lights: int) -> None:
        """The precomputed lit regions: a list of ``{"light": k, "polygons": [...]}``."""
        seen = set()
        for k, region in enumerate(self.list_(lit, where, "lit")):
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
