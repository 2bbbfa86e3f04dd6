"""The planes table under construction: line specs interned in creation order, deduplicated.

Each row also records its provenance (``Planes.obj``): the index of the object whose motion
moves the plane — a FIXED plane's polygon (receiver plane, receiver edge plane, occluder
plane), a SHADOW/SIGHT plane's occluder edge (or the occluder a clip cut crosses); -1 for the
near plane and clip-cut lines (SHADOW/SIGHT through two computed points, which no
rigid motion moves exactly: their derivative with respect to a motion is not taken);
:data:`~.types.SHARED_OBJ` for a row that specs of two objects share (coincident
planes), which no single object's motion moves.
"""

from __future__ import annotations

import numpy as np

from .candidate_lines import EdgePlane, LineSpec, PolygonPlane, RawPlane, SourceEdgePlane
from .polygon_data import PolyData, cross
from .types import FIXED, SHADOW, SHARED_OBJ, Planes

_Z3, _Z4 = (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0)


def plane_row(spec: LineSpec, pd: PolyData) -> RawPlane:
    """The planes-table row that a line spec names (see :mod:`.candidate_lines`), as the
    :class:`RawPlane` that names it directly (light -1 unless SHADOW; equal rows are one
    plane)."""
    if isinstance(spec, EdgePlane):
        a, b = pd.vert[pd.edge_a[spec.edge]], pd.vert[pd.edge_b[spec.edge]]
        n = cross(pd.n[spec.receiver], b - a)
        return RawPlane(FIXED, -1, (*n.tolist(), float(n @ a)), _Z3, _Z3)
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


def plane_rows(specs: list[LineSpec], pd: PolyData) -> list[RawPlane]:
    """``[plane_row(s, pd) for s in specs]``, the same rows: the edge planes' normals made
    for all edge specs at once (the cross product is elementwise; each offset is still the
    one-plane dot product), the polygon and source-edge planes' numbers read for all at
    once (``tolist`` gives the floats ``float()`` does)."""
    out: list[RawPlane | None] = [None] * len(specs)
    edge = [k for k, s in enumerate(specs) if isinstance(s, EdgePlane)]
    if edge:
        e = np.array([specs[k].edge for k in edge], dtype=np.int64)
        r = np.array([specs[k].receiver for k in edge], dtype=np.int64)
        a, b = pd.vert[pd.edge_a[e]], pd.vert[pd.edge_b[e]]
        n = cross(pd.n[r], b - a)
        for k, nk, ak in zip(edge, n, a, strict=True):
            out[k] = RawPlane(FIXED, -1, (*nk.tolist(), float(nk @ ak)), _Z3, _Z3)
    own = [k for k, s in enumerate(specs) if isinstance(s, PolygonPlane)]
    if own:
        p = np.array([specs[k].polygon for k in own], dtype=np.int64)
        for k, nk, ok in zip(own, pd.n[p].tolist(), pd.o[p].tolist(), strict=True):
            out[k] = RawPlane(FIXED, -1, (*nk, ok), _Z3, _Z3)
    src = [k for k, s in enumerate(specs) if isinstance(s, SourceEdgePlane)]
    if src:
        e = np.array([specs[k].edge for k in src], dtype=np.int64)
        A, B = pd.vert[pd.edge_a[e]].tolist(), pd.vert[pd.edge_b[e]].tolist()
        for k, ak, bk in zip(src, A, B, strict=True):
            sp = specs[k]
            out[k] = RawPlane(sp.kind, sp.light if sp.kind == SHADOW else -1, _Z4, tuple(ak),
                              tuple(bk))
    for k, sp in enumerate(specs):
        if out[k] is None:
            out[k] = plane_row(sp, pd)
    return out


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


class PlaneTable:
    """Rows in creation order; a spec naming an existing row gets that row's index."""

    def __init__(self, pd: PolyData) -> None:
        self.pd = pd
        self.rows: list[RawPlane] = []
        self.obj: list[int] = []
        self.specs: list[LineSpec] = []  # the first spec of each row
        self.by_row: dict[RawPlane, int] = {}
        self.by_spec: dict[LineSpec, int] = {}

    def intern(self, spec: LineSpec) -> int:
        """The row index of the plane ``spec`` names (added when new)."""
        hit = self.by_spec.get(spec)
        if hit is not None:
            return hit
        return self._add(spec, plane_row(spec, self.pd))

    def intern_many(self, specs: list[LineSpec]) -> list[int]:
        """``[self.intern(s) for s in specs]``, the same table: the rows of the new specs
        made together (:func:`plane_rows`)."""
        new = [s for s in dict.fromkeys(specs) if s not in self.by_spec]
        for spec, row in zip(new, plane_rows(new, self.pd), strict=True):
            self._add(spec, row)
        by_spec = self.by_spec
        return [by_spec[s] for s in specs]

    def _add(self, spec: LineSpec, row: RawPlane) -> int:
        """Intern a spec not seen yet whose row is ``row``: a new row, or an existing one
        (its provenance shared when another object's spec named it)."""
        obj = spec_object(spec, self.pd)
        idx = self.by_row.get(row)
        if idx is None:
            idx = len(self.rows)
            self.rows.append(row)
            self.obj.append(obj)
            self.specs.append(spec)
            self.by_row[row] = idx
        elif self.obj[idx] != obj:
            self.obj[idx] = SHARED_OBJ
        self.by_spec[spec] = idx
        return idx

    def table(self, base: PolyData | None = None) -> Planes:
        """The rows as a :class:`~jaxshade.topology.types.Planes`.

        ``base``: the same polygons before an object motion; rows a spec names through the
        polygons (edge, polygon and source-edge planes) take ``base``'s numbers, so the table
        of a moved scene is in the unmoved coordinates that the motion parameters act on
        (and equals the unmoved scene's table, bit for bit, when the structure is the same).
        Explicit rows (near plane, clip cuts) are kept as they are.
        """
        if base is not None:
            rows = [r if isinstance(s, RawPlane) else plane_row(s, base)
                    for r, s in zip(self.rows, self.specs, strict=True)]
            return _planes(rows, self.obj)
        return _planes(self.rows, self.obj)


def _planes(rows: list[RawPlane], obj: list[int]) -> Planes:
    """Rows and their provenance as a :class:`~jaxshade.topology.types.Planes`."""
    if not rows:
        z = np.zeros((0,))
        return Planes(z.astype(int), z.astype(int), np.zeros((0, 4)), np.zeros((0, 3)),
                      np.zeros((0, 3)), z.astype(int))
    return Planes(
        kind=np.array([r.kind for r in rows], dtype=np.int64),
        light=np.array([r.light for r in rows], dtype=np.int64),
        fixed=np.array([r.fixed for r in rows], dtype=np.float64),
        a=np.array([r.a for r in rows], dtype=np.float64),
        b=np.array([r.b for r in rows], dtype=np.float64),
        obj=np.array(obj, dtype=np.int64),
    )
