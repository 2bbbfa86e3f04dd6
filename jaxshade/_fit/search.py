"""Light fits that find the global answer: ``LocalSearch``, ``GlobalSearch``, ``AutoSearch``.

A local fit (:func:`jaxshade.fit`) is exact inside its basin; on periodic occluders (slats,
fences, louvres) the basin ends where the shadows line up with their neighbours' places, one
period away. The global search (``shared/design/architecture.md``, "Inverse problems"):

1. **Feasible set.** Each selected array is classified from the selection itself (which
   leaf of :class:`~jaxshade.params.RenderParams` it is): a point light's position is drawn
   from ``bounds`` (default: the scene's bounding box grown by its diagonal in every
   direction); a directional light's travel direction from the hemisphere that lights the
   receivers (around minus the area-weighted mean normal of the polygons that face the
   camera, up to 88° from it); ambient and intensities/irradiances are *linear* in the
   image and are solved per candidate by least squares instead of drawn.
2. **Pyramid of exact targets.** The target block-averaged by 2**l (l = coarsest … 1): a
   render at 1/2**l resolution with the same camera has exactly those area averages of
   coverage, so these are the targets a low-resolution image must match. The coarsest level
   has at least 8 pixels on its short side, and its factor (≤ 8) divides both sizes.
3. **Screening** (:mod:`jaxshade._fit.screen`): ``starts`` quasi-random candidates (scrambled
   Sobol) are scored at the coarsest level with an approximate ray-cast image, one compiled
   program for all; then ``rounds - 1`` rounds draw candidates around the best ``keep``
   (radius shrinking ×1/3 per round) and score everything at the next finer level.
4. **Refinement.** The best ``refine`` distinct candidates are fitted with the exact
   renderer at full resolution (:func:`jaxshade.fit`; each candidate's topology comes from
   the clipper; their renderers are built with common ``min_sizes`` so that they share one
   size bucket and one compiled solver step). The minima come back best first, each with its
   :class:`~jaxshade._fit.verdict.FitVerdict`.

``AutoSearch`` (the command line's default) runs the local fit first and the global search
only when the local verdict is not ``converged``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Literal

import jax.tree_util as jtu
import numpy as np
from jaxtyping import ArrayLike

from ..errors import FitError
from ..params import RenderParams
from ..scene import Scene
from .parameterisations import default_parameterisation
from .refresh import FitResult, fit
from .verdict import FitVerdict, fit_verdict


@dataclass(frozen=True)
class Leaf:
    """One selected array: its index among ``params``' leaves, what it is (``"position"``,
    ``"direction"`` or ``"linear"``), its light (``None`` for ambient) and, for linear
    leaves, its index in :func:`jaxshade._fit.screen.strengths`."""

    index: int
    kind: Literal["position", "direction", "linear"]
    light: int | None
    coef: int | None


class _Marker:
    def __init__(self, i: int):
        self.i = i


def selected_leaves(select, params: RenderParams) -> tuple[Leaf, ...]:
    """Classify what ``select`` picks from ``params`` (any selection function: the helpers of
    :mod:`jaxshade._fit.select`, a tuple of them, or a ``lambda``). Raises ``ValueError`` for a
    selected array the search cannot sample (a camera or bump-table entry)."""
    paths_leaves, treedef = jtu.tree_flatten_with_path(params)
    marked = jtu.tree_unflatten(treedef, [_Marker(i) for i in range(len(paths_leaves))])
    picked = jtu.tree_leaves(select(marked), is_leaf=lambda x: isinstance(x, _Marker))
    out = []
    for m in picked:
        if not isinstance(m, _Marker):
            raise ValueError(f"search: the selection returned {m!r}, not a leaf of the params")
        path = paths_leaves[m.i][0]
        names = [getattr(k, "name", getattr(k, "idx", None)) for k in path]
        if names[0] == "ambient":
            out.append(Leaf(m.i, "linear", None, 0))
        elif names[0] == "lights" and len(names) == 3:
            k, what = int(names[1]), names[2]
            if what in ("position", "direction"):
                out.append(Leaf(m.i, what, k, None))
            else:
                out.append(Leaf(m.i, "linear", k, 2 + k))
        else:
            raise ValueError(f"search: cannot search over {jtu.keystr(path)} (lights' "
                             f"positions, directions, strengths and the ambient only)")
    return tuple(out)


def receiver_normal(scene: Scene) -> np.ndarray:
    """Unit area-weighted mean normal of the polygons facing the camera (each turned toward
    the eye when two-sided): the receivers that a sun must light."""
    from ..scene import newell_normal

    eye = np.asarray(scene.camera.eye, dtype=np.float64)
    total = np.zeros(3)
    for _, _, poly, _ in scene.flat_polygons():
        n2 = newell_normal(poly.vertices)  # |n2| = twice the area
        toward = float(n2 @ (eye - poly.vertices.mean(axis=0)))
        if toward > 0 or poly.two_sided:
            total += n2 if toward > 0 else -n2
    norm = np.linalg.norm(total)
    return total / norm if norm > 0 else np.array([0.0, 0.0, 1.0])


def default_bounds(scene: Scene) -> tuple[np.ndarray, np.ndarray]:
    """The scene's bounding box grown by its diagonal in every direction."""
    lo, hi = scene.bounding_box()
    d = scene.diagonal
    return lo - d, hi + d


def pyramid_factors(width: int, height: int, coarsest: int = 8, min_pixels: int = 8):
    """Block factors of the pyramid, coarsest first, down to 1: powers of two ≤ ``coarsest``
    dividing both sizes, with at least ``min_pixels`` on the short side."""
    f = 1
    while (2 * f <= coarsest and width % (2 * f) == 0 and height % (2 * f) == 0
           and min(width, height) // (2 * f) >= min_pixels):
        f *= 2
    out = []
    while f >= 1:
        out.append(f)
        f //= 2
    return tuple(out)


def target_pyramid(target: np.ndarray, factors) -> tuple[np.ndarray, ...]:
    """``target`` (H, W, 3) block-averaged by each factor (exact area averages)."""
    h, w = target.shape[:2]
    return tuple(target.reshape(h // f, f, w // f, f, -1).mean(axis=(1, 3)) for f in factors)


@dataclass(frozen=True)
class Minimum:
    """One refined answer: the selection's ``value`` (user space, numpy), its fit and
    verdict (``fit`` is ``None`` and ``error`` says why when the refinement failed)."""

    value: Any
    loss: float
    verdict: FitVerdict | None
    fit: FitResult | None = field(repr=False, default=None)
    error: str | None = None


@dataclass(frozen=True)
class SearchResult:
    """The outcome of a searched light fit.

    ``best``: the full-resolution :class:`FitResult` of the lowest loss; ``verdict``: its
    verdict; ``mode``: ``"local"``, ``"global"`` or ``"auto"``; ``ran_global``: whether the
    global stage ran; ``starts``: candidates screened; ``seconds``: wall time of the whole
    search (local fit included); ``minima``: the refined answers, best first.
    """

    best: FitResult
    verdict: FitVerdict
    mode: str
    ran_global: bool
    starts: int
    seconds: float
    minima: tuple[Minimum, ...]


@dataclass(frozen=True)
class Problem:
    """A light fit to search: what :func:`search_fit` hands its strategy.

    ``renderer``: a :class:`jaxshade.Renderer` valid at ``params0`` (its scene, dtype,
    coverage and sizes are used for every other renderer); ``target`` (H, W, 3);
    ``select`` / ``parameterisation`` as in :func:`jaxshade.fit`; ``noise_sigma``: given σ
    or ``None`` (estimated); ``fit_options``: other keyword arguments for ``fit``.
    """

    renderer: Any
    params0: RenderParams
    target: np.ndarray
    select: Any
    parameterisation: Any
    noise_sigma: float | None
    fit_options: dict

    def fit_from(self, renderer, params: RenderParams) -> tuple[FitResult, FitVerdict]:
        """The exact local fit from ``params`` with ``renderer``, and its verdict."""
        res = fit(renderer, params, self.target, select=self.select,
                  parameterisation=self.parameterisation, throw=False, **self.fit_options)
        v = fit_verdict(res, self.target, noise_sigma=self.noise_sigma,
                        mask=self.fit_options.get("mask"),
                        weights=self.fit_options.get("weights"), dtype=renderer.dtype)
        return res, v


class LocalSearch:
    """Refine from the start only: one :func:`jaxshade.fit`."""

    mode = "local"

    def __call__(self, problem: Problem) -> SearchResult:
        t0 = time.perf_counter()
        res, v = problem.fit_from(problem.renderer, problem.params0)
        m = Minimum(_numpy(res.value), res.loss, v, res)
        return SearchResult(res, v, self.mode, False, 0, time.perf_counter() - t0, (m,))


def _numpy(value):
    return jtu.tree_map(lambda x: np.asarray(x, dtype=np.float64), value)


@dataclass(frozen=True)
class GlobalSearch:
    """Search the feasible set (see the module docstring); needs no usable start.

    ``starts``: quasi-random candidates in the first screening round; ``rounds``: screening
    rounds (each later round: ``starts // 2`` candidates around the best ``keep``, at the
    next finer pyramid level); ``refine``: distinct candidates refined by the exact fit at
    full resolution; ``bounds``: ``(lo, hi)`` for point-light positions (default: the scene
    box grown by its diagonal); ``seed``: of the Sobol scrambling; ``batch``: candidates per
    compiled screening call (a fixed batch keeps one compilation).
    """

    starts: int = 256
    rounds: int = 3
    keep: int = 8
    refine: int = 3
    bounds: tuple[ArrayLike, ArrayLike] | None = None
    seed: int = 0
    batch: int = 64
    mode = "global"

    def __post_init__(self):
        for name in ("starts", "rounds", "keep", "refine", "batch"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ValueError(f"GlobalSearch({name}=...) must be an int >= 1, got {v!r}")

    def __call__(self, problem: Problem, _prior: tuple[Minimum, ...] = ()) -> SearchResult:
        t0 = time.perf_counter()
        from .search_stages import refine_candidates, screen_candidates

        cands, n_screened = screen_candidates(self, problem)
        minima = refine_candidates(self, problem, cands, _prior)
        ok = [m for m in minima if m.fit is not None]
        if not ok:
            raise FitError(f"GlobalSearch: every refinement failed: {minima[0].error}", None)
        best = ok[0]
        return SearchResult(best.fit, best.verdict, self.mode, True, n_screened,
                            time.perf_counter() - t0, minima)


@dataclass(frozen=True)
class AutoSearch:
    """Local first; the global search (``global_search``) when the local verdict is not
    ``converged``. The minima then include the local answer."""

    global_search: GlobalSearch = GlobalSearch()
    mode = "auto"

    def __call__(self, problem: Problem) -> SearchResult:
        t0 = time.perf_counter()
        local = LocalSearch()(problem)
        if local.verdict.verdict == "converged":
            return SearchResult(local.best, local.verdict, self.mode, False, 0,
                                time.perf_counter() - t0, local.minima)
        out = self.global_search(problem, local.minima)
        return SearchResult(out.best, out.verdict, self.mode, True, out.starts,
                            time.perf_counter() - t0, out.minima)


def search_fit(
    renderer,
    params0: RenderParams,
    target: ArrayLike,
    *,
    select,
    parameterisation=None,
    search: LocalSearch | GlobalSearch | AutoSearch | None = None,
    noise_sigma: float | None = None,
    **fit_options,
) -> SearchResult:
    """Fit the light parameters chosen by ``select`` with a search strategy.

    **Arguments:** ``renderer`` (a :class:`jaxshade.Renderer` valid at ``params0``),
    ``params0``, ``target`` (H, W, 3), ``select`` and ``parameterisation`` as in
    :func:`jaxshade.fit`; ``search``: ``LocalSearch()``, ``GlobalSearch(...)`` or
    ``AutoSearch()`` (default); ``noise_sigma``: the target's noise σ for the verdicts
    (``None``: estimated, :mod:`jaxshade._fit.verdict`); ``fit_options``: passed to every
    ``fit`` (``max_steps``, ``mask``, ``weights``, ``solver``, ...; not ``throw``).

    **Returns:** a :class:`SearchResult`. Raises ``ValueError`` when ``select`` picks
    something other than lights' positions, directions, strengths or the ambient (for a
    global stage), and :class:`FitError` when every refinement failed.
    """
    if "throw" in fit_options:
        raise TypeError("search_fit: throw is not an option (the verdict says how it went)")
    if search is None:
        search = AutoSearch()
    if not isinstance(search, LocalSearch | GlobalSearch | AutoSearch):
        raise TypeError(f"search_fit: search must be LocalSearch(), GlobalSearch(...) or "
                        f"AutoSearch(...), got {search!r}")
    if parameterisation is None:
        parameterisation = default_parameterisation(select)
    t = np.asarray(target, dtype=np.float64)
    problem = Problem(renderer, params0, t, select, parameterisation, noise_sigma,
                      dict(fit_options))
    if not isinstance(search, LocalSearch):
        selected_leaves(select, params0)  # fail early on what cannot be searched
    return search(problem)


__all__ = [
    "AutoSearch",
    "GlobalSearch",
    "LocalSearch",
    "Minimum",
    "Problem",
    "SearchResult",
    "default_bounds",
    "pyramid_factors",
    "receiver_normal",
    "search_fit",
    "selected_leaves",
    "target_pyramid",
]
