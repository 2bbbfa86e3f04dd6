"""One fuzz case end to end (:func:`run_case`) and the checks it makes.

Per case:

1. ``scene_from_dict``: a corrupted document must raise exactly ``SceneError``; a valid one
   must load;
2. ``compute_topology``; invariants (:func:`check_topology`): polygon areas positive,
   0 ≤ lit area ≤ area, finite vertices, no ring edge shorter than :data:`ZERO_EDGE` grid
   units of its receiver; the ray-cast oracle at ``oracle_points`` points where asked;
3. the reference image at :data:`~.scenes.SIZE` ² pixels: finite and non-negative;
4. where a :class:`JaxChecker` is given: the JAX image and its Jacobian with respect to light 0
   (position or direction), one compiled ``jacfwd`` per renderer size bucket; the image must
   match the reference to 1e-9 and the Jacobian be finite.

A broken rule raises :class:`CaseFailure` naming it. :func:`make_case` draws a case of one
family. JAX is imported only inside :class:`JaxChecker`.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from .corrupt import corrupt
from .draw import Draw
from .scenes import (
    DATA,
    GENERATORS,
    HEAVY_SCENES,
    LIGHT_SCENES,
    SIZE,
    data_doc,
    gen_grazing,
    gen_piercing,
    perturb,
)


class CaseFailure(AssertionError):
    """A case broke a rule; ``kind`` names which (for the campaign's tally)."""

    def __init__(self, kind: str, message: str):
        super().__init__(f"[{kind}] {message}")
        self.kind = kind


@dataclasses.dataclass
class CaseResult:
    """What a passing case did: loaded (or was refused, as a corruption should be), and
    whether the JAX stage ran on it."""

    outcome: str  # "ok" | "scene_error" (expected, from corruption)
    jax: str = "not_sampled"  # "ok" | "not_sampled" | "skipped_bucket"
    fragments: int = 0


# Generous padded sizes (Renderer(min_sizes=...)): most fuzz scenes fall into one bucket per
# light set, so one compilation serves many different scenes.
FUZZ_MIN_SIZES = dict(polygons=64, planes=256, vertices=1024, edges=512, fragments=128,
                      slots=512)


class JaxChecker:
    """The JAX stage, one compiled function per renderer size bucket, at most ``budget``.

    ``store``: where the compiled functions are kept (default: this checker's own dict). A
    campaign that gives each chunk of cases its own checker, so that which cases a chunk
    checks does not depend on what ran before it in the process, passes one store for the
    process: the budget still counts the buckets *this* checker admitted (``compiled``), but
    a bucket another checker compiled costs no compilation again.
    """

    def __init__(self, budget: int, store: dict | None = None):
        self.budget = budget
        self.fns: dict[Any, Any] = {} if store is None else store
        self.admitted: set = set()
        self.compiled = 0
        self.tally = {"ok": 0, "skipped_bucket": 0}

    def __call__(self, scene, topo, ref) -> str:
        state = self._check(scene, topo, ref)
        self.tally[state] += 1
        return state

    def _check(self, scene, topo, ref) -> str:
        import equinox as eqx
        import jax
        import jax.numpy as jnp

        from ... import Renderer
        from ...scene.model import PointLight

        r = Renderer(scene, topo, dtype=jnp.float64, min_sizes=FUZZ_MIN_SIZES)
        key, dynamic, apply = r.split()
        point = isinstance(scene.lights[0], PointLight)
        # the spec is jit's static key; shapes of the traced arrays (polygon counts, bump
        # tables, light kinds) are part of the compiled program too
        leaves = jax.tree_util.tree_leaves((dynamic, r.params0))
        key = (key, point, jax.tree_util.tree_structure((dynamic, r.params0)),
               tuple((a.shape, str(a.dtype)) for a in leaves))
        if key not in self.admitted:
            if self.compiled >= self.budget:
                return "skipped_bucket"
            self.admitted.add(key)
            self.compiled += 1
        fn = self.fns.get(key)
        if fn is None:

            def where(p):
                return p.lights[0].position if point else p.lights[0].direction

            def image(x, dyn, params):
                img = apply(dyn, eqx.tree_at(where, params, x))
                return img, img

            # jacfwd with the image as aux: one compilation gives the image and d image / d x
            fn = jax.jit(jax.jacfwd(image, has_aux=True))
            self.fns[key] = fn
        lt = scene.lights[0]
        x0 = jnp.asarray(lt.position if point else lt.direction, dtype=jnp.float64)
        jac, img = fn(x0, dynamic, r.params0)
        img, jac = np.asarray(img), np.asarray(jac)
        err = float(np.max(np.abs(img - ref)))
        if not np.all(np.isfinite(img)) or not err <= 1e-9:
            raise CaseFailure("jax_vs_reference", f"max |JAX - reference| = {err:.3e}")
        if not np.all(np.isfinite(jac)):
            raise CaseFailure("jax_gradient", f"{int((~np.isfinite(jac)).sum())} non-finite "
                              "entries in d image / d light 0")
        return "ok"


# no ring edge may be shorter than this many grid units of its receiver, in exact
# coordinates: the clipper resolves nothing finer, so two vertices closer than that are one
# point with two labels, where rounding can fold the ring (case 26545: 1e-16 of the
# diagonal). Until 2026-12-21 the rule was 1e-10 of the scene diagonal (about half of a
# floor-sized receiver's grid), which also flagged real steps of a few grid units on small
# receivers, whose grids are finer (a box top's step of 4.6 of its units, 1.06e-9: the
# grazing family's case 2860 of seed 20261226).
ZERO_EDGE = 0.5


def shortest_ring_edge(topo) -> float:
    """The shortest edge of any fragment ring (closing edges included), exact coordinates,
    in grid units of its receiver (``topo.vertex_grid``; absolute units where a topology has
    no grid)."""
    x, rs = topo.vertex_xyz, np.asarray(topo.ring_start)
    if x.shape[0] == 0:
        return np.inf
    nxt = np.arange(1, x.shape[0] + 1)
    nxt[rs[1:] - 1] = rs[:-1]  # the last vertex of each ring closes to its first
    edge = np.linalg.norm(x[nxt] - x, axis=1)
    if topo.vertex_grid is not None:
        edge = edge / np.asarray(topo.vertex_grid, dtype=np.float64)
    return float(np.min(edge))


def check_topology(scene, topo, *, oracle_points: int = 0) -> None:
    """The clipper's invariants (and the ray-cast oracle at ``oracle_points`` points)."""
    from ...topology import lit_areas, polygon_areas

    la, pa = lit_areas(scene, topo), polygon_areas(scene)
    if not (np.all(np.isfinite(pa)) and np.all(pa > 0)):
        raise CaseFailure("polygon_area", f"polygon areas {pa.tolist()}")
    if not np.all(np.isfinite(la)):
        raise CaseFailure("lit_area", "non-finite lit area")
    over = la - pa[:, None] * (1 + 1e-12)
    if np.any(over > 0) or np.any(la < -1e-12 * pa[:, None]):
        i = int(np.argmax(np.max(np.abs(la - np.clip(la, 0, pa[:, None])), axis=1)))
        raise CaseFailure("lit_area", f"polygon {i}: lit {la[i].tolist()} area {pa[i]}")
    if not np.all(np.isfinite(topo.vertex_xyz)):
        raise CaseFailure("vertices", "non-finite fragment vertices")
    short = shortest_ring_edge(topo)
    if short < ZERO_EDGE:
        # two labels for one point (case 26545): rounding can fold the ring there
        raise CaseFailure("zero_length_edge", f"a ring edge of {short:.3g} grid units")
    if oracle_points:
        from ..visibility_oracle import oracle_check

        try:
            oracle_check(scene, topo, oracle_points, camera=True)
        except AssertionError as e:
            raise CaseFailure("oracle", str(e)) from None


def run_case(doc: dict, *, corrupted: bool, base_dir: str | None = None, oracle_points: int = 0,
             jax_checker: JaxChecker | None = None) -> CaseResult:
    """One end-to-end case (see the module docstring). Raises :class:`CaseFailure`."""
    from ...reference import render_reference
    from ...scene.document import scene_from_dict
    from ...scene.model import SceneError
    from ...topology import compute_topology

    try:
        scene = scene_from_dict(doc, source="<fuzz>", base_dir=base_dir)
    except SceneError as e:
        if corrupted:
            if not str(e).strip():
                raise CaseFailure("empty_message", "SceneError with an empty message") from None
            return CaseResult("scene_error")
        raise CaseFailure("valid_rejected", str(e)) from None
    except Exception as e:  # noqa: BLE001 -- anything but SceneError is the bug we look for
        raise CaseFailure(f"load_{type(e).__name__}", str(e)[:300]) from None
    if corrupted:
        raise CaseFailure("corruption_accepted", "a corrupted document loaded without error")
    try:
        topo = compute_topology(scene)
        check_topology(scene, topo, oracle_points=oracle_points)
        ref = render_reference(scene, topo)
        if ref.shape != (SIZE, SIZE, 3) or not np.all(np.isfinite(ref)) or ref.min() < -1e-12:
            raise CaseFailure("reference", f"reference image shape {ref.shape}, "
                              f"range {np.nanmin(ref)}..{np.nanmax(ref)}")
        jax_state = jax_checker(scene, topo, ref) if jax_checker is not None else "not_sampled"
    except CaseFailure:
        raise
    except Exception as e:  # noqa: BLE001
        raise CaseFailure(f"pipeline_{type(e).__name__}", str(e)[:300]) from None
    return CaseResult("ok", jax_state, topo.n_fragments)


def make_case(d: Draw, family: str) -> tuple[dict, bool, str | None, str]:
    """A case of one family: ``(doc, corrupted, base_dir, description)``.

    Families: ``random`` (one of :data:`GENERATORS`), ``piercing`` (:func:`gen_piercing`),
    ``grazing`` (:func:`gen_grazing`),
    ``perturbed`` (a light data scene, valid perturbations), ``corrupted`` (any data scene or
    a random one, one corruption after optional perturbations).
    """
    if family == "piercing":
        return gen_piercing(d), False, None, "piercing"
    if family == "grazing":
        return gen_grazing(d), False, None, "grazing"
    if family == "random":
        g = d.choice(sorted(GENERATORS))
        return GENERATORS[g](d), False, None, f"random {g}"
    if family == "perturbed":
        name = d.choice(LIGHT_SCENES)
        doc = data_doc(name)
        what = perturb(doc, d)
        return doc, False, str(DATA), f"perturbed {name}: {', '.join(what) or 'unchanged'}"
    src = d.choice(LIGHT_SCENES + HEAVY_SCENES + ("random",))
    if src == "random":
        doc, base = GENERATORS[d.choice(sorted(GENERATORS))](d), None
    else:
        doc, base = data_doc(src), str(DATA)
        if d.bool():
            perturb(doc, d)
    how = corrupt(doc, d)
    return doc, True, base, f"corrupted {src}: {how}"
