"""The two stages of :class:`~jaxshade.fitting.search.GlobalSearch`: screening and refinement.

Candidates are points of the feasible set (:class:`~jaxshade.fitting.feasible.Space`), one block
per selected position or direction; the strengths that the image is linear in are not drawn
but solved per candidate during screening (:mod:`jaxshade.fitting.screen`). Refinement fits the
best few with the exact renderer and returns :class:`Minimum` records, best first.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import jax.numpy as jnp
import jax.tree_util as jtu
import numpy as np

from ..errors import FitError, TopologyError
from ..rendering.params import RenderParams
from . import screen
from .feasible import Space, pyramid_factors, target_pyramid
from .refresh import FitResult
from .verdict import FitVerdict

MAX_SAMPLES = 16384  # screening rays per image (the coarsest level's n × n per pixel) ...
MAX_TESTS = 4_000_000  # ... and ray-edge tests per candidate and light (memory and time)


@dataclass(frozen=True)
class Minimum:
    """One refined answer: the selection's ``value`` (user space, numpy), its ``loss``, fit
    and verdict (``fit`` is ``None`` and ``error`` says why when the refinement failed)."""

    value: Any
    loss: float
    verdict: FitVerdict | None
    fit: FitResult | None = field(repr=False, default=None)
    error: str | None = None


class Screener:
    """The compiled screening of candidates at the pyramid's screening levels."""

    def __init__(self, space: Space, problem, batch: int):
        target = problem.target
        h, w = target.shape[:2]
        factors = pyramid_factors(w, h)
        f0 = factors[0]
        dtype = problem.renderer.dtype
        self.polys = screen.PolygonSet.from_scene(space.scene, dtype)
        n_p, n_e = self.polys.edges.shape[:2]
        most = max(1024, min(MAX_SAMPLES, MAX_TESTS // (n_p * n_e)))
        n = f0
        while n > 1 and (h // f0 * n) * (w // f0 * n) > most:
            n //= 2
        self.levels = tuple(f for f in factors if f * n >= f0)
        self.blocks = tuple(f * n // f0 for f in self.levels)
        self.grid = (h // f0 * n, w // f0 * n)
        self.targets = tuple(jnp.asarray(t, dtype) for t in target_pyramid(target, self.levels))
        self.samples = screen.primary_samples(self.polys, problem.params0, w // f0, h // f0, n)
        self.space, self.batch, self.free = space, batch, space.free()

    def __call__(self, cands: list[list[np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
        """Losses (n, levels) and coefficients (n, levels, m) of the candidates."""
        losses, coefs = [], []
        for s in range(0, len(cands), self.batch):
            chunk = cands[s:s + self.batch]
            padded = chunk + [chunk[-1]] * (self.batch - len(chunk))
            lo, co = screen.screen_batch(
                self.polys, self.samples, self.targets, self.space.batch(padded),
                grid=self.grid, blocks=self.blocks, free=self.free, scale=self.space.diag)
            losses.append(np.asarray(lo)[: len(chunk)])
            coefs.append(np.asarray(co)[: len(chunk)])
        lo = np.concatenate(losses)
        return np.where(np.isfinite(lo), lo, np.inf), np.concatenate(coefs)


def _distinct(space: Space, cands, order, k: int, sep: float) -> list[int]:
    picked: list[int] = []
    for i in order:
        if all(space.distance(cands[i], cands[j]) > sep for j in picked):
            picked.append(int(i))
            if len(picked) == k:
                break
    return picked


def screen_candidates(strategy, problem, n: int | None = None) -> tuple[list[RenderParams], int]:
    """Screening rounds (module :mod:`jaxshade.fitting.search`, step 3): the best ``n`` (default
    ``strategy.refine``) distinct candidates as params (linear strengths solved), best
    first, and the number of candidates screened."""
    space = Space(strategy, problem)
    if not space.geo:  # only linear strengths: the local fit is the global one
        return [problem.params0], 0
    scr = Screener(space, problem, strategy.batch)
    from scipy.stats import qmc  # here: importing scipy.stats costs ~1.4 s, a local fit needs none

    sob = qmc.Sobol(space.dims, scramble=True, seed=strategy.seed)
    cands = [space.from_unit(u) for u in sob.random(strategy.starts)]
    losses, coefs = scr(cands)
    n_screened = len(cands)
    rng = np.random.default_rng(strategy.seed)
    radius = space.spacing(strategy.starts)
    level = 0
    for r in range(1, strategy.rounds):
        elite = _distinct(space, cands, np.argsort(losses[:, level]), strategy.keep, radius)
        per = max(1, strategy.starts // (2 * len(elite)))
        new = [space.perturb(cands[i], radius, rng) for i in elite for _ in range(per)]
        cands = [cands[i] for i in elite] + new
        level = min(r, len(scr.levels) - 1)
        losses, coefs = scr(cands)
        n_screened += len(new)
        radius /= 3.0
    best = _distinct(space, cands, np.argsort(losses[:, level]),
                     strategy.refine if n is None else n, radius)  # fmt: skip
    return [space.params(cands[i], coefs[i, level]) for i in best], n_screened


def _sizes(renderer) -> dict[str, int]:
    """A renderer's padded sizes as ``min_sizes`` (read from its static key)."""
    spec = renderer.split()[0]
    layers = [lay for lay in spec.layers if lay[0] > 0]
    return {"planes": spec.n_planes, "vertices": spec.n_vertices,
            "edges": max(lay[0] for lay in layers), "fragments": max(lay[1] for lay in layers),
            "slots": max(lay[2] for lay in layers)}


def common_renderers(renderer, params_list: list[RenderParams], *, reuse: bool = False) -> list:
    """Renderers of ``renderer``'s scene at each params (the clipper's topology there) that
    share as few size buckets as possible, so their fits share compiled solver steps.

    With ``reuse`` (``renderer``'s own step is compiled already: ``AutoSearch``), those that
    fall in ``renderer``'s bucket keep it; the others get the same padded sizes (the largest
    any of them needs): one more bucket at most. Without, all get one common bucket.
    """
    from ..rendering import Renderer

    kw = dict(coverage=renderer.coverage, interpolant=renderer.interpolant,
              shading_samples=renderer.shading_samples, dtype=renderer.dtype,
              slot_margin=renderer.slot_margin)
    first = [Renderer(renderer.scene, params=p, min_sizes=renderer.min_sizes or None, **kw)
             for p in params_list]
    key = renderer.split()[0]
    same = [reuse and r.split()[0] == key for r in first]
    rest = [r for r, ok in zip(first, same, strict=True) if not ok]
    if not rest:
        return first
    least = _sizes(rest[0])
    for r in rest[1:]:
        least = {k: max(v, _sizes(r)[k]) for k, v in least.items()}
    return [r if ok else Renderer(renderer.scene, r.topology, params=p, min_sizes=least, **kw)
            for r, p, ok in zip(first, params_list, same, strict=True)]


def refine_candidates(strategy, problem, cands, prior=()) -> tuple[Minimum, ...]:
    """Exact full-resolution fits from the candidates (step 4); with ``prior`` minima (the
    local attempt of ``AutoSearch``), all distinct answers, best first."""
    out = list(prior)
    try:
        renderers = common_renderers(problem.renderer, cands, reuse=bool(prior))
    except (TopologyError, ValueError) as e:
        renderers = [None] * len(cands)
        err = f"{type(e).__name__}: {e}"
    for r, p in zip(renderers, cands, strict=True):
        if r is None:
            out.append(Minimum(None, float("inf"), None, None, err))
            continue
        try:
            res, v = problem.fit_from(r, p)
        except (FitError, TopologyError, ValueError, RuntimeError) as e:
            # a candidate whose refinement breaks (e.g. a layer outgrowing its slots) is
            # reported, not fatal: the others may still find the answer
            out.append(Minimum(None, float("inf"), None, None, f"{type(e).__name__}: {e}"))
            continue
        out.append(Minimum(jtu.tree_map(np.asarray, res.value), res.loss, v, res))
    out.sort(key=lambda m: m.loss if np.isfinite(m.loss) else np.inf)
    return tuple(_dedupe(out))


def _dedupe(minima: list[Minimum]) -> list[Minimum]:
    kept: list[Minimum] = []
    for m in minima:
        if m.fit is not None and any(
            k.fit is not None and _same(m.value, k.value) for k in kept
        ):
            continue
        kept.append(m)
    return kept


def _same(a, b, tol: float = 1e-7) -> bool:
    la, lb = jtu.tree_leaves(a), jtu.tree_leaves(b)
    return all(np.allclose(x, y, rtol=tol, atol=tol) for x, y in zip(la, lb, strict=True))


__all__ = ["Minimum", "Screener", "common_renderers", "refine_candidates", "screen_candidates"]
