"""The plane geometry the polygon rules share: flattened rings, best-fit planes, in-plane frames.

Every ring of every polygon is flattened into one (N, 3) point array (:class:`Rings`), fitted
with a least-squares plane in batches of equal vertex count (:class:`RingFits`); each polygon's
outer-ring plane gives it a 2-D frame (:class:`Frames`) in which simplicity and the uv map are
tested. numpy float64 throughout.
"""

from __future__ import annotations

import dataclasses
import re
from collections import defaultdict
from typing import TYPE_CHECKING

import numpy as np

from ..model import Polygon
from .messages import vec

if TYPE_CHECKING:  # annotations only: strings, never evaluated (__future__)
    from jaxtyping import Float, Int


class Rings:
    """Every ring of every polygon, flattened for vectorised checks.

    Attributes:
        rings: the rings as float64 arrays, outer ring first per polygon.
        poly: (R,) polygon index of each ring; ``k``: (R,) 0 for an outer ring, hole index + 1.
        pts: (N, 3) all vertices; ``start``/``lens``: (R,) where each ring starts, its length;
        ring_of: (N,) ring of each vertex; ``nxt``: (N,) index of the next vertex of its ring.
    """

    def __init__(self, polys: list[Polygon]):
        self.rings: list[np.ndarray] = []
        poly, k = [], []
        for i, p in enumerate(polys):
            for kk, r in enumerate(p.rings):
                self.rings.append(np.asarray(r, dtype=np.float64))
                poly.append(i)
                k.append(kk)
        self.poly, self.k = np.array(poly, dtype=np.int64), np.array(k, dtype=np.int64)
        lens = np.array([len(r) for r in self.rings], dtype=np.int64)
        self.start = np.concatenate([[0], np.cumsum(lens)[:-1]]).astype(np.int64)
        self.lens = lens
        self.pts = np.concatenate(self.rings) if self.rings else np.zeros((0, 3))
        self.ring_of = np.repeat(np.arange(len(self.rings)), lens)
        nxt = np.arange(len(self.pts)) + 1
        nxt[self.start + lens - 1] = self.start
        self.nxt = nxt

    def label(self, r: int) -> str:
        """``""`` for an outer ring, ``"hole k: "`` for hole k (a message prefix)."""
        return "" if self.k[r] == 0 else f"hole {self.k[r] - 1}: "

    def newell(self) -> Float[np.ndarray, "R 3"]:
        """Newell's (unnormalised) normal of every ring: twice the area along the normal."""
        r = self.pts - self.pts[self.start][self.ring_of]
        c = np.cross(r, r[self.nxt])
        return np.add.reduceat(c, self.start, axis=0) if len(c) else np.zeros((0, 3))

    def by_length(self) -> dict[int, Int[np.ndarray, " k"]]:
        """Ring indices grouped by vertex count (for batched fits)."""
        groups: dict[int, list[int]] = defaultdict(list)
        for ri, m in enumerate(self.lens):
            groups[int(m)].append(ri)
        return {m: np.array(ris) for m, ris in groups.items()}


@dataclasses.dataclass(frozen=True)
class RingFits:
    """Least-squares plane and principal line of every ring, (R, ...) arrays.

    ``normal`` is oriented like the Newell normal (the front); ``width`` is the distance of the
    farthest vertex from the best-fit line, ``dev`` from the best-fit plane (vertex ``worst``).
    """

    normal: Float[np.ndarray, "R 3"]
    centre: Float[np.ndarray, "R 3"]
    width: Float[np.ndarray, " R"]
    dev: Float[np.ndarray, " R"]
    worst: Int[np.ndarray, " R"]

    @classmethod
    def of(cls, rings: Rings, newell: Float[np.ndarray, "R 3"]) -> RingFits:
        n = len(rings.rings)
        normal, centre = np.zeros((n, 3)), np.zeros((n, 3))
        width, dev, worst = np.zeros(n), np.zeros(n), np.zeros(n, dtype=np.int64)
        for m, ris in rings.by_length().items():
            P = rings.pts[rings.start[ris][:, None] + np.arange(m)[None, :]]  # (k, m, 3)
            c = P.mean(axis=1)
            Q = P - c[:, None, :]
            _, vecs = np.linalg.eigh(np.einsum("kmi,kmj->kij", Q, Q))
            nrm = vecs[:, :, 0]
            sgn = np.sign(np.einsum("ki,ki->k", nrm, newell[ris]))
            nrm = nrm * np.where(sgn == 0, 1.0, sgn)[:, None]
            d = np.abs(np.einsum("kmi,ki->km", Q, nrm))
            normal[ris], centre[ris] = nrm, c
            worst[ris], dev[ris] = d.argmax(axis=1), d.max(axis=1)
            width[ris] = np.abs(np.einsum("kmi,ki->km", Q, vecs[:, :, 1])).max(axis=1)
        return cls(normal, centre, width, dev, worst)


_POINT_RE = re.compile(r"\[([-+0-9.eE]+)\s+([-+0-9.eE]+)\]")


@dataclasses.dataclass(frozen=True)
class Frames:
    """Each polygon's plane (its outer ring's fit) with orthonormal in-plane axes e1 × e2 = n.

    All (P, 3) arrays, polygon order.
    """

    normal: Float[np.ndarray, "P 3"]
    centre: Float[np.ndarray, "P 3"]
    e1: Float[np.ndarray, "P 3"]
    e2: Float[np.ndarray, "P 3"]

    @classmethod
    def of(cls, normal: Float[np.ndarray, "P 3"], centre: Float[np.ndarray, "P 3"]) -> Frames:
        helper = np.where(np.abs(normal[:, :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]])
        e1 = np.cross(helper, normal)
        e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
        return cls(normal, centre, e1, np.cross(normal, e1))

    def to2d(self, i: int, pts: Float[np.ndarray, "m 3"]) -> Float[np.ndarray, "m 2"]:
        """Points of polygon i's plane in its 2-D frame."""
        q = pts - self.centre[i]
        return np.stack([q @ self.e1[i], q @ self.e2[i]], axis=-1)

    def to2d_batch(
        self, ids: Int[np.ndarray, " k"], pts: Float[np.ndarray, "k m 3"]
    ) -> Float[np.ndarray, "k m 2"]:
        """:meth:`to2d` for k polygons with m points each."""
        Q = pts - self.centre[ids][:, None, :]
        return np.stack(
            [np.einsum("kmi,ki->km", Q, self.e1[ids]), np.einsum("kmi,ki->km", Q, self.e2[ids])],
            axis=-1,
        )

    def where_3d(self, i: int, reason: str) -> str:
        """A shapely validity reason with its 2-D point ``[x y]`` written as 3-D ``near [..]``."""
        m = _POINT_RE.search(reason)
        if m:
            xy = float(m[1]), float(m[2])
            p = self.centre[i] + xy[0] * self.e1[i] + xy[1] * self.e2[i]
            return f"{reason.split('[')[0]} near {vec(p)}"
        return reason
