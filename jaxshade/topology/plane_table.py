"""The planes table under construction: line specs interned in creation order, deduplicated."""

from __future__ import annotations

import numpy as np

from .candidate_lines import EdgePlane, LineSpec, PolygonPlane, RawPlane, SourceEdgePlane
from .polygon_data import PolyData, cross
from .types import FIXED, SHADOW, Planes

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


class PlaneTable:
    """Rows in creation order; a spec naming an existing row gets that row's index."""

    def __init__(self, pd: PolyData) -> None:
        self.pd = pd
        self.rows: list[RawPlane] = []
        self.by_row: dict[RawPlane, int] = {}
        self.by_spec: dict[LineSpec, int] = {}

    def intern(self, spec: LineSpec) -> int:
        """The row index of the plane ``spec`` names (added when new)."""
        hit = self.by_spec.get(spec)
        if hit is not None:
            return hit
        row = plane_row(spec, self.pd)
        idx = self.by_row.get(row)
        if idx is None:
            idx = len(self.rows)
            self.rows.append(row)
            self.by_row[row] = idx
        self.by_spec[spec] = idx
        return idx

    def table(self) -> Planes:
        """The rows as a :class:`~jaxshade.topology.types.Planes`."""
        if not self.rows:
            z = np.zeros((0,))
            return Planes(z.astype(int), z.astype(int), np.zeros((0, 4)), np.zeros((0, 3)),
                          np.zeros((0, 3)))
        return Planes(
            kind=np.array([r.kind for r in self.rows], dtype=np.int64),
            light=np.array([r.light for r in self.rows], dtype=np.int64),
            fixed=np.array([r.fixed for r in self.rows], dtype=np.float64),
            a=np.array([r.a for r in self.rows], dtype=np.float64),
            b=np.array([r.b for r in self.rows], dtype=np.float64),
        )
