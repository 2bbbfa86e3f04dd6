"""One chunk of a study: the sunlit fractions of every receiver under a few suns.

This is what a worker runs. The scene arrives once per worker (scattered by the engine) with a
token; what does not change between suns -- the parsed scene without its lights, the
polygons' areas and, for a one-tile scene, the clipper's prepared polygons (frames, planes,
rings, each receiver's edge lines: :func:`~jaxshade.topology.prepared.prepare_polygons`) -- is
kept in :data:`_WORKER_CACHE` under that token, so each chunk costs only the clipper's work
for its suns. All the chunk's suns go to the clipper in one call (one
directional light per sun), which shares the per-scene set-up (polygon frames, planes) among
them; the lit areas per light are the same, bit for bit, as one sun per call. A big site is
also cut into receiver tiles (:mod:`._tiles`); a task is then one tile under one chunk of suns.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from ..errors import InputError
from ..scene.model import DirectionalLight, Scene
from ._tiles import MAX_RECEIVERS_PER_TILE, casters_of, receiver_tiles, sub_scene

if TYPE_CHECKING:  # annotations only: strings, never evaluated (__future__)
    from jaxtyping import Float, Int

FRACTION_SLACK = 1e-9  # lit/area may exceed [0, 1] by rounding; more than this is a bug


@dataclass(frozen=True, eq=False)
class StudyScene:
    """What every worker needs, sent once: the scene, its polygons' areas (scene units², flat
    polygon order), the irradiance given to each sun, a content hash naming it, and the
    receiver tiles (flat indices; one tile of every polygon unless the site is big), and
    whether a chunk's suns share topologies (:mod:`._reuse`; one-tile scenes only)."""

    scene: Scene
    areas: Float[np.ndarray, " N"]
    irradiance: float
    token: str
    tiles: tuple[Int[np.ndarray, " n"], ...]
    reuse: bool = False  # reuse topologies across a chunk's suns (one tile only; _reuse.py)


_WORKER_CACHE: dict[str, StudyScene] = {}
_POLYGONS: dict[str, object] = {}  # token -> the one-tile scene's prepared Polygons


def _cached(payload: StudyScene) -> StudyScene:
    hit = _WORKER_CACHE.get(payload.token)
    if hit is None:
        _WORKER_CACHE.clear()  # one study at a time per worker
        _POLYGONS.clear()
        _WORKER_CACHE[payload.token] = hit = payload
    return hit


def _polygons(st: StudyScene):
    """The prepared polygons of a one-tile study's scene, made once per worker."""
    from ..topology.prepared import prepare_polygons

    got = _POLYGONS.get(st.token)
    if got is None:
        _POLYGONS[st.token] = got = prepare_polygons(st.scene)
    return got


def chunk_fractions(
    payload: StudyScene, directions: Float[np.ndarray, "k 3"], tile: int = 0
) -> Float[np.ndarray, "n k"]:
    """Sunlit fraction (lit area / area) of the receivers of ``tile`` (all polygons for a
    one-tile scene) for each of ``k`` light directions.

    Deterministic: the same inputs give the same bits on any machine running the same
    library versions (no randomness, no dependence on the chunk's neighbours). With
    ``payload.reuse`` the chunk's suns share topologies (:func:`._reuse.reused_fractions`):
    the fractions equal the per-sun clipper's to ≤ 1e-12, and depend on which suns share
    the chunk by rounding only.
    """
    from ..topology import compute_shadows, lit_areas

    st = _cached(payload)
    d = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
    rec = st.tiles[tile]
    if st.reuse and len(st.tiles) == 1:
        from ._reuse import reused_fractions

        return reused_fractions(st, _polygons(st), d)[0]
    polygons = None
    if len(st.tiles) == 1:
        scene, rows, polygons = st.scene, slice(None), _polygons(st)
    else:
        keep = casters_of(st.scene, rec, d)
        scene, rows = sub_scene(st.scene, keep), np.searchsorted(keep, rec)
    lights = tuple(DirectionalLight(direction=v, irradiance=st.irradiance) for v in d)
    scene = replace(scene, lights=lights)
    lit = lit_areas(scene, compute_shadows(scene, polygons=polygons))[rows]
    return lit / st.areas[rec][:, None]


def check_fractions(
    result, n_polygons: int, k: int, where: str
) -> Float[np.ndarray, "N k"]:
    """The checked, clipped fractions a worker returned for a chunk of ``k`` suns.

    Raises ``RuntimeError`` (an internal error: nothing of it is written) unless the result is
    a float array of shape (N, k), finite, and within [0, 1] up to :data:`FRACTION_SLACK`.
    """
    a = np.asarray(result)
    if a.shape != (n_polygons, k) or a.dtype.kind != "f":
        raise RuntimeError(f"{where}: a worker returned {a.dtype} {a.shape}, expected "
                           f"float ({n_polygons}, {k})")
    if not np.all(np.isfinite(a)):
        raise RuntimeError(f"{where}: a worker returned non-finite fractions")
    lo, hi = float(a.min(initial=0.0)), float(a.max(initial=0.0))
    if lo < -FRACTION_SLACK or hi > 1.0 + FRACTION_SLACK:
        raise RuntimeError(f"{where}: a worker returned fractions in [{lo!r}, {hi!r}], "
                           "outside [0, 1]")
    return np.clip(a.astype(np.float64), 0.0, 1.0)


def study_scene(scene: Scene, max_per_tile: int = MAX_RECEIVERS_PER_TILE,
                reuse: bool = False) -> StudyScene:
    """The payload for ``scene``: its areas, an irradiance, a hash of its geometry, its
    receiver tiles of at most ``max_per_tile`` polygons, and ``reuse`` (kept only for a
    one-tile scene: a tiled site's chunks run the clipper per sun).

    Raises ``InputError`` for a scene without polygons (no receivers) or with a polygon of
    zero area (its fraction is undefined).
    """
    import hashlib

    from ..topology import polygon_areas

    flat = scene.flat_polygons()
    if not flat:
        raise InputError(f"{scene.source_path or scene.name}: the scene has no polygons "
                         "(no receivers)")
    areas = np.asarray(polygon_areas(scene), dtype=np.float64)
    bad = np.nonzero(~(areas > 0.0))[0]
    if bad.size:
        oi, pi, _, _ = flat[int(bad[0])]
        raise InputError(f"{scene.source_path or scene.name}: polygon {pi} of object "
                         f"{scene.objects[oi].name!r} has zero area (no sunlit fraction)")
    irr = next((float(lt.irradiance) for lt in scene.lights
                if isinstance(lt, DirectionalLight)), 1.0)
    h = hashlib.sha256()
    for oi, pi, poly, _ in flat:
        h.update(f"{scene.objects[oi].name}:{pi}:{int(poly.two_sided)}".encode())
        for ring in poly.rings:
            h.update(np.ascontiguousarray(ring, dtype=np.float64).tobytes())
            h.update(b"|")
    tiles = receiver_tiles(scene, max_per_tile)
    for t in tiles:  # the token names what a worker caches: the scene and its tiles
        h.update(b"tile" + np.ascontiguousarray(t, dtype=np.int64).tobytes())
    reuse = bool(reuse) and len(tiles) == 1
    h.update(b"reuse" if reuse else b"per-sun")
    return StudyScene(scene=scene, areas=areas, irradiance=irr, token=h.hexdigest(),
                      tiles=tiles, reuse=reuse)
