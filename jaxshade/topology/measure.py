"""Areas and the shadowed scene, from a topology's exact (recomputed) vertices."""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING, Any

import numpy as np

from ..scene.model import LitRegion, Scene, SceneObject, newell_normals, row_dots, row_norms
from .ragged import sorted_unique
from .types import LIT, Topology

if TYPE_CHECKING:  # annotations only: strings, never evaluated (__future__)
    from collections.abc import Sequence

    from jaxtyping import Float

    from .events import OneSidedDerivative, TopologyEvent


def fragment_polygons(
    topo: Topology, f: int, xyz: Float[np.ndarray, "V 3"] | None = None
) -> list[Float[np.ndarray, "k 3"]]:
    """The rings of fragment f as (k, 3) arrays (outer first, counter-clockwise seen from the
    receiver's front; holes clockwise), from ``xyz`` (default ``topo.vertex_xyz``)."""
    xyz = topo.vertex_xyz if xyz is None else xyz
    return [xyz[idx] for idx in topo.rings_of(f)]


def _unit(n: np.ndarray) -> np.ndarray:
    """Each row over its norm (:func:`~jaxshade.scene.row_norms`: each row's
    :func:`~jaxshade.scene.norm3`, so the polygon-by-polygon formula's numbers)."""
    return n / row_norms(n)[:, None] if len(n) else n


def _half_dots(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """0.5 a_i·b_i for every row (:func:`~jaxshade.scene.row_dots`: each row's
    :func:`~jaxshade.scene.dot3`, so the polygon-by-polygon formula's numbers)."""
    return 0.5 * row_dots(a, b)


def polygon_areas(scene: Scene) -> Float[np.ndarray, " N"]:
    """Area of every polygon (outer ring minus holes), scene units², flat_polygons order."""
    polys = [poly for _, _, poly, _ in scene.flat_polygons()]
    rings = [r for p in polys for r in (p.vertices, *p.holes)]
    per = np.asarray([1 + len(p.holes) for p in polys], dtype=np.int64)  # rings per polygon
    owner = np.repeat(np.arange(len(polys)), per)
    nr = newell_normals(rings)
    outer = np.concatenate([[0], np.cumsum(per)[:-1]]).astype(np.int64)
    n = _unit(nr[outer])
    signed = _half_dots(nr, n[owner])
    out = np.abs(signed[outer])
    for i, p in enumerate(polys):  # holes subtract (rare: a loop is fine)
        for q in range(1, 1 + len(p.holes)):
            out[i] -= abs(signed[outer[i] + q])
    return out


def lit_areas(
    scene: Scene, topo: Topology, xyz: Float[np.ndarray, "V 3"] | None = None
) -> Float[np.ndarray, "N K"]:
    """Lit area of every polygon for every light (sum over its LIT fragments), scene units².

    Computed from ``xyz`` (default ``topo.vertex_xyz``, the exact vertices), signed so that
    holes subtract. An area light's column is the area that sees the *whole* emitter
    (:func:`.emitter.fully_lit_parts`, computed here from the scene: area lights make no LIT
    fragments).
    """
    xyz = topo.vertex_xyz if xyz is None else xyz
    flat = scene.flat_polygons()
    out = np.zeros((len(flat), len(scene.lights)))
    for k, parts in _area_parts(scene).items():
        for g, polys in parts.items():
            out[g, k] = sum(_ring_area(o, flat[g][2]) - sum(_ring_area(h, flat[g][2]) for h in hs)
                            for o, hs in polys)  # fmt: skip
    frags = np.nonzero(topo.frag_kind == LIT)[0]
    if frags.size == 0:
        return out
    ring_ids = [np.arange(topo.frag_ring_start[f], topo.frag_ring_start[f + 1]) for f in frags]
    rr = np.concatenate(ring_ids)
    rings = [xyz[topo.ring_start[r] : topo.ring_start[r + 1]] for r in rr.tolist()]
    recv = topo.frag_polygon[frags]
    lit_polys = sorted_unique(recv)
    normals = _unit(newell_normals([flat[i][2].vertices for i in lit_polys.tolist()]))
    owner = np.repeat(recv, [ids.size for ids in ring_ids])
    nr = newell_normals(rings)
    signed = _half_dots(nr, normals[np.searchsorted(lit_polys, owner)])
    pos, signed = 0, signed.tolist()
    poly, light = topo.frag_polygon.tolist(), topo.frag_light.tolist()
    for f, ids in zip(frags.tolist(), ring_ids, strict=True):
        out[poly[f], light[f]] += sum(signed[pos : pos + ids.size])
        pos += ids.size
    return out


def _area_parts(scene: Scene) -> dict[int, dict[int, list]]:
    """Per area light, :func:`.emitter.fully_lit_parts`."""
    from ..scene.model import AreaLight
    from .emitter import fully_lit_parts
    from .polygon_data import poly_data

    ks = [k for k, lt in enumerate(scene.lights) if isinstance(lt, AreaLight)]
    if not ks:
        return {}
    pd = poly_data(scene)
    return {k: fully_lit_parts(scene, k, pd) for k in ks}


def _ring_area(ring: np.ndarray, poly) -> float:
    """|area| of a ring in ``poly``'s plane (Newell's normal against the polygon's)."""
    n = newell_normals([poly.vertices])[0]
    return abs(0.5 * float(newell_normals([ring])[0] @ (n / np.linalg.norm(n))))


def shadowed_scene(scene: Scene, topo: Topology) -> Scene:
    """The scene with every polygon's ``lit`` detail (one LitRegion per light, possibly empty),
    from the exact vertices (scene-format.md, "Shadowed scene"); for an area light, the part
    that sees the whole emitter (:func:`.emitter.fully_lit_parts`)."""
    per: dict[tuple[int, int], list] = {}
    for k, parts in _area_parts(scene).items():
        for g, polys in parts.items():
            per[(g, k)] = [(o.copy(), tuple(h.copy() for h in hs)) for o, hs in polys]
    for f in np.nonzero(topo.frag_kind == LIT)[0]:
        rings = fragment_polygons(topo, int(f))
        key = (int(topo.frag_polygon[f]), int(topo.frag_light[f]))
        per.setdefault(key, []).append((rings[0].copy(), tuple(r.copy() for r in rings[1:])))
    objs, gi = [], 0
    for obj in scene.objects:
        polys = []
        for poly in obj.polygons:
            lit = tuple(LitRegion(light=k, polygons=tuple(per.get((gi, k), ())))
                        for k in range(len(scene.lights)))
            polys.append(replace(poly, lit=lit))
            gi += 1
        objs.append(SceneObject(name=obj.name, material=obj.material, polygons=tuple(polys)))
    return replace(scene, objects=tuple(objs))


def areas_document(
    scene: Scene,
    shadows: Topology,
    d_lit: Float[np.ndarray, "N K 3"] | None = None,
    *,
    d_object: Float[np.ndarray, "N K 6"] | None = None,
    obj: str | None = None,
    events: Sequence[TopologyEvent] | None = None,
    one_sided: Sequence[OneSidedDerivative] = (),
) -> dict[str, Any]:
    """Every polygon's area and lit area per light, as ``jaxshade areas --json`` prints it.

    ``shadows`` is :func:`jaxshade.compute_shadows` ``(scene)``. Returns
    ``{"polygons": [{"object": name, "index": i, "area": A, "lit": [A_0, A_1, ...]}, ...]}``
    (``docs/cli.md``), areas in scene units², polygons in scene order. With ``d_lit``
    (N, K, 3) (:func:`jaxshade.rendering.lit_area.lit_area_gradients`) each row also has
    ``"d_lit": [[∂A_k/∂x, ∂A_k/∂y, ∂A_k/∂z] per light k]``; with ``d_object`` (N, K, 6), the
    derivatives with respect to object ``obj``'s translation and rotation vector,
    ``"d_object": [[∂A_k/∂tx, ..., ∂A_k/∂rz] per light k]`` and the document's ``"object"``.
    ``events`` (:func:`jaxshade.lit_area_derivatives`) become the document's ``"events"``, and
    each :class:`~jaxshade.topology.events.OneSidedDerivative` of ``one_sided`` an entry of
    its polygon's ``"one_sided"`` list (``docs/formats.md``).
    """
    la = lit_areas(scene, shadows).tolist()  # Python floats, as float() of each
    pa = polygon_areas(scene).tolist()
    dl = None if d_lit is None else np.asarray(d_lit).tolist()
    do = None if d_object is None else np.asarray(d_object).tolist()
    sided: dict[int, list[dict]] = {}
    for entry in one_sided:
        sided.setdefault(entry.polygon, []).append(entry.as_dict())
    names = [o.name for o in scene.objects]
    rows = []
    for g, (oi, pi, _, _) in enumerate(scene.flat_polygons()):
        row = {"object": names[oi], "index": pi, "area": pa[g], "lit": la[g]}
        if dl is not None:
            row["d_lit"] = dl[g]
        if do is not None:
            row["d_object"] = do[g]
        if g in sided:
            row["one_sided"] = sided[g]
        rows.append(row)
    doc: dict[str, Any] = {"polygons": rows}
    if obj is not None:
        doc["object"] = obj
    if events is not None:
        doc["events"] = [ev.as_dict() for ev in events]
    return doc
