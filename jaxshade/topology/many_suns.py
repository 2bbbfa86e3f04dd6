"""Lit areas of a directional light's topology at many other directions at once (numpy).

A LIT fragment's vertices are each the intersection of three planes (:mod:`.types`): the
receiver's, and two that are FIXED or SHADOW planes of the light (through an occluder edge
a → b, normal (b − a) × d). Moving the sun moves only the SHADOW planes, so the same labels
give the lit region under another direction d, as long as the discrete structure holds
(:mod:`.arrangement` decides that). This evaluates many (receiver, direction) pairs in one
array pass: the planes as :func:`.recompute.plane_equations` builds them (unit normals, about
``topo.origin``), Cramer's rule as :func:`.recompute.solve_vertices`, and each ring's area as
:func:`.measure.lit_areas` takes it (Newell's sum about the ring's first vertex, against the
receiver's unit normal).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .polygon_data import cross
from .recompute import directional_shadow_planes, unit_planes
from .types import LIT, SHADOW, Topology

if TYPE_CHECKING:  # annotations only: strings, never evaluated (__future__)
    from jaxtyping import Float, Int


@dataclass(frozen=True, eq=False)
class LitLabels:
    """Per (receiver, light) of a topology, its LIT vertices in ring order: ``verts[key]`` the
    vertex indices, ``nxt[key]`` and ``first[key]`` (positions in that list) the next vertex of
    the same ring and the ring's first vertex."""

    verts: dict[tuple[int, int], np.ndarray]
    nxt: dict[tuple[int, int], np.ndarray]
    first: dict[tuple[int, int], np.ndarray]


def lit_labels(topo: Topology) -> LitLabels:
    """The LIT vertices of every (receiver, light) of ``topo``, grouped (see :class:`LitLabels`)."""
    verts: dict = {}
    nxt: dict = {}
    first: dict = {}
    for f in np.flatnonzero(topo.frag_kind == LIT).tolist():
        key = (int(topo.frag_polygon[f]), int(topo.frag_light[f]))
        vl, nl, fl = verts.setdefault(key, []), nxt.setdefault(key, []), first.setdefault(key, [])
        for r in range(int(topo.frag_ring_start[f]), int(topo.frag_ring_start[f + 1])):
            a, b = int(topo.ring_start[r]), int(topo.ring_start[r + 1])
            base = sum(len(x) for x in vl)
            k = b - a
            vl.append(np.arange(a, b))
            nl.append(base + (np.arange(k) + 1) % k)
            fl.append(np.full(k, base))
    cat = {key: np.concatenate(v) for key, v in verts.items()}
    return LitLabels(verts=cat, nxt={k: np.concatenate(v) for k, v in nxt.items()},
                     first={k: np.concatenate(v) for k, v in first.items()})


def _planes_at(topo: Topology, rows: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit normals (E, 3) and offsets (E,) about ``topo.origin`` of planes ``rows`` (E,), the
    SHADOW ones for travel directions ``d`` (E, 3) (one per row)."""
    p = topo.planes
    o = topo.origin
    m = p.fixed[rows, :3].copy()
    q = p.fixed[rows, 3] - m @ o
    sh = p.kind[rows] == SHADOW
    if np.any(sh):  # as plane_equations builds them, each row's direction its own
        m[sh], q[sh] = directional_shadow_planes(p.a[rows[sh]] - o, p.b[rows[sh]] - o, d[sh])
    return unit_planes(m, q)


def lit_areas_at(
    topo: Topology,
    labels: LitLabels,
    normals: Float[np.ndarray, "N 3"],
    jobs: list[tuple[int, int, Int[np.ndarray, " s"]]],
    directions: Float[np.ndarray, "S 3"],
) -> Float[np.ndarray, " P"]:
    """Lit area (scene units²) of receiver i under each direction of ``directions[suns]``, for
    every job ``(i, k, suns)``: receiver i's LIT fragments of light k of ``topo``, their planes
    rebuilt for each of those suns. ``normals`` are the receivers' unit front normals. Returns
    the areas of all jobs' suns, concatenated in job order. A vertex whose three planes are
    (nearly) parallel has no position: the caller decided validity, so that is a bug (raised
    as ``RuntimeError``).
    """
    vv, ss, nx, fs, owner, recv = [], [], [], [], [], []
    e0, p0 = 0, 0
    for i, k, suns in jobs:
        ns = int(suns.size)
        verts = labels.verts.get((i, k))
        if verts is None or ns == 0:  # nothing lit under the representative sun
            owner.append(np.zeros(0, np.int64))
            p0 += ns
            continue
        nv = verts.size
        vv.append(np.tile(verts, ns))
        ss.append(np.repeat(suns, nv))
        base = e0 + nv * np.arange(ns)[:, None]
        nx.append((base + labels.nxt[(i, k)][None, :]).ravel())
        fs.append((base + labels.first[(i, k)][None, :]).ravel())
        owner.append(np.repeat(p0 + np.arange(ns), nv))
        recv.append(np.full(ns * nv, i))
        e0 += ns * nv
        p0 += ns
    out = np.zeros(p0)
    if e0 == 0:
        return out
    vv, ss = np.concatenate(vv), np.concatenate(ss)
    vp = topo.vertex_planes[vv]
    d = directions[ss]
    m1, q1 = _planes_at(topo, vp[:, 0], d)
    m2, q2 = _planes_at(topo, vp[:, 1], d)
    m3, q3 = _planes_at(topo, vp[:, 2], d)
    c23, c31, c12 = cross(m2, m3), cross(m3, m1), cross(m1, m2)
    det = np.einsum("ij,ij->i", m1, c23)
    if not np.all(np.abs(det) > 1e-12):
        raise RuntimeError("lit_areas_at: a reused vertex has a singular 3x3 system")
    x = (q1[:, None] * c23 + q2[:, None] * c31 + q3[:, None] * c12) / det[:, None] + topo.origin
    nx, fs = np.concatenate(nx), np.concatenate(fs)
    r0, r1 = x - x[fs], x[nx] - x[fs]
    contrib = 0.5 * np.einsum("ij,ij->i", cross(r0, r1), normals[np.concatenate(recv)])
    return out + np.bincount(np.concatenate(owner), weights=contrib, minlength=p0)
