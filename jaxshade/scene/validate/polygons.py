"""Pass 2, per polygon: the arrays of one built polygon (shapes, counts, normals, lit regions).

Each rule is one function raising the one-line :class:`~jaxshade.errors.SceneError`;
:func:`check_polygon_arrays` runs them in order and returns the polygon's vertex count (for the
scene's vertex cap). The geometric rules are :mod:`jaxshade.scene.validate.geometry`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..model import LitRegion, Polygon
from .messages import fail
from .values import check_array, is_int


def check_polygon_arrays(p: Polygon, src: str, w: str, n_lights: int) -> int:
    """Run the per-polygon array rules; return the number of vertices (rings and lit detail)."""
    count = ring_counts(p, src, w)
    uv_counts(p, src, w)
    normals(p, src, w)
    if p.lit is not None:
        count += lit_regions(p.lit, src, w, n_lights)
    return count


def _points_shape(a: Any, src: str, w: str, name: str) -> np.ndarray:
    """An (n, 3) numeric array; finiteness and magnitude are checked in bulk later."""
    if isinstance(a, np.ndarray) and a.ndim == 2 and a.shape[1] == 3 and a.dtype.kind in "fiu":
        return a
    return check_array(a, (None, 3), src, w, name)


def ring_counts(p: Polygon, src: str, w: str) -> int:
    """The outer ring and every hole are (n, 3) arrays of at least 3 vertices; their total."""
    v = _points_shape(p.vertices, src, w, "vertices")
    if len(v) < 3:
        raise fail(src, w, f"fewer than 3 vertices ({len(v)})")
    count = len(v)
    for k, h in enumerate(p.holes):
        h = _points_shape(h, src, w, f"hole {k}")
        if len(h) < 3:
            raise fail(src, w, f"hole {k} has fewer than 3 vertices ({len(h)})")
        count += len(h)
    return count


def uv_counts(p: Polygon, src: str, w: str) -> None:
    """One finite uv per vertex; ``holes_uv`` only with ``uv``, one uv ring per hole."""
    if p.uv is not None:
        uv = check_array(p.uv, (None, 2), src, w, "uv")
        if len(uv) != len(p.vertices):
            raise fail(src, w, f"uv count mismatch: {len(uv)} uv for {len(p.vertices)} vertices")
    if p.holes_uv is None:
        return
    if p.uv is None:
        raise fail(src, w, "holes_uv given without uv")
    if len(p.holes_uv) != len(p.holes):
        raise fail(src, w, f"holes_uv mismatch: {len(p.holes_uv)} rings for {len(p.holes)} holes")
    for k, (h, huv) in enumerate(zip(p.holes, p.holes_uv, strict=True)):
        huv = check_array(huv, (None, 2), src, w, f"holes_uv[{k}]")
        if len(huv) != len(h):
            raise fail(src, w, f"holes_uv mismatch: hole {k} has {len(h)} vertices, {len(huv)} uv")


def normals(p: Polygon, src: str, w: str) -> None:
    """One finite, non-zero normal per vertex (when given)."""
    if p.normals is None:
        return
    nn = check_array(p.normals, (None, 3), src, w, "normals")
    n = len(p.vertices)
    if len(nn) != n:
        raise fail(src, w, f"normals count mismatch: {len(nn)} normals for {n} vertices")
    zero = ~np.any(nn, axis=1)
    if zero.any():
        raise fail(src, w, f"normal {int(np.argmax(zero))} is zero")


def lit_regions(lit: tuple[LitRegion, ...], src: str, w: str, n_lights: int) -> int:
    """Each region names an existing light once; its rings have >= 3 vertices; their total."""
    seen = set()
    count = 0
    for k, region in enumerate(lit):
        lw = f"{w} lit[{k}]"
        if not is_int(region.light) or not 0 <= region.light < n_lights:
            raise fail(
                src, lw, f"light index {region.light!r} out of range (the scene has {n_lights})"
            )
        if region.light in seen:
            raise fail(src, lw, f"light {region.light} listed twice")
        seen.add(region.light)
        for j, (outer, holes) in enumerate(region.polygons):
            for r in (outer, *holes):
                r = check_array(r, (None, 3), src, f"{lw} polygons[{j}]", "ring")
                if len(r) < 3:
                    raise fail(src, f"{lw} polygons[{j}]", f"ring with {len(r)} vertices")
                count += len(r)
    return count
