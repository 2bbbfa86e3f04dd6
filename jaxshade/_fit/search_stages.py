"""The two stages of :class:`~jaxshade._fit.search.GlobalSearch`: screening and refinement.

Candidates are points of the *feasible set*, one block per selected position or direction
(see :mod:`jaxshade._fit.search`); the strengths that the image is linear in are not drawn but
solved per candidate during screening. Distances between candidates, for "distinct", are
measured per block — radians for directions, scene diagonals for positions — and the largest
block distance counts.
"""

from __future__ import annotations

import jax.numpy as jnp
import jax.tree_util as jtu
import numpy as np
from scipy.stats import qmc

from ..errors import FitError, TopologyError
from ..params import RenderParams
from . import screen
from .search import (
    Leaf,
    Minimum,
    default_bounds,
    pyramid_factors,
    receiver_normal,
    selected_leaves,
    target_pyramid,
)

CAP_DEG = 88.0  # sun directions at most this far from the receivers' (reversed) normal
MAX_SAMPLES = 16384  # screening rays per image (the coarsest level's n × n per pixel)


def _frame(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    axis = np.eye(3)[int(np.argmin(np.abs(a)))]
    e1 = np.cross(a, axis)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(a, e1)


class Space:
    """The feasible set of one problem: maps unit-cube points to candidate blocks."""

    def __init__(self, strategy, problem):
        r = problem.renderer
        self.scene = r.scene
        self.leaves = selected_leaves(problem.select, problem.params0)
        self.geo = [lf for lf in self.leaves if lf.kind != "linear"]
        self.diag = self.scene.diagonal
        if strategy.bounds is None:
            self.lo, self.hi = default_bounds(self.scene)
        else:
            self.lo, self.hi = (np.asarray(b, dtype=np.float64).reshape(3)
                                for b in strategy.bounds)
            if not np.all(self.hi > self.lo):
                raise ValueError(f"GlobalSearch(bounds=...): need lo < hi, got {strategy.bounds}")
        self.axis = -receiver_normal(self.scene)
        self.dims = sum(2 if lf.kind == "direction" else 3 for lf in self.geo)
        self.params0 = problem.params0
        self.flat0, self.treedef = jtu.tree_flatten(problem.params0)

    def from_unit(self, u: np.ndarray) -> list[np.ndarray]:
        """Candidate blocks (one per geometric leaf) for a unit-cube point ``u`` (dims,)."""
        out, j = [], 0
        c_max = np.cos(np.radians(CAP_DEG))
        for lf in self.geo:
            if lf.kind == "direction":
                ct = 1.0 - u[j] * (1.0 - c_max)
                st, ph = np.sqrt(max(0.0, 1.0 - ct * ct)), 2.0 * np.pi * u[j + 1]
                e1, e2 = _frame(self.axis)
                out.append(ct * self.axis + st * (np.cos(ph) * e1 + np.sin(ph) * e2))
                j += 2
            else:
                out.append(self.lo + u[j:j + 3] * (self.hi - self.lo))
                j += 3
        return out

    def spacing(self, n: int) -> float:
        """Typical distance between ``n`` quasi-random candidates (block units)."""
        sizes = [2.5 if lf.kind == "direction" else float(np.mean(self.hi - self.lo)) / self.diag
                 for lf in self.geo]
        return float(np.mean(sizes)) * n ** (-1.0 / max(self.dims, 1))

    def perturb(self, blocks, radius: float, rng) -> list[np.ndarray]:
        out = []
        for lf, b in zip(self.geo, blocks, strict=True):
            if lf.kind == "direction":
                e1, e2 = _frame(b)
                g = rng.normal(size=2) * radius
                d = b + g[0] * e1 + g[1] * e2
                out.append(d / np.linalg.norm(d))
            else:
                out.append(np.clip(b + rng.normal(size=3) * radius * self.diag, self.lo, self.hi))
        return out

    def distance(self, a, b) -> float:
        d = 0.0
        for lf, x, y in zip(self.geo, a, b, strict=True):
            if lf.kind == "direction":
                d = max(d, float(np.arccos(np.clip(x @ y / np.linalg.norm(x) / np.linalg.norm(y),
                                                   -1.0, 1.0))))
            else:
                d = max(d, float(np.linalg.norm(x - y)) / self.diag)
        return d

    def params(self, blocks, coefs: np.ndarray | None = None) -> RenderParams:
        """``params0`` with the blocks set and, given ``coefs`` (``screen.strengths`` order),
        the selected linear leaves too."""
        flat = list(self.flat0)
        for lf, b in zip(self.geo, blocks, strict=True):
            flat[lf.index] = jnp.asarray(b, dtype=flat[lf.index].dtype)
        if coefs is not None:
            for lf in self.leaves:
                if lf.kind == "linear":
                    v = max(float(coefs[lf.coef]), 1e-6 * abs(float(flat[lf.index])) + 1e-12)
                    flat[lf.index] = jnp.asarray(v, dtype=flat[lf.index].dtype)
        return jtu.tree_unflatten(self.treedef, flat)

    def batch(self, cands: list[list[np.ndarray]]) -> RenderParams:
        flat = [jnp.broadcast_to(x, (len(cands), *jnp.shape(x))) for x in self.flat0]
        for i, lf in enumerate(self.geo):
            flat[lf.index] = jnp.asarray(np.stack([c[i] for c in cands]),
                                         dtype=self.flat0[lf.index].dtype)
        return jtu.tree_unflatten(self.treedef, flat)

    def free(self) -> tuple[bool, ...]:
        m = 2 + len(self.params0.lights)
        picked = {lf.coef for lf in self.leaves if lf.kind == "linear"}
        return tuple(j in picked for j in range(m))


class Screener:
    """The compiled screening of candidates at the pyramid's screening levels."""

    def __init__(self, space: Space, problem, batch: int):
        target = problem.target
        h, w = target.shape[:2]
        factors = pyramid_factors(w, h)
        f0 = factors[0]
        n = f0
        while n > 1 and (h // f0 * n) * (w // f0 * n) > MAX_SAMPLES:
            n //= 2
        self.levels = tuple(f for f in factors if f * n >= f0)
        self.blocks = tuple(f * n // f0 for f in self.levels)
        self.grid = (h // f0 * n, w // f0 * n)
        dtype = problem.renderer.dtype
        self.targets = tuple(jnp.asarray(t, dtype) for t in target_pyramid(target, self.levels))
        self.polys = screen.PolygonSet.from_scene(space.scene, dtype)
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


def screen_candidates(strategy, problem) -> tuple[list[RenderParams], int]:
    """Screening rounds (module :mod:`jaxshade._fit.search`, step 3): the best
    ``strategy.refine`` distinct candidates as params (linear strengths solved), and the
    number of candidates screened."""
    space = Space(strategy, problem)
    if not space.geo:  # only linear strengths: the local fit is the global one
        return [problem.params0], 0
    scr = Screener(space, problem, strategy.batch)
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
    best = _distinct(space, cands, np.argsort(losses[:, level]), strategy.refine, radius)
    return [space.params(cands[i], coefs[i, level]) for i in best], n_screened


def _sizes(renderer) -> dict[str, int]:
    """A renderer's padded sizes as ``min_sizes`` (read from its static key)."""
    spec = renderer.split()[0]
    layers = [lay for lay in spec.layers if lay[0] > 0]
    return {"planes": spec.n_planes, "vertices": spec.n_vertices,
            "edges": max(lay[0] for lay in layers), "fragments": max(lay[1] for lay in layers),
            "slots": max(lay[2] for lay in layers)}


def common_renderers(renderer, params_list: list[RenderParams]) -> list:
    """Renderers of ``renderer``'s scene at each params (the clipper's topology there), all
    with the same padded sizes (the largest any of them, or ``renderer``, needs): one size
    bucket, so one compiled solver step for all their fits."""
    from .._render import Renderer

    kw = dict(coverage=renderer.coverage, interpolant=renderer.interpolant,
              shading_samples=renderer.shading_samples, dtype=renderer.dtype,
              slot_margin=renderer.slot_margin)
    first = [Renderer(renderer.scene, params=p, min_sizes=renderer.min_sizes or None, **kw)
             for p in params_list]
    least = _sizes(renderer)
    for r in first:
        least = {k: max(v, _sizes(r)[k]) for k, v in least.items()}
    return [Renderer(renderer.scene, r.topology, params=p, min_sizes=least, **kw)
            for r, p in zip(first, params_list, strict=True)]


def refine_candidates(strategy, problem, cands, prior=()) -> tuple[Minimum, ...]:
    """Exact full-resolution fits from the candidates (step 4); with ``prior`` minima (the
    local attempt of ``AutoSearch``), all distinct answers, best first."""
    out = list(prior)
    try:
        renderers = common_renderers(problem.renderer, cands)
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


__all__ = ["Leaf", "Screener", "Space", "common_renderers", "refine_candidates",
           "screen_candidates"]
