"""Receiver tiles for big sites: a task's receivers, and the casters that can shade them.

A tile is a run of receivers that lie together (ordered along a Morton curve of their
centroids in x, y). For a tile and a chunk of suns the worker clips a *sub-scene*: the tile's
polygons plus every polygon whose projection along some sun of the chunk overlaps the tile's
projected bounding box (padded) — a superset of the clipper's own candidates for each receiver
(``topology._build.candidates``: overlapping projected bounding boxes), so a receiver's shadow
is the same in the sub-scene as in the whole scene.
"""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np

from ..scene.model import Scene, SceneObject

if TYPE_CHECKING:  # annotations only: strings, never evaluated (__future__)
    from jaxtyping import Float, Int

MAX_RECEIVERS_PER_TILE = 20_000  # the 721- and 10,001-polygon sites stay one tile
PAD = 1e-6  # × scene diagonal, around the projected boxes (the clipper pads by 1e-9)


def _outer_rings(scene: Scene) -> tuple[Float[np.ndarray, "V 3"], Int[np.ndarray, " N"]]:
    rings = [p.vertices for _, _, p, _ in scene.flat_polygons()]
    starts = np.cumsum([0] + [len(r) for r in rings[:-1]])
    return np.concatenate(rings).astype(np.float64), starts.astype(np.int64)


def receiver_tiles(scene: Scene, max_per_tile: int = MAX_RECEIVERS_PER_TILE
                   ) -> tuple[Int[np.ndarray, " n"], ...]:
    """The polygons (flat indices, each tile sorted) in ⌈N / max_per_tile⌉ tiles of nearly
    equal size, cut from the Morton order of their centroids. Deterministic."""
    if not (isinstance(max_per_tile, int) and max_per_tile >= 1):
        raise ValueError(f"receiver_tiles(max_per_tile={max_per_tile!r}): must be an int >= 1")
    v, st = _outer_rings(scene)
    n = len(st)
    n_tiles = -(-n // max_per_tile)
    if n_tiles <= 1:
        return (np.arange(n, dtype=np.int64),)
    c = np.add.reduceat(v, st, axis=0) / np.diff(np.append(st, len(v)))[:, None]
    lo, hi = c[:, :2].min(axis=0), c[:, :2].max(axis=0)
    q = np.floor((c[:, :2] - lo) / np.maximum(hi - lo, 1e-300) * 65535).astype(np.uint64)
    code = np.zeros(n, dtype=np.uint64)
    for b in range(16):
        for axis in range(2):
            code |= ((q[:, axis] >> np.uint64(b)) & np.uint64(1)) << np.uint64(2 * b + axis)
    order = np.lexsort((np.arange(n), code))
    return tuple(np.sort(part) for part in np.array_split(order, n_tiles))


def _frame(d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    axis = np.zeros(3)
    axis[int(np.argmin(np.abs(d)))] = 1.0
    e1 = np.cross(axis, d)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(d, e1)


def casters_of(scene: Scene, tile: Int[np.ndarray, " n"], directions: Float[np.ndarray, "k 3"]
               ) -> Int[np.ndarray, " m"]:
    """The tile's polygons and every polygon that may shade one of them under one of the
    directions (sorted flat indices)."""
    v, st = _outer_rings(scene)
    pad = PAD * scene.diagonal
    keep = np.zeros(len(st), dtype=bool)
    keep[tile] = True
    for d in np.asarray(directions, dtype=np.float64).reshape(-1, 3):
        e1, e2 = _frame(d / np.linalg.norm(d))
        x, y = v @ e1, v @ e2
        x0, x1 = np.minimum.reduceat(x, st), np.maximum.reduceat(x, st)
        y0, y1 = np.minimum.reduceat(y, st), np.maximum.reduceat(y, st)
        bx0, bx1 = x0[tile].min() - pad, x1[tile].max() + pad
        by0, by1 = y0[tile].min() - pad, y1[tile].max() + pad
        keep |= (x1 >= bx0) & (x0 <= bx1) & (y1 >= by0) & (y0 <= by1)
    return np.nonzero(keep)[0]


def sub_scene(scene: Scene, keep: Int[np.ndarray, " m"]) -> Scene:
    """``scene`` with only the polygons ``keep`` (sorted flat indices), objects and order kept
    (objects left empty are dropped); its flat index j is ``keep[j]`` of ``scene``."""
    want = set(int(i) for i in keep)
    objs, g = [], 0
    for obj in scene.objects:
        polys = []
        for p in obj.polygons:
            if g in want:
                polys.append(p)
            g += 1
        if polys:
            objs.append(SceneObject(name=obj.name, material=obj.material, polygons=tuple(polys)))
    return replace(scene, objects=tuple(objs))
