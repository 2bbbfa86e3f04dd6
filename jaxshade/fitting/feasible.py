"""The feasible set of a light search: what the selection picks, and where candidates live.

:func:`selected_leaves` classifies every array a selection picks (from the selection itself:
which leaf of :class:`~jaxshade.rendering.params.RenderParams` it is): a point light's ``position``,
a directional light's ``direction``, or a ``linear`` strength (ambient, intensity, irradiance: the
image is linear in them, so the search solves them instead of drawing them).
:class:`Space` maps points of the unit cube to candidates: directions uniformly (in solid
angle) over the cap of half-angle :data:`CAP_DEG` around minus :func:`receiver_normal`,
positions uniformly in the bounds (default :func:`default_bounds`). Distances between
candidates are measured per block — radians for directions, scene diagonals for positions —
and the largest block distance counts. The pyramid helpers (:func:`pyramid_factors`,
:func:`target_pyramid`) are here too: they define the levels a search compares at.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import jax.numpy as jnp
import jax.tree_util as jtu
import numpy as np

from ..rendering.params import AreaLightParams, RenderParams
from ..scene.model import Scene


@dataclass(frozen=True)
class Leaf:
    """One selected array: its index among ``params``' leaves, what it is (``"position"``,
    ``"direction"`` or ``"linear"``), its light (``None`` for ambient) and, for linear
    leaves, its index in :func:`jaxshade.fitting.screen.strengths`."""

    index: int
    kind: Literal["position", "direction", "linear"]
    light: int | None
    coef: int | None
    # a "position" that is an area light's translation: the candidate positions are of its
    # centre, so the value is the position minus this centre
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)


class _Marker:
    def __init__(self, i: int):
        self.i = i


def selected_leaves(select, params: RenderParams) -> tuple[Leaf, ...]:
    """Classify what ``select`` picks from ``params`` (any selection function: the helpers of
    :mod:`jaxshade.fitting.select`, a tuple of them, or a ``lambda``). Raises ``ValueError`` for a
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
            light = params.lights[k]
            if what in ("position", "direction"):
                out.append(Leaf(m.i, what, k, None))
            elif isinstance(light, AreaLightParams) and what == "translation":
                centre = tuple(float(c) for c in np.asarray(light.centre, dtype=np.float64))
                out.append(Leaf(m.i, "position", k, None, centre))
            elif what in ("intensity", "irradiance", "radiance"):
                out.append(Leaf(m.i, "linear", k, 2 + k))
            else:
                raise ValueError(f"search: cannot search over {jtu.keystr(path)} (an area "
                                 f"light's translation and radiance only: fit its {what} "
                                 f"with a local search)")  # fmt: skip
        else:
            raise ValueError(f"search: cannot search over {jtu.keystr(path)} (lights' "
                             f"positions, directions, strengths and the ambient only)")
    return tuple(out)


def receiver_normal(scene: Scene) -> np.ndarray:
    """Unit area-weighted mean normal of the polygons facing the camera (each turned toward
    the eye when two-sided): the receivers that a sun must light."""
    from ..scene.model import newell_normal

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


CAP_DEG = 88.0  # sun directions at most this far from the receivers' (reversed) normal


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
                out.append(self.lo + u[j:j + 3] * (self.hi - self.lo) - np.asarray(lf.offset))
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
                off = np.asarray(lf.offset)
                out.append(np.clip(b + rng.normal(size=3) * radius * self.diag, self.lo - off,
                                   self.hi - off))  # fmt: skip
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
