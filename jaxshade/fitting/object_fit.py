"""Recover an object's pose from an image: ``fit_object`` (what ``jaxshade fit-object`` runs).

The unknowns are one object's motion (:class:`~jaxshade.rendering.params.ObjectMotion`: translation,
axis-angle rotation, log scale about its vertex centroid), starting at the identity; the fit is
:func:`jaxshade.fit`'s (a fixed-topology optimistix solve inside the clipper's topology
refresh, the verdict of :mod:`jaxshade.fitting.verdict`). The search mirrors ``fit-light``'s
(:mod:`jaxshade.fitting.search`): ``local`` fits from the identity only; ``global`` fits from a
set of starts spread over plausible poses (:func:`pose_starts`: translations up to
``reach`` × the object's size, rotations up to 0.5 rad) and keeps the best; ``auto`` runs
local, then global when the verdict is not ``converged``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..errors import FitError
from ..rendering.params import RenderParams, params_from_scene, with_motions
from ..scene.model import Scene
from ..scene.rigid import object_index
from .parameterisations import Identity
from .search import LocalSearch, SearchResult, search_fit
from .search_stages import Minimum
from .select import Selection

PARTS = ("translation", "rotation", "scale")
_LEAF = {"translation": "translation", "rotation": "rotation", "scale": "log_scale"}
SEARCHES = ("auto", "local", "global")


def fit_parts(text: str | None) -> tuple[str, ...]:
    """``--fit``'s value as distinct names from :data:`PARTS` (default translation, rotation);
    ``ValueError`` names the problem."""
    if text is None:
        return ("translation", "rotation")
    words = tuple(w.strip() for w in text.split(",") if w.strip())
    if not words or any(w not in PARTS for w in words) or len(set(words)) != len(words):
        raise ValueError(f"expected distinct names from {', '.join(PARTS)}, got {text!r}")
    return tuple(w for w in PARTS if w in words)  # canonical order


def select_object_motion(i: int, parts: tuple[str, ...]) -> Selection:
    """Object ``i``'s motion components ``parts`` (tuple, in :data:`PARTS` order: translation
    (3,) scene units, rotation (3,) radians, log scale ()), each with ``Identity()``."""
    parts = fit_parts(",".join(parts))
    name = f"select_object_motion({i}, {','.join(parts)})"

    def fn(p: RenderParams):
        if not 0 <= i < len(p.motions):
            raise IndexError(f"{name}: the params have {len(p.motions)} motions "
                             f"(params_from_scene(scene, motions=True))")  # fmt: skip
        m = p.motions[i]
        return tuple(getattr(m, _LEAF[w]) for w in parts)

    return Selection(name, fn, tuple(Identity() for _ in parts), True)


@dataclass(frozen=True)
class ObjectFit:
    """A fitted pose: ``translation`` (3,), ``rotation`` (3,) radians, ``scale`` of object
    ``name`` (index ``index``); ``search``: the :class:`SearchResult` (its ``best`` is the
    :class:`FitResult`, ``verdict`` the verdict); ``scene``: the scene with the object moved."""

    name: str
    index: int
    translation: np.ndarray
    rotation: np.ndarray
    scale: float
    search: SearchResult
    scene: Scene


def pose_starts(scene: Scene, i: int, parts: tuple[str, ...], n: int, reach: float = 0.5,
                seed: int = 0) -> list[dict[str, np.ndarray]]:  # fmt: skip
    """``n`` starting poses (scrambled Sobol): translations within ± ``reach`` × the object's
    bounding-box diagonal per axis, rotations within ± 0.5 rad per axis, log scales within
    ± 0.2; components not in ``parts`` stay at the identity."""
    pts = np.concatenate([r for p in scene.objects[i].polygons for r in p.rings])
    size = float(np.linalg.norm(pts.max(axis=0) - pts.min(axis=0)))
    m = max(int(np.ceil(np.log2(max(n, 1)))), 0)  # a power of 2 keeps Sobol's balance
    from scipy.stats import qmc  # here: importing scipy.stats costs ~1.4 s

    u = qmc.Sobol(7, scramble=True, seed=seed).random_base2(m)[:n] * 2.0 - 1.0
    out = []
    for row in u:
        out.append({
            "translation": row[:3] * reach * size if "translation" in parts else np.zeros(3),
            "rotation": row[3:6] * 0.5 if "rotation" in parts else np.zeros(3),
            "scale": np.float64(row[6] * 0.2) if "scale" in parts else np.float64(0.0),
        })
    return out


def _at_pose(params: RenderParams, i: int, pose: dict[str, np.ndarray]) -> RenderParams:
    import equinox as eqx
    import jax.numpy as jnp

    m = params.motions[i]
    dt = m.translation.dtype
    return eqx.tree_at(lambda p: (p.motions[i].translation, p.motions[i].rotation,
                                  p.motions[i].log_scale), params,
                       (jnp.asarray(pose["translation"], dt), jnp.asarray(pose["rotation"], dt),
                        jnp.asarray(pose["scale"], dt)))  # fmt: skip


def _multi_start(renderer, params0, target, select, starts, noise_sigma, prior, callback):
    """Local fits from every start (and the ``prior`` minima), best first."""
    t0 = time.perf_counter()
    minima = list(prior)
    for p in starts:
        try:
            r = renderer.refresh(p)
            # many starts share one compiled step: the default XLA options, not the
            # one-off local fit's fastest compile
            out = search_fit(r, p, target, select=select, search=LocalSearch(prefer=None),
                             noise_sigma=noise_sigma, callback=callback)  # fmt: skip
            minima.extend(out.minima)
        except (FitError, ValueError) as e:  # a start whose topology is degenerate
            minima.append(Minimum(None, float("inf"), None, None, str(e)))
    ok = sorted((m for m in minima if m.fit is not None), key=lambda m: m.loss)
    if not ok:
        raise FitError(f"fit_object: every start failed: {minima[0].error}", None)
    rest = [m for m in minima if m.fit is None]
    best = ok[0]
    return SearchResult(best.fit, best.verdict, "global", True, len(starts),
                        time.perf_counter() - t0, tuple(ok + rest))


def fit_object(
    scene: Scene,
    target: np.ndarray,
    name: str | int,
    *,
    parts: tuple[str, ...] = ("translation", "rotation"),
    search: str = "auto",
    noise_sigma: float | None = None,
    starts: int = 8,
    dtype=None,
    callback=None,
) -> ObjectFit:
    """Recover object ``name``'s motion from ``target`` (H, W, 3), from the identity.

    ``parts``: which of :data:`PARTS` to fit (the others stay at the identity); ``search``:
    ``"local"``, ``"global"`` (``starts`` poses from :func:`pose_starts`, plus the identity)
    or ``"auto"`` (module docstring). Raises ``ValueError`` for an unknown object, part or
    search, :class:`FitError` when every fit failed.
    """
    import jax.numpy as jnp

    from ..rendering import Renderer

    if search not in SEARCHES:
        raise ValueError(f"search must be one of {', '.join(SEARCHES)}, got {search!r}")
    i = object_index(scene, name)
    parts = fit_parts(",".join(parts))
    dtype = jnp.float64 if dtype is None else dtype
    params0 = with_motions(params_from_scene(scene, dtype), scene)
    renderer = Renderer(scene, params=params0, dtype=dtype)
    select = select_object_motion(i, parts)
    t0 = time.perf_counter()
    local = search_fit(renderer, params0, target, select=select, search=LocalSearch(),
                       noise_sigma=noise_sigma, callback=callback)  # fmt: skip
    found = local
    if search == "global" or (search == "auto" and local.verdict.verdict != "converged"):
        poses = [_at_pose(params0, i, s) for s in pose_starts(scene, i, parts, starts)]
        found = _multi_start(renderer, params0, target, select, poses, noise_sigma,
                             local.minima, callback)  # fmt: skip
    found = SearchResult(found.best, found.verdict, search, found.ran_global, found.starts,
                         time.perf_counter() - t0, found.minima)  # fmt: skip
    m = found.best.params.motions[i]
    t, w = np.asarray(m.translation, np.float64), np.asarray(m.rotation, np.float64)
    s = float(np.exp(np.float64(m.log_scale)))
    moved = scene.with_motion(i, translation=t, rotation=w, scale=s)
    return ObjectFit(scene.objects[i].name, i, t, w, s, found, moved)
