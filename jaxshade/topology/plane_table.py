"""The planes table under construction: line specs interned in creation order, deduplicated.

Each row also records its provenance (``Planes.obj``): the index of the object whose motion
moves the plane — a FIXED plane's polygon (receiver plane, receiver edge plane, occluder
plane), a SHADOW/SIGHT plane's occluder edge (or the occluder a clip cut crosses); -1 for the
near plane and clip-cut lines (SHADOW/SIGHT through two computed points, which no
rigid motion moves exactly: their derivative with respect to a motion is not taken);
:data:`~.types.SHARED_OBJ` for a row that specs of two objects share (coincident
planes), which no single object's motion moves.

The rows are made as arrays, many specs at once (:func:`row_arrays`), and two specs name one
row when their numbers are equal: a row's identity is the bytes of its twelve numbers (kind,
light, fixed, a, b), with -0.0 made 0.0 first, as equal floats compare equal.
"""

from __future__ import annotations

import numpy as np

from ..scene.model import dot3, row_dots
from .candidate_lines import EdgePlane, LineSpec, PolygonPlane, RawPlane, SourceEdgePlane
from .polygon_data import PolyData, cross
from .types import FIXED, SHADOW, SHARED_OBJ, Planes

_Z3, _Z4 = (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0)
_ROW = np.dtype((np.void, 12 * 8))  # one row's numbers as one value (its identity)


def plane_row(spec: LineSpec, pd: PolyData) -> RawPlane:
    """The planes-table row that a line spec names (see :mod:`.candidate_lines`), as the
    :class:`RawPlane` that names it directly (light -1 unless SHADOW; equal rows are one
    plane). One spec at a time: the reference for :func:`row_arrays`."""
    if isinstance(spec, EdgePlane):
        a, b = pd.vert[pd.edge_a[spec.edge]], pd.vert[pd.edge_b[spec.edge]]
        n = cross(pd.n[spec.receiver], b - a)
        return RawPlane(FIXED, -1, (*n.tolist(), dot3(n, a)), _Z3, _Z3)
    if isinstance(spec, PolygonPlane):
        p = spec.polygon
        return RawPlane(FIXED, -1, (*pd.n[p].tolist(), float(pd.o[p])), _Z3, _Z3)
    if isinstance(spec, SourceEdgePlane):
        a, b = pd.vert[pd.edge_a[spec.edge]], pd.vert[pd.edge_b[spec.edge]]
        return RawPlane(spec.kind, spec.light if spec.kind == SHADOW else -1, _Z4,
                        tuple(a.tolist()), tuple(b.tolist()))
    if isinstance(spec, RawPlane):
        return RawPlane(spec.kind, spec.light if spec.kind == SHADOW else -1, tuple(spec.fixed),
                        tuple(spec.a), tuple(spec.b))
    raise TypeError(f"not a line spec: {spec!r}")


def row_arrays(specs: list[LineSpec], pd: PolyData) -> np.ndarray:
    """The rows of :func:`plane_row` of every spec as one (n, 12) float64 array, columns
    (kind, light, fixed[4], a[3], b[3]): the same numbers, the edge planes' normals and
    offsets made for all edge specs at once (elementwise arithmetic, as ``plane_row``)."""
    out = np.zeros((len(specs), 12))
    groups: dict[type, list[int]] = {EdgePlane: [], PolygonPlane: [], SourceEdgePlane: []}
    raw = []
    for k, s in enumerate(specs):
        g = groups.get(type(s))
        if g is None:
            if not isinstance(s, RawPlane):
                raise TypeError(f"not a line spec: {s!r}")
            raw.append(k)
        else:
            g.append(k)
    if edge := groups[EdgePlane]:
        e = np.array([specs[k].edge for k in edge], dtype=np.int64)
        r = np.array([specs[k].receiver for k in edge], dtype=np.int64)
        a, b = pd.vert[pd.edge_a[e]], pd.vert[pd.edge_b[e]]
        n = cross(pd.n[r], b - a)
        out[edge, 0] = FIXED
        out[edge, 2:5] = n
        out[edge, 5] = row_dots(n, a)
    if own := groups[PolygonPlane]:
        p = np.array([specs[k].polygon for k in own], dtype=np.int64)
        out[own, 0] = FIXED
        out[own, 2:5] = pd.n[p]
        out[own, 5] = pd.o[p]
    if src := groups[SourceEdgePlane]:
        e = np.array([specs[k].edge for k in src], dtype=np.int64)
        kind = np.array([specs[k].kind for k in src], dtype=np.int64)
        out[src, 0] = kind
        out[src, 1] = np.where(kind == SHADOW, [specs[k].light for k in src], -1)
        out[src, 6:9] = pd.vert[pd.edge_a[e]]
        out[src, 9:12] = pd.vert[pd.edge_b[e]]
    for k in raw:
        s = specs[k]
        out[k] = (s.kind, s.light if s.kind == SHADOW else -1, *s.fixed, *s.a, *s.b)
    out[:, 1] = np.where(out[:, 0] == SHADOW, out[:, 1], -1)  # light -1 unless SHADOW
    return out


def plane_rows(specs: list[LineSpec], pd: PolyData) -> list[RawPlane]:
    """``[plane_row(s, pd) for s in specs]``, the same rows, made by :func:`row_arrays`."""
    return [_raw(r) for r in row_arrays(specs, pd).tolist()]


def _raw(r: list[float]) -> RawPlane:
    return RawPlane(int(r[0]), int(r[1]), tuple(r[2:6]), tuple(r[6:9]), tuple(r[9:12]))


def polygon_object(pd: PolyData, polygon: int) -> int:
    """The object index of polygon ``polygon`` (-1 when ``pd`` does not know its objects)."""
    return -1 if pd.poly_obj is None else int(pd.poly_obj[polygon])


def spec_object(spec: LineSpec, pd: PolyData) -> int:
    """The provenance of the plane ``spec`` names: the object whose motion moves it."""
    if isinstance(spec, EdgePlane):
        return polygon_object(pd, spec.receiver)
    if isinstance(spec, PolygonPlane):
        return polygon_object(pd, spec.polygon)
    if isinstance(spec, SourceEdgePlane):
        return polygon_object(pd, int(pd.edge_poly[spec.edge]))
    return int(spec.obj)


def spec_objects(specs: list[LineSpec], pd: PolyData) -> list[int]:
    """``[spec_object(s, pd) for s in specs]``, the polygons' objects read for all at once."""
    if pd.poly_obj is None:
        return [-1 if not isinstance(s, RawPlane) else int(s.obj) for s in specs]
    poly = np.full(len(specs), -1, dtype=np.int64)
    raw = {}
    edges = []
    for k, s in enumerate(specs):
        t = type(s)
        if t is EdgePlane:
            poly[k] = s.receiver
        elif t is PolygonPlane:
            poly[k] = s.polygon
        elif t is SourceEdgePlane:
            edges.append(k)
        else:
            raw[k] = int(s.obj)
    if edges:
        poly[edges] = pd.edge_poly[np.array([specs[k].edge for k in edges], dtype=np.int64)]
    out = np.where(poly >= 0, pd.poly_obj[np.maximum(poly, 0)], -1).tolist()
    for k, ob in raw.items():
        out[k] = ob
    return out


class PlaneTable:
    """Rows in creation order; a spec naming an existing row gets that row's index."""

    def __init__(self, pd: PolyData) -> None:
        self.pd = pd
        self._chunks: list[np.ndarray] = []  # the rows, (k, 12) arrays in order (row_arrays)
        self.obj: list[int] = []
        self.specs: list[LineSpec] = []  # the first spec of each row
        self.by_row: dict[bytes, int] = {}  # a row's numbers (as bytes) -> its index
        self.by_spec: dict[LineSpec, int] = {}

    def intern(self, spec: LineSpec) -> int:
        """The row index of the plane ``spec`` names (added when new)."""
        return self.intern_many([spec])[0]

    def intern_many(self, specs: list[LineSpec]) -> list[int]:
        """``[self.intern(s) for s in specs]``: each spec's row index, the new specs' rows
        made together (:func:`row_arrays`) and interned in order."""
        by_spec = self.by_spec
        new = [s for s in dict.fromkeys(specs) if s not in by_spec]
        if new:
            rows = row_arrays(new, self.pd)
            keys = (rows + 0.0).view(_ROW).ravel().tolist()  # -0.0 + 0.0 = 0.0: equal bytes
            by_row, obj, first = self.by_row, self.obj, self.specs
            kept = []
            for k, (spec, key, ob) in enumerate(zip(new, keys, spec_objects(new, self.pd),
                                                    strict=True)):
                idx = by_row.get(key)
                if idx is None:
                    idx = by_row[key] = len(obj)
                    obj.append(ob)
                    first.append(spec)
                    kept.append(k)
                elif obj[idx] != ob:
                    obj[idx] = SHARED_OBJ
                by_spec[spec] = idx
            if kept:
                self._chunks.append(rows[kept])
        return [by_spec[s] for s in specs]

    @property
    def rows(self) -> list[RawPlane]:
        """The rows as :class:`RawPlane` values (for inspection and tests)."""
        return [_raw(r) for r in self._array().tolist()]

    def _array(self) -> np.ndarray:
        return np.concatenate(self._chunks) if self._chunks else np.zeros((0, 12))

    def table(self, base: PolyData | None = None) -> Planes:
        """The rows as a :class:`~jaxshade.topology.types.Planes`.

        ``base``: the same polygons before an object motion; rows a spec names through the
        polygons (edge, polygon and source-edge planes) take ``base``'s numbers, so the table
        of a moved scene is in the unmoved coordinates that the motion parameters act on
        (and equals the unmoved scene's table, bit for bit, when the structure is the same).
        Explicit rows (near plane, clip cuts) are kept as they are.
        """
        rows = self._array()
        if base is not None and len(rows):
            moved = [k for k, s in enumerate(self.specs) if not isinstance(s, RawPlane)]
            if moved:
                rows = rows.copy()
                rows[moved] = row_arrays([self.specs[k] for k in moved], base)
        return Planes(
            kind=rows[:, 0].astype(np.int64),
            light=rows[:, 1].astype(np.int64),
            fixed=rows[:, 2:6].copy(),
            a=rows[:, 6:9].copy(),
            b=rows[:, 9:12].copy(),
            obj=np.array(self.obj, dtype=np.int64),
        )
