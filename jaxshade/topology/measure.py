"""Areas and the shadowed scene, from a topology's exact (recomputed) vertices."""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np
from jaxtyping import Float

from ..scene import LitRegion, Scene, SceneObject, newell_normal
from .types import LIT, Topology


def fragment_polygons(
    topo: Topology, f: int, xyz: Float[np.ndarray, "V 3"] | None = None
) -> list[Float[np.ndarray, "k 3"]]:
    """The rings of fragment f as (k, 3) arrays (outer first, counter-clockwise seen from the
    receiver's front; holes clockwise), from ``xyz`` (default ``topo.vertex_xyz``)."""
    xyz = topo.vertex_xyz if xyz is None else xyz
    return [xyz[idx] for idx in topo.rings_of(f)]


def _signed_area(ring: np.ndarray, n: np.ndarray) -> float:
    return 0.5 * float(newell_normal(ring) @ n)


def polygon_areas(scene: Scene) -> Float[np.ndarray, " N"]:
    """Area of every polygon (outer ring minus holes), scene units², flat_polygons order."""
    out = []
    for _, _, poly, _ in scene.flat_polygons():
        n = newell_normal(poly.vertices)
        n = n / np.linalg.norm(n)
        a = abs(_signed_area(poly.vertices, n))
        a -= sum(abs(_signed_area(h, n)) for h in poly.holes)
        out.append(a)
    return np.asarray(out)


def lit_areas(
    scene: Scene, topo: Topology, xyz: Float[np.ndarray, "V 3"] | None = None
) -> Float[np.ndarray, "N K"]:
    """Lit area of every polygon for every light (sum over its LIT fragments), scene units².

    Computed from ``xyz`` (default ``topo.vertex_xyz``, the exact vertices), signed so that
    holes subtract.
    """
    flat = scene.flat_polygons()
    out = np.zeros((len(flat), len(scene.lights)))
    normals = {}
    for f in np.nonzero(topo.frag_kind == LIT)[0]:
        i = int(topo.frag_polygon[f])
        if i not in normals:
            n = newell_normal(flat[i][2].vertices)
            normals[i] = n / np.linalg.norm(n)
        a = sum(_signed_area(r, normals[i]) for r in fragment_polygons(topo, int(f), xyz))
        out[i, int(topo.frag_light[f])] += a
    return out


def shadowed_scene(scene: Scene, topo: Topology) -> Scene:
    """The scene with every polygon's ``lit`` detail (one LitRegion per light, possibly empty),
    from the exact vertices (scene-format.md, "Shadowed scene")."""
    per: dict[tuple[int, int], list] = {}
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
    scene: Scene, shadows: Topology, d_lit: Float[np.ndarray, "N K 3"] | None = None
) -> dict[str, Any]:
    """Every polygon's area and lit area per light, as ``jaxshade areas --json`` prints it.

    ``shadows`` is :func:`jaxshade.compute_shadows` ``(scene)``. Returns
    ``{"polygons": [{"object": name, "index": i, "area": A, "lit": [A_0, A_1, ...]}, ...]}``
    (``shared/spec/cli.md``), areas in scene units², polygons in scene order. With ``d_lit``
    (N, K, 3) (:func:`jaxshade.lit_area.lit_area_gradients`) each row also has
    ``"d_lit": [[∂A_k/∂x, ∂A_k/∂y, ∂A_k/∂z] per light k]``.
    """
    la = lit_areas(scene, shadows)
    pa = polygon_areas(scene)
    rows = []
    for g, (oi, pi, _, _) in enumerate(scene.flat_polygons()):
        row = {"object": scene.objects[oi].name, "index": pi, "area": float(pa[g]),
               "lit": [float(x) for x in la[g]]}
        if d_lit is not None:
            row["d_lit"] = [[float(v) for v in d_lit[g, k]] for k in range(la.shape[1])]
        rows.append(row)
    return {"polygons": rows}
