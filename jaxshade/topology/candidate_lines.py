"""Candidate lines in a receiver's plane, each with the 3D plane that cuts the receiver along it.

A line is ``A s + B t = C`` in the receiver's local (u, v) frame with (A, B) unit, plus a 2D
segment (the part of the line where an output edge can legitimately lie) and a *spec* saying how
to build its plane for the planes table (see :mod:`jaxshade.topology.types` and
:mod:`.plane_table`). The specs are immutable, hashable values (named tuples; a frozen
dataclass for explicit rows):

* :class:`EdgePlane` ``(receiver, edge)``: FIXED edge plane of a receiver through its ring edge;
* :class:`SourceEdgePlane` ``(kind, light, edge)``: SHADOW/SIGHT plane through a source and a
  scene edge;
* :class:`PolygonPlane` ``(polygon)``: FIXED, a polygon's own plane (an occluder cut by the
  receiver's plane);
* :class:`RawPlane` ``(kind, light, fixed, a, b)``: explicit data (clip-plane cuts, the near
  plane, planes copied from another topology).
"""

from __future__ import annotations

import bisect
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from ..scene.model import dot3, norm3
from .polygon_data import PolyData, cross
from .ragged import sorted_unique

if TYPE_CHECKING:  # annotations only: strings, never evaluated (__future__)
    from jaxtyping import Float, Int


# The three specs named by indices are named tuples, not dataclasses: a topology interns and
# pickles some 40,000 of them at 10,000 polygons, and a tuple's hash, equality and pickling
# are C code where a dataclass's are Python (0.05 s of the main process's serial time). Their
# lengths differ (2, 3, 1), so no two kinds compare equal.
class EdgePlane(NamedTuple):
    """FIXED plane through ring edge ``edge`` of polygon ``receiver``, normal n_R × edge."""

    receiver: int
    edge: int


class SourceEdgePlane(NamedTuple):
    """Plane of kind ``kind`` (SHADOW or SIGHT) through a source and scene edge ``edge``."""

    kind: int
    light: int  # the light index for SHADOW (-1 for the eye)
    edge: int


class PolygonPlane(NamedTuple):
    """FIXED: polygon ``polygon``'s own plane."""

    polygon: int


class EdgeSpecs(Sequence):
    """``[SourceEdgePlane(kind, light, e) for e in edges]`` as a sequence whose items are
    made when read: a receiver has one line per edge of each occluder (38,000 for the ground
    of a 10,001-polygon site), and its labels read the specs of a few hundred."""

    __slots__ = ("kind", "light", "edges")

    def __init__(self, kind: int, light: int, edges: Int[np.ndarray, " k"]) -> None:
        self.kind, self.light, self.edges = kind, light, edges

    def __len__(self) -> int:
        return len(self.edges)

    def __getitem__(self, k):
        if isinstance(k, slice):
            return [SourceEdgePlane(self.kind, self.light, int(e)) for e in self.edges[k]]
        return SourceEdgePlane(self.kind, self.light, int(self.edges[k]))


@dataclass(frozen=True)
class RawPlane:
    """A planes-table row given directly: kind, light, fixed (n, o) and the points a, b."""

    kind: int
    light: int
    fixed: tuple[float, float, float, float]
    a: tuple[float, float, float]
    b: tuple[float, float, float]
    # provenance: the object whose motion moves this plane (-1: none). Not part of the row's
    # identity (equality, hash), so equal rows are still one plane.
    obj: int = field(default=-1, compare=False)


LineSpec = EdgePlane | SourceEdgePlane | PolygonPlane | RawPlane


class _Traces:
    """One :meth:`LineSet.add` call's lines, made on first use (then kept): the traces of
    planes w·x = rhs in the frame (u, v). Most receivers a light's shadows cover wholly, or
    that something hides from the eye, never read their lines (they have no part to label):
    their traces are never made. ``specs`` is any sequence (:class:`EdgeSpecs` makes its
    items when read)."""

    __slots__ = ("args", "abc", "seg", "spec")

    def __init__(self, w, rhs, seg, specs, u, v) -> None:
        self.args = (w, rhs, seg, specs, u, v)
        self.abc = self.seg = self.spec = None

    def made(self) -> _Traces:
        if self.args is None:
            return self
        w, rhs, seg, specs, u, v = self.args
        w = np.atleast_2d(w)
        a = w @ u
        b = w @ v
        nrm = np.hypot(a, b)
        ok = nrm > 1e-12 * np.sqrt(np.add.reduce(w * w, axis=1))  # np.linalg.norm's sum
        if ok.all():  # the usual case: no copies, no filtering
            self.abc = np.stack([a / nrm, b / nrm, np.asarray(rhs) / nrm], axis=1)
            self.seg, self.spec = np.asarray(seg), specs
        else:
            nrm = np.where(ok, nrm, 1.0)
            abc = np.stack([a / nrm, b / nrm, np.asarray(rhs) / nrm], axis=1)
            self.abc, self.seg = abc[ok], np.asarray(seg)[ok]
            self.spec = [s for s, k in zip(specs, ok.tolist(), strict=True) if k]
        self.args = None  # last: whoever sees None sees the columns
        return self


class _Made:
    """Lines whose traces are made already."""

    __slots__ = ("abc", "seg", "spec")

    def __init__(self, abc: np.ndarray, seg: np.ndarray, spec: list[LineSpec]) -> None:
        self.abc, self.seg, self.spec = abc, seg, spec

    def made(self) -> _Made:
        return self


class Specs(Sequence):
    """The specs of a :class:`LineSet`'s lines, in order: its chunks' spec sequences (lists,
    :class:`EdgeSpecs`) kept as they are, an item found by its chunk when read. Equal to
    any sequence of the same specs."""

    __slots__ = ("parts", "ends")

    def __init__(self) -> None:
        self.parts: list[Sequence[LineSpec]] = []
        self.ends: list[int] = []  # cumulative lengths

    def append_part(self, part: Sequence[LineSpec]) -> None:
        self.parts.append(part)
        self.ends.append((self.ends[-1] if self.ends else 0) + len(part))

    def __len__(self) -> int:
        return self.ends[-1] if self.ends else 0

    def __getitem__(self, k):
        if isinstance(k, slice):
            return list(self)[k]
        ends = self.ends
        if k < 0:
            k += len(self)
        q = bisect.bisect_right(ends, k)
        if k < 0 or q == len(ends):
            raise IndexError(k)
        return self.parts[q][k - ends[q - 1]] if q else self.parts[0][k]

    def __iter__(self):
        for part in self.parts:
            yield from part

    def __eq__(self, other) -> bool:
        if not isinstance(other, Sequence):
            return NotImplemented
        return len(self) == len(other) and all(a == b for a, b in zip(self, other, strict=True))

    __hash__ = None  # mutable (append_part)


class LineSet:
    """Append-only columns of candidate lines for one receiver.

    The lines are kept as chunks, in order, each made on first read (:attr:`abc`,
    :attr:`seg`, :attr:`spec`, :meth:`arrays`): :meth:`add` only records its arguments, so
    a receiver that never reads its lines does not pay for their traces, and the same lines
    come out, bit for bit. A chunk is any object whose ``made()`` returns one with ``abc``
    (k, 3), ``seg`` (k, 2, 2) and ``spec`` (k specs); sets made by :meth:`extend` or
    :func:`joined` share their chunks.
    """

    def __init__(self) -> None:
        self.chunks: list = []
        self._read = 0  # chunks[:_read] are in the columns below
        self._abc: list[np.ndarray] = []
        self._seg: list[np.ndarray] = []
        self._spec = Specs()

    def add(self, w: np.ndarray, rhs: np.ndarray, seg: np.ndarray,
            specs: Sequence[LineSpec], u: np.ndarray, v: np.ndarray) -> None:
        """Add the traces of planes w·x = rhs (x relative to the receiver's origin).

        w: (k, 3) plane normals, rhs: (k,), seg: (k, 2, 2) 2D segments, ``specs`` their k
        specs (a list, or :class:`EdgeSpecs`). Planes (nearly) parallel to
        the receiver (no trace) are skipped. The arrays must not change afterwards (they are
        read when the lines are).
        """
        self.chunks.append(_Traces(w, rhs, seg, specs, u, v))

    def append_made(self, abc: np.ndarray, seg: np.ndarray, specs: list[LineSpec]) -> None:
        """Add lines whose traces are made already: (k, 3) rows (a, b, c), (k, 2, 2)."""
        self.chunks.append(_Made(abc, seg, specs))

    def extend(self, *others: LineSet) -> None:
        """Append the lines of ``others``, in order."""
        for other in others:
            self.chunks.extend(other.chunks)

    def _columns(self) -> None:
        for ch in self.chunks[self._read :]:
            ch = ch.made()
            if len(ch.spec):  # a call whose planes are all parallel to the receiver adds none
                self._abc.append(ch.abc)
                self._seg.append(ch.seg)
                self._spec.append_part(ch.spec)
        self._read = len(self.chunks)

    @property
    def abc(self) -> list[np.ndarray]:
        """The lines' rows (a, b, c), in blocks."""
        self._columns()
        return self._abc

    @property
    def seg(self) -> list[np.ndarray]:
        """The lines' 2D segments, in blocks."""
        self._columns()
        return self._seg

    @property
    def spec(self) -> Specs:
        """The lines' specs, in order (a sequence: ``spec[k]`` is line k's)."""
        self._columns()
        return self._spec

    def arrays(self) -> tuple[Float[np.ndarray, "L 3"], Float[np.ndarray, "L 2 2"]]:
        """(abc, seg): every line's (A, B, C) and its 2D segment."""
        self._columns()
        if not self._abc:
            return np.zeros((0, 3)), np.zeros((0, 2, 2))
        return np.concatenate(self._abc), np.concatenate(self._seg)


def joined(*sets: LineSet) -> LineSet:
    """A new LineSet with the lines of ``sets``, in order."""
    out = LineSet()
    out.extend(*sets)
    return out


def trace(w: np.ndarray, rhs: float, u: np.ndarray, v: np.ndarray):
    """The trace (a, b, r, ok) of the plane w·x = rhs in the frame (u, v): a s + b t = r with
    (a, b) unit; ok False (zeros) when the plane is (nearly) parallel to the receiver."""
    a, b = dot3(w, u), dot3(w, v)
    nrm = np.hypot(a, b)
    if nrm <= 1e-12 * norm3(w):
        return 0.0, 0.0, 0.0, False
    return a / nrm, b / nrm, float(rhs) / nrm, True


def edge_plane_lines(pd: PolyData, j: int, i: int, lines: LineSet) -> None:
    """Add the lines where polygon j's FIXED edge planes cut receiver i (segments: the edges
    themselves in i's frame). j = i gives the receiver's own edges."""
    c, u, v = pd.c[i], pd.u[i], pd.v[i]
    e0, e1 = pd.poly_estart[j], pd.poly_estart[j + 1]
    A, B = pd.vert[pd.edge_a[e0:e1]] - c, pd.vert[pd.edge_b[e0:e1]] - c
    w = cross(pd.n[j], B - A)
    seg = np.stack([np.stack([A @ u, A @ v], 1), np.stack([B @ u, B @ v], 1)], axis=1)
    lines.add(w, np.einsum("ij,ij->i", w, A), seg, [EdgePlane(j, int(e)) for e in range(e0, e1)],
              u, v)


def own_edge_lines(pd: PolyData, polygons: np.ndarray | None = None) -> list[LineSet]:
    """Every polygon's :func:`edge_plane_lines` of its own edges (j = i), for all polygons at
    once: the same lines, bit for bit (the dot products are the same BLAS matrix-vector
    products, batched over the polygons with the same edge count), ~20× faster than one
    polygon at a time. ``polygons``: only these (None in the list for the others)."""
    counts = np.diff(pd.poly_estart)
    which = np.arange(pd.n_polygons) if polygons is None else np.asarray(polygons, np.int64)
    out: list = [None] * pd.n_polygons
    for i in which.tolist():
        out[i] = LineSet()
    for k in sorted_unique(counts[which]).tolist():
        rows = which[counts[which] == k]
        e = pd.poly_estart[rows][:, None] + np.arange(k)  # (m, k) edge indices
        c, u, v = pd.c[rows][:, None], pd.u[rows][:, :, None], pd.v[rows][:, :, None]
        A, B = pd.vert[pd.edge_a[e]] - c, pd.vert[pd.edge_b[e]] - c  # (m, k, 3)
        w = cross(pd.n[rows][:, None], B - A)
        seg = np.stack([np.concatenate([A @ u, A @ v], axis=2),
                        np.concatenate([B @ u, B @ v], axis=2)], axis=2)  # (m, k, 2, 2)
        rhs = np.einsum("mij,mij->mi", w, A)
        a, b = (w @ u)[..., 0], (w @ v)[..., 0]
        nrm = np.hypot(a, b)
        ok = nrm > 1e-12 * np.linalg.norm(w, axis=2)
        nrm = np.where(ok, nrm, 1.0)
        abc = np.stack([a / nrm, b / nrm, rhs / nrm], axis=2)
        full = ok.all(axis=1).tolist()
        edges = e.tolist()
        for q, i in enumerate(rows.tolist()):
            if full[q]:  # the usual case: every edge has a line (the rows as they are)
                out[i].append_made(abc[q], seg[q], [EdgePlane(i, x) for x in edges[q]])
                continue
            keep = ok[q]
            if not np.any(keep):
                continue
            out[i].append_made(abc[q][keep], seg[q][keep],
                               [EdgePlane(i, int(x)) for x in e[q][keep]])
    return out


def line_in_box(abc: np.ndarray, box: tuple[float, float, float, float]) -> np.ndarray:
    """The segment of line A s + B t = C inside the box (x0, y0, x1, y1); (2, 2).

    Falls back to a degenerate segment at the foot of the origin when the line misses the box
    (such a line can match no output edge anyway).
    """
    a, b, c = abc
    x0, y0, x1, y1 = box
    p = np.array([a * c, b * c])  # foot of the perpendicular from the origin
    d = np.array([-b, a])
    # parametric clip of p + t d against the box (Liang-Barsky)
    t0, t1 = -np.inf, np.inf
    for pk, dk, lo, hi in ((p[0], d[0], x0, x1), (p[1], d[1], y0, y1)):
        if abs(dk) < 1e-300:
            if pk < lo or pk > hi:
                return np.array([p, p])
            continue
        ta, tb = (lo - pk) / dk, (hi - pk) / dk
        t0, t1 = max(t0, min(ta, tb)), min(t1, max(ta, tb))
    if t0 > t1:
        return np.array([p, p])
    return np.array([p + t0 * d, p + t1 * d])
