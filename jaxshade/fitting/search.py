"""Light fits that find the global answer: ``LocalSearch``, ``GlobalSearch``, ``AutoSearch``.

A local fit (:func:`jaxshade.fit`) is exact inside its basin; on periodic occluders (slats,
fences, louvres) the basin ends where the shadows line up with their neighbours' places, one
period away. The global search (``docs/search-and-verdicts.md``):

1. **Feasible set.** Each selected array is classified from the selection itself (which
   leaf of :class:`~jaxshade.rendering.params.RenderParams` it is): a point light's position is
   drawn from ``bounds`` (default: the scene's bounding box grown by its diagonal in every
   direction); a directional light's travel direction from the hemisphere that lights the receivers
   (around minus the area-weighted mean normal of the polygons that face the camera, up to 88° from
   it); ambient and intensities/irradiances are *linear* in the image and are solved per candidate
   by least squares instead of drawn.
2. **Pyramid of exact targets.** The target block-averaged by 2**l (l = coarsest … 1): a
   render at 1/2**l resolution with the same camera has exactly those area averages of
   coverage, so these are the targets a low-resolution image must match. The coarsest level
   has at least 8 pixels on its short side, and its factor (≤ 8) divides both sizes.
3. **Screening** (:mod:`jaxshade.fitting.screen`): ``starts`` quasi-random candidates (scrambled
   Sobol) are scored at the coarsest level with an approximate ray-cast image, one compiled
   program for all; then ``rounds - 1`` rounds draw candidates around the best ``keep``
   (radius shrinking ×1/3 per round) and score everything at the next finer level.
4. **Refinement.** The best ``refine`` distinct candidates are fitted with the exact
   renderer at full resolution (:func:`jaxshade.fit`; each candidate's topology comes from
   the clipper; their renderers are built with common ``min_sizes`` so that they share one
   size bucket and one compiled solver step). When none of them ends ``converged``, the next
   ``refine`` distinct candidates of the screening's ranking are refined, up to ``escalate``
   more times: a coarse score can rank a wrong basin first (on louvres, 3 of 100 seeds
   refined three wrong basins and stopped there). The minima come back best first, each
   with its :class:`~jaxshade.fitting.verdict.FitVerdict`.

``AutoSearch`` (the command line's default) runs the local fit first and the global search
only when the local verdict is not ``converged``. ``LocalSearch``'s one fit compiles with
``fastest-compile`` (:func:`jaxshade.compilation.options.preferring`, unless ``JAXSHADE_XLA`` is
set): its steps run a few dozen times, so a cold ``fit-light`` answers in 12.3-14.8 s instead of
13.1-19.3 s (measured: ``experiments/README.md``); the global search's many refinements compile
their own step with the default options (the compiled steps are keyed by their options). """

from __future__ import annotations

import contextlib
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import jax.tree_util as jtu
import numpy as np

from ..compilation.options import FASTEST_COMPILE, preferring
from ..errors import FitError
from ..rendering.params import RenderParams
from .feasible import selected_leaves
from .parameterisations import default_parameterisation
from .refresh import FitResult, fit
from .search_stages import Minimum, refine_candidates, screen_candidates
from .verdict import FitVerdict, fit_verdict

if TYPE_CHECKING:  # annotations only: strings, never evaluated (__future__)
    from jaxtyping import ArrayLike


@dataclass(frozen=True)
class SearchResult:
    """The outcome of a searched light fit.

    ``best``: the full-resolution :class:`FitResult` of the lowest loss; ``verdict``: its
    verdict; ``mode``: ``"local"``, ``"global"`` or ``"auto"``; ``ran_global``: whether the
    global stage ran; ``starts``: candidates screened; ``seconds``: wall time of the whole
    search (local fit included); ``minima``: the refined answers, best first;
    ``screen_seconds`` / ``refine_seconds``: of ``seconds``, the global stage's screening
    (its compile included) and exact refinement (its fits' compiles included).
    """

    best: FitResult
    verdict: FitVerdict
    mode: str
    ran_global: bool
    starts: int
    seconds: float
    minima: tuple[Minimum, ...]
    screen_seconds: float = 0.0
    refine_seconds: float = 0.0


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
                  parameterisation=self.parameterisation, throw=False,
                  noise_sigma=self.noise_sigma, **self.fit_options)
        v = fit_verdict(res, self.target, noise_sigma=self.noise_sigma,
                        mask=self.fit_options.get("mask"),
                        weights=self.fit_options.get("weights"), dtype=renderer.dtype)
        return res, v


@dataclass(frozen=True)
class LocalSearch:
    """Refine from the start only: one :func:`jaxshade.fit`.

    ``prefer``: the XLA setting its fit prefers (:func:`jaxshade.compilation.options.preferring`;
    ``$JAXSHADE_XLA``, when set, wins): ``fastest-compile``, since one fit's steps run a few
    dozen times and compile time is all; ``None`` keeps the process's own, for a loop of
    local fits from many starts that share one compiled step (``fit_object``'s multi-start).
    """

    prefer: str | None = FASTEST_COMPILE
    mode = "local"

    def __call__(self, problem: Problem) -> SearchResult:
        t0 = time.perf_counter()
        with preferring(self.prefer) if self.prefer else contextlib.nullcontext():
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
    full resolution; ``escalate``: how many more groups of ``refine`` candidates (next in the
    screening's ranking) are refined while no minimum is ``converged`` (0: never);
    ``bounds``: ``(lo, hi)`` for point-light positions (default: the scene box grown by its
    diagonal); ``seed``: of the Sobol scrambling; ``batch``: candidates per compiled
    screening call (a fixed batch keeps one compilation).
    """

    starts: int = 256
    rounds: int = 3
    keep: int = 8
    refine: int = 3
    bounds: tuple[ArrayLike, ArrayLike] | None = None
    seed: int = 0
    batch: int = 64
    escalate: int = 2
    mode = "global"

    def __post_init__(self):
        for name in ("starts", "rounds", "keep", "refine", "batch"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ValueError(f"GlobalSearch({name}=...) must be an int >= 1, got {v!r}")
        v = self.escalate
        if isinstance(v, bool) or not isinstance(v, int) or v < 0:
            raise ValueError(f"GlobalSearch(escalate=...) must be an int >= 0, got {v!r}")

    def __call__(self, problem: Problem, _prior: tuple[Minimum, ...] = ()) -> SearchResult:
        t0 = time.perf_counter()
        # ranked distinct candidates, enough for the first group and every escalation
        cands, n_screened = screen_candidates(self, problem, self.refine * (1 + self.escalate))
        t1 = time.perf_counter()
        minima = _prior
        for at in range(0, len(cands), self.refine):
            minima = refine_candidates(self, problem, cands[at : at + self.refine], minima)
            if any(m.verdict is not None and m.verdict.verdict == "converged" for m in minima):
                break
        ok = [m for m in minima if m.fit is not None]
        if not ok:
            raise FitError(f"GlobalSearch: every refinement failed: {minima[0].error}", None)
        best = ok[0]
        t2 = time.perf_counter()
        return SearchResult(best.fit, best.verdict, self.mode, True, n_screened, t2 - t0,
                            minima, t1 - t0, t2 - t1)


@dataclass(frozen=True)
class AutoSearch:
    """Local first; the global search (``global_search``) when the local verdict is not
    ``converged``. The minima then include the local answer."""

    global_search: GlobalSearch = GlobalSearch()
    mode = "auto"

    def __call__(self, problem: Problem) -> SearchResult:
        t0 = time.perf_counter()
        local = LocalSearch()(problem)
        # a selection the global stage cannot sample (an area light's size or rotation, a
        # bump table) keeps the local answer, and its honest verdict
        if local.verdict.verdict == "converged" or unsearchable(problem) is not None:
            return SearchResult(local.best, local.verdict, self.mode, False, 0,
                                time.perf_counter() - t0, local.minima)
        out = self.global_search(problem, local.minima)
        return SearchResult(out.best, out.verdict, self.mode, True, out.starts,
                            time.perf_counter() - t0, out.minima, out.screen_seconds,
                            out.refine_seconds)


def unsearchable(problem: Problem) -> str | None:
    """Why :class:`GlobalSearch` cannot sample ``problem``'s selection, or ``None`` when it
    can (the feasible set's classification, :func:`~jaxshade.fitting.feasible.selected_leaves`)."""
    try:
        selected_leaves(problem.select, problem.params0)
    except ValueError as e:
        return str(e)
    return None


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
    (``None``: estimated, :mod:`jaxshade.fitting.verdict`); ``fit_options``: passed to every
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
    if isinstance(search, GlobalSearch):
        selected_leaves(select, params0)  # fail early on what cannot be searched
    return search(problem)


__all__ = [
    "AutoSearch",
    "GlobalSearch",
    "LocalSearch",
    "Minimum",
    "Problem",
    "SearchResult",
    "search_fit",
]
