"""``fit``: a fixed-topology optimistix solve inside a topology-refresh outer loop.

A :class:`~jaxshade.fitting.model.RenderModel`'s image is exact only while its topology holds.
So: solve with the current topology; re-run the clipper at the estimate (``model.refresh``);
if the topology changed, restart from the estimate with the new model; stop when a solve
ends with the topology it started with, then ``model.check`` the answer. A solve that
fails *and* moved the estimate into another topology is not an error: the old formula was
being extrapolated, so the loop restarts with the new one. Validity is checked, not
assumed (``docs/fitting-lights.md``).
"""

from __future__ import annotations

import dataclasses
import functools
import time
import warnings
from collections.abc import Callable, Hashable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal

import jax.tree_util as jtu
import numpy as np
import optimistix as optx

from ..errors import FitError as FitError  # re-exported
from ..rendering.params import RenderParams
from .model import RenderModel, check_render_model
from .parameterisations import AbstractParameterisation, Unknowns, default_parameterisation
from .residuals import ResidualData, residual_data
from .solvers import (
    COMPILED_STEPS,
    CompiledSteps,
    PendingArray,
    default_solver,
    is_least_squares_solver,
    run_solve,
)
from .verdict import Verdict, fit_verdict

if TYPE_CHECKING:  # annotations only: strings, never evaluated (__future__)
    from jaxtyping import Array, ArrayLike, PyTree


@dataclass(frozen=True)
class StepInfo:
    """What ``fit(..., callback=...)`` is told, after every solver step and every refresh.

    ``event``: ``"step"`` (one solver step done) or ``"refresh"`` (the clipper was re-run;
    ``topology_changed`` says whether it found a new topology). ``outer``: the outer step,
    from 0. ``step``: solver steps in this outer step so far; ``iterations``: in the whole
    fit; ``max_steps``: the per-solve limit. ``loss``: ``0.5 * sum(r**2)`` at ``value``, the
    current estimate in user space (the selection's structure).
    """

    event: Literal["step", "refresh"]
    outer: int
    step: int
    iterations: int
    max_steps: int
    loss: float
    value: PyTree[Array]
    topology_changed: bool = False


@dataclass(frozen=True)
class OuterStep:
    """One fixed-topology solve: its topology ``signature``, its end ``value`` (user space)
    and ``loss``, its solver ``steps`` and ``result``, and the loss after each step."""

    signature: Hashable
    value: PyTree[Array]
    loss: float
    steps: int
    result: optx.RESULTS
    losses: tuple[float, ...]


@dataclass(frozen=True)
class FitResult:
    """The outcome of :func:`fit`.

    - ``params``: the fitted :class:`RenderParams`; ``value``: the fitted selection in user
      space (a unit vector for :class:`UnitDirection`).
    - ``loss``: ``0.5 * sum(r**2)`` at ``params`` under the last solve's topology.
    - ``iterations``: solver steps over all outer steps; ``topology_updates``: restarts.
    - ``result``: the optimistix ``RESULTS`` of the last solve.
    - ``topology_stable``: the last refresh found the topology the last solve used (False
      when ``max_refresh`` ran out, or the estimate became non-finite).
    - ``history``: one :class:`OuterStep` per solve; ``loss_history`` flattens their losses.
    - ``seconds``: wall time of the whole fit; ``compile_seconds``: of it, tracing and
      compiling the solver steps (once per topology).
    - ``model``: the model for the topology at ``params`` (what ``refresh`` returned last);
      ``solver``: the solver used (the default one when none was given).
    - ``verdict``: ``"converged"`` (``succeeded`` *and* the residual is what the noise
      explains), ``"local_minimum"`` (``succeeded``, but it is not) or ``"not_converged"``;
      ``residual_rms``: ``sqrt(2 loss / n)``; ``sigma``: the noise level it was compared
      with (see :mod:`jaxshade.fitting.verdict`: σ given to ``fit(noise_sigma=...)`` or
      estimated from the target).
    - ``rebuckets``: solves restarted with more slot head room (a trial step outgrew a
      layer's slot bucket).
    - ``undetermined``: for a fit of one bump table (:func:`select_bump_table`), the table
      directions that no target can determine, whatever the images: the patterns the lookup
      cannot see (:func:`~jaxshade.fitting.null_modes` for the bilinear lookup, 4 for an even
      table; the constant otherwise). They stay at the start. The images may leave more
      undetermined (texels no pixel sees): :func:`jaxshade.fit_bump_table` reports exactly how
      many directions they determine. 0 for other selections.
    - :attr:`solver_message`: the last solve's outcome in words (``result`` is optimistix's
      ``RESULTS`` value, for comparisons).
    - :attr:`events`: the topology events the fitted ``params`` sit on
      (:mod:`jaxshade.topology.events`; the fit's derivatives there are one-sided): a fit
      that ends on one says so, also in its ``repr`` (``on_event=...``).
    """

    params: RenderParams
    value: PyTree[Array]
    loss: float
    iterations: int
    topology_updates: int
    result: optx.RESULTS
    topology_stable: bool
    history: tuple[OuterStep, ...]
    seconds: float
    compile_seconds: float
    model: RenderModel
    solver: optx.AbstractLeastSquaresSolver | optx.AbstractMinimiser
    verdict: Verdict = "not_converged"
    residual_rms: float = float("nan")
    sigma: float = float("nan")
    rebuckets: int = 0
    undetermined: int = 0

    @functools.cached_property
    def events(self) -> tuple:
        """The topology events the fitted ``params`` sit on, for the model's scene (contacts
        when the params carry motions); () for a model without a scene."""
        from ..rendering.events import events_at

        scene = getattr(self.model, "scene", None)
        try:
            return () if scene is None else events_at(scene, self.params)
        except ValueError:  # params that are not this scene's (a stacked model's): no report
            return ()

    def one_sided(self, tangent: RenderParams, step: float) -> tuple:
        """(left, right, jump) (H, W, 3): the one-sided derivatives of the model's image at
        the fitted ``params`` along ``tangent`` (a pytree like the params), for a fit that
        ends on an event (:attr:`events`) — :meth:`jaxshade.rendering.Renderer.one_sided` on
        the fit's last renderer. The tangent is in the params' space: a column of the fit's
        own Jacobian is the tangent its parameterisation maps that unknown to.
        ``TypeError`` for a model without one-sided derivatives (a stacked model)."""
        one_sided = getattr(self.model, "one_sided", None)
        if one_sided is None:
            raise TypeError(f"FitResult.one_sided: the model ({type(self.model).__name__}) "
                            "has no one-sided image derivatives (a Renderer has)")  # fmt: skip
        return one_sided(tangent, step, params=self.params)

    @property
    def solver_message(self) -> str:
        """``"successful"``, or why the last solve stopped (optimistix's message)."""
        if bool(self.result == optx.RESULTS.successful):
            return "successful"
        return optx.RESULTS[self.result] or "unsuccessful"

    def __repr__(self) -> str:
        parts = [f"verdict={self.verdict!r}", f"loss={self.loss:.6g}",
                 f"residual_rms={self.residual_rms:.6g}", f"sigma={self.sigma:.6g}",
                 f"iterations={self.iterations}", f"topology_updates={self.topology_updates}",
                 f"topology_stable={self.topology_stable}", f"solver={self.solver_message!r}"]
        if self.undetermined:
            parts.append(f"undetermined={self.undetermined}")
        kinks = [ev for ev in self.events if ev.kink]
        if kinks:
            parts.append(f"on_event={kinks[0].describe()!r}")
        parts.append(f"seconds={self.seconds:.3g}")
        return f"FitResult({', '.join(parts)})"

    @property
    def succeeded(self) -> bool:
        return self.topology_stable and bool(self.result == optx.RESULTS.successful)

    @property
    def loss_history(self) -> tuple[float, ...]:
        return tuple(x for h in self.history for x in h.losses)


def _undetermined_table_directions(select: Callable, loop: _Loop) -> int:
    """:attr:`FitResult.undetermined` (0 unless ``select`` is exactly one bump table)."""
    m = getattr(select, "bump_table", None)
    if m is None:
        return 0
    from .bump_problem import null_modes  # the bump problem's module: only for table fits

    shape = tuple(loop.params.bump_tables[m].shape)
    if getattr(loop.model, "interpolant", "bilinear") == "bilinear":
        return int(null_modes(shape).shape[0])
    return 1  # any lookup: a constant table has no slope, so no image sees it


def _positive_int(x: object, name: str, minimum: int) -> int:
    if isinstance(x, bool) or not isinstance(x, int) or x < minimum:
        raise ValueError(f"fit: {name} must be an int >= {minimum}, got {x!r}")
    return x


def _all_finite(tree: PyTree[Array]) -> bool:
    # on the host: a jnp test would compile two small programs in every process
    return all(bool(np.all(np.isfinite(np.asarray(x)))) for x in jtu.tree_leaves(tree))


@dataclass(frozen=True)
class _Problem:
    """What stays fixed over one :func:`fit`: the unknowns and residual data, the solver and
    its limits, the callback and the cache of compiled steps."""

    unknowns: Unknowns
    data: ResidualData
    solver: optx.AbstractLeastSquaresSolver | optx.AbstractMinimiser
    select: Callable[[RenderParams], PyTree[Array]]
    parameterisation: PyTree[AbstractParameterisation]
    max_steps: int
    max_refresh: int
    options: dict[str, Any] | None
    callback: Callable[[StepInfo], None] | None
    cache: CompiledSteps


@dataclass
class _Loop:
    """The outer loop's state: the current model, estimate and chart anchor, and the tally."""

    model: RenderModel
    params: RenderParams
    anchor: PyTree[Array]
    iterations: int = 0
    updates: int = 0
    compile_seconds: float = 0.0
    history: list[OuterStep] = field(default_factory=list)
    stable: bool = False
    rebuckets: int = 0


def _residual_problem(pb: _Problem, loop: _Loop):
    """``(residual_fn, args, cache_key, overflow_fn)`` for one fixed-topology solve of
    ``loop.model`` (``overflow_fn`` is ``None`` unless the model has ``split_flagged``)."""
    model, unknowns = loop.model, pb.unknowns
    over_eye = getattr(model, "split_over_eye", None)
    if over_eye is not None and not _reaches_eye(pb.select, loop.params, model.eye_inputs):
        # The unknowns are light or bump-table values: the eye's layer is the same at every
        # trial point, so it is rendered here, once per solve, and passed in as data; the
        # compiled step renders only the lights' layers (a third smaller, and faster to run).
        static_key, dynamic, eye_fn, apply, overflow = over_eye()
        params = loop.params
        # In a thread: its compile (when its program is not stored yet) overlaps the trace
        # and compile of the solver's init on the other core. Its slot overflow needs no
        # look: the step's overflow flag covers every layer, the eye's too, at the first
        # step already (y_eval is the start), and the solve then re-buckets.
        eye = PendingArray(lambda: eye_fn(dynamic, params)[0], model.image_shape,
                           model.image_dtype)  # fmt: skip

        def residual_fn(z, args):
            d, base, anc, dyn, eye = args
            return d(apply(dyn, eye, unknowns.params(z, base, anc)))

        def overflow_fn(z, args):
            _, base, anc, dyn, _ = args
            return overflow(dyn, unknowns.params(z, base, anc))

        return residual_fn, (pb.data, params, loop.anchor, dynamic, eye), (
            static_key, "over-eye", pb.select, pb.parameterisation), overflow_fn
    flagged = getattr(model, "split_flagged", None)
    if flagged is not None:
        # As below, and the slot overflow comes back as a value (no host callback in the
        # compiled step, so the persistent compilation cache keeps it).
        static_key, dynamic, apply, overflow = flagged()

        def residual_fn(z, args):
            d, base, anc, dyn = args
            return d(apply(dyn, unknowns.params(z, base, anc)))

        def overflow_fn(z, args):
            _, base, anc, dyn = args
            return overflow(dyn, unknowns.params(z, base, anc))

        return residual_fn, (pb.data, loop.params, loop.anchor, dynamic), (
            static_key, pb.select, pb.parameterisation), overflow_fn
    split = getattr(model, "split", None)
    if split is not None:
        # The model can hand over its arrays: compiled steps are keyed by its static part
        # only, so a new topology of the same sizes reuses them (see Renderer.split).
        static_key, dynamic, apply = split()

        def residual_fn(z, args):
            d, base, anc, dyn = args
            return d(apply(dyn, unknowns.params(z, base, anc)))

        return residual_fn, (pb.data, loop.params, loop.anchor, dynamic), (
            static_key, pb.select, pb.parameterisation), None

    def residual_fn(z, args):
        d, base, anc = args
        return d(model.image(unknowns.params(z, base, anc)))

    # Same model object and selection => same computation: reuse its compiled steps.
    return residual_fn, (pb.data, loop.params, loop.anchor), (
        id(model), pb.select, pb.parameterisation), None


class _Leaf:
    """A stand-in for one leaf of a RenderParams (:func:`_reaches_eye`)."""

    def __init__(self, index: int):
        self.index = index


def _reaches_eye(select: Callable[[RenderParams], PyTree[Array]], params: RenderParams,
                 eye_inputs: Callable[[RenderParams], PyTree[Array]]) -> bool:
    """Whether the arrays ``select`` picks include an input of the eye's layer (what
    ``eye_inputs`` returns: the model's ``eye_inputs``, e.g. ``Renderer.eye_inputs``):
    both are called on a copy of ``params`` whose leaves are stand-ins, as ``eqx.tree_at``
    calls its ``where``. True also when that cannot tell (``select`` computes instead of
    picking): the full render is then always right."""
    leaves, treedef = jtu.tree_flatten(params)
    stand_ins = jtu.tree_unflatten(treedef, [_Leaf(i) for i in range(len(leaves))])
    try:
        picked = jtu.tree_leaves(select(stand_ins), is_leaf=lambda x: isinstance(x, _Leaf))
    except Exception:  # noqa: BLE001 - a select that does arithmetic: cannot tell
        return True
    if not all(isinstance(x, _Leaf) for x in picked):
        return True
    eye_ids = {x.index for x in jtu.tree_leaves(eye_inputs(stand_ins),
                                                 is_leaf=lambda x: isinstance(x, _Leaf))}
    return any(x.index in eye_ids for x in picked)


MAX_WIDEN = 4  # re-buckets with doubled slot head room allowed per solve (16x at most)


SLOT_OVERFLOW = "needs more slots than n_slots"


def outgrew_slots(error: BaseException) -> bool:
    """Whether ``error`` is the rasterizer's slot overflow (a layer needed more slots than
    its bucket at some trial point of a solve; ``jaxshade.rendering.raster``)."""
    return SLOT_OVERFLOW in str(error)


def _solve_once(pb: _Problem, loop: _Loop) -> OuterStep:
    """One fixed-topology solve from the current estimate; updates ``loop`` and returns it."""
    outer, done, anchor, unknowns = len(loop.history), loop.iterations, loop.anchor, pb.unknowns
    problem = _residual_problem(pb, loop)
    on_step = None
    if pb.callback is not None:

        def on_step(n, loss, z):
            pb.callback(StepInfo("step", outer, n, done + n, pb.max_steps, loss,
                                 unknowns.to_user(z, anchor)))

    for attempt in range(MAX_WIDEN + 1):
        residual_fn, args, cache_key, overflow_fn = problem
        widen = getattr(loop.model, "widened", None)
        try:
            out = run_solve(residual_fn, pb.solver, unknowns.to_internal(anchor, anchor), args,
                            max_steps=pb.max_steps, options=pb.options, on_step=on_step,
                            cache_key=cache_key, keep_alive=loop.model, cache=pb.cache,
                            overflow_fn=overflow_fn)  # fmt: skip
        except RuntimeError as e:  # raised by a compiled step (a model's eqx.error_if)
            if attempt == MAX_WIDEN or widen is None or not outgrew_slots(e):
                raise
        else:
            if not out.overflowed:
                break
            if attempt == MAX_WIDEN or widen is None:
                raise RuntimeError(f"fit: a layer {SLOT_OVERFLOW} after {attempt} re-buckets "
                                   "with doubled slot head room")
        # A trial step lengthened an edge past its layer's slot bucket: re-bucket with
        # twice the head room at the solve's start and solve again from there.
        loop.model = widen(loop.params)
        loop.rebuckets += 1
        problem = _residual_problem(pb, loop)
    loop.iterations += out.steps
    loop.compile_seconds += out.compile_seconds
    loop.params = unknowns.params(out.y, loop.params, anchor)
    loss = out.losses[-1] if out.losses else float("nan")
    step = OuterStep(loop.model.signature, unknowns.to_user(out.y, anchor), loss, out.steps,
                     out.result, out.losses)
    loop.history.append(step)
    return step


def _refresh(pb: _Problem, loop: _Loop, step: OuterStep) -> bool:
    """Re-run the clipper at the estimate; True when the outer loop should go on."""
    if not _all_finite(step.value):
        return False  # nowhere to refresh at
    new_model = loop.model.refresh(loop.params)
    changed = new_model.signature != loop.model.signature
    if pb.callback is not None:
        pb.callback(StepInfo("refresh", len(loop.history) - 1, step.steps, loop.iterations,
                             pb.max_steps, step.loss, step.value, topology_changed=changed))
    loop.model = new_model
    if not changed:
        loop.stable = True
        return False
    if loop.updates == pb.max_refresh:
        return False
    loop.updates += 1
    # Re-anchor: the next solve's chart is centred on the current estimate.
    loop.anchor = pb.unknowns.anchor(loop.params)
    return True


def _failure(pb: _Problem, loop: _Loop) -> str:
    """Why a fit that did not succeed failed, for :class:`FitError`'s message."""
    last = loop.history[-1]
    if loop.stable:
        why = f"the solver failed: {optx.RESULTS[last.result]}"
    elif _all_finite(last.value):
        why = f"the topology did not settle within max_refresh={pb.max_refresh} restarts"
    else:
        why = "the estimate became non-finite"
    return (f"fit: {why} (select={pb.select!r}, {loop.iterations} steps, {loop.updates} "
            f"topology updates, loss {last.loss:.6g})")


def fit(
    model: RenderModel,
    params0: RenderParams,
    target: ArrayLike,
    *,
    select: Callable[[RenderParams], PyTree[Array]],
    parameterisation: PyTree[AbstractParameterisation] | None = None,
    solver: optx.AbstractLeastSquaresSolver | optx.AbstractMinimiser | None = None,
    max_steps: int = 256,
    max_refresh: int = 8,
    throw: bool = True,
    mask: ArrayLike | None = None,
    weights: ArrayLike | None = None,
    callback: Callable[[StepInfo], None] | None = None,
    options: dict[str, Any] | None = None,
    cache: CompiledSteps | None = None,
    noise_sigma: float | None = None,
) -> FitResult:
    """Fit the parameters chosen by ``select`` so that ``model.image`` matches ``target``.

    **Arguments:**

    - ``model``: a :class:`~jaxshade.fitting.model.RenderModel` whose topology is valid at
      ``params0`` (``fit`` refreshes it as the estimate moves).
    - ``params0``: the start; everything not selected stays as it is here.
    - ``target``: shape ``(rows, cols, 3)``, the model's image shape.
    - ``select``: ``eqx.tree_at``-style function picking the fitted arrays, e.g.
      :func:`~jaxshade.fitting.select_light_position` or ``lambda p: p.lights[0].position``.
    - ``parameterisation``: how each selected array is written for the solver (see
      :mod:`jaxshade.fitting.parameterisations`); ``None``: the selection's
      ``default_parameterisation`` if it has one, else ``Identity()``.
    - ``solver``: an optimistix least-squares solver or minimiser (the API is chosen from
      its type); ``None``: :func:`~jaxshade.fitting.default_solver` for the problem's size.
    - ``max_steps``: solver steps per outer step. ``max_refresh``: topology restarts allowed.
    - ``throw``: raise :class:`FitError` if the last solve failed or the topology did not
      settle; with ``False`` the outcome is in ``result.result`` / ``topology_stable``.
    - ``mask``, ``weights``: see :func:`~jaxshade.fitting.residuals.residual_data`.
    - ``callback``: called with a :class:`StepInfo` after every step and refresh.
    - ``options``: passed to the solver (e.g. ``{"jac": "bwd"}`` for Gauss-Newton types).
    - ``cache``: the :class:`~jaxshade.fitting.solvers.CompiledSteps` that keeps compiled steps
      between fits; ``None``: the process-wide one (cleared by ``jaxshade.clear_caches()``).
    - ``noise_sigma``: the target's pixel noise σ for the verdict; ``None``: estimated from
      the target (:func:`~jaxshade.fitting.verdict.estimate_noise_sigma`).

    ``model.check`` is called on the result whenever the topology settled; whatever it
    raises propagates, ``throw`` or not (it means the renderer, not the fit, is wrong).
    """
    t_start = time.perf_counter()
    check_render_model(model, "fit")
    if not isinstance(params0, RenderParams):
        raise TypeError(f"fit: params0 must be a RenderParams, got {type(params0).__name__}")
    max_steps = _positive_int(max_steps, "max_steps", 1)
    max_refresh = _positive_int(max_refresh, "max_refresh", 0)
    if parameterisation is None:
        parameterisation = default_parameterisation(select)
    cache = COMPILED_STEPS if cache is None else cache
    unknowns = Unknowns(select, parameterisation, "fit")
    loop = _Loop(model, params0, unknowns.anchor(params0))
    data = residual_data(target, image_shape=cache.image_shape(model, params0), mask=mask,
                         weights=weights, where="fit")
    if solver is None:
        solver = default_solver(unknowns.n_unknowns(loop.anchor), data.size)
    is_least_squares_solver(solver, "fit")
    pb = _Problem(unknowns, data, solver, select, parameterisation, max_steps, max_refresh,
                  options, callback, cache)
    while _refresh(pb, loop, _solve_once(pb, loop)):
        pass
    if loop.stable:
        loop.model.check(loop.params)
    last = loop.history[-1]
    result = FitResult(
        params=loop.params,
        value=last.value,
        loss=last.loss,
        iterations=loop.iterations,
        topology_updates=loop.updates,
        result=last.result,
        topology_stable=loop.stable,
        history=tuple(loop.history),
        seconds=time.perf_counter() - t_start,
        compile_seconds=loop.compile_seconds,
        model=loop.model,
        solver=solver,
        rebuckets=loop.rebuckets,
    )
    judged = fit_verdict(result, target, noise_sigma=noise_sigma, mask=mask, weights=weights,
                         dtype=pb.data.target.dtype)
    result = dataclasses.replace(result, verdict=judged.verdict,
                                 residual_rms=judged.residual_rms, sigma=judged.sigma,
                                 undetermined=_undetermined_table_directions(select, loop))
    if result.undetermined:
        warnings.warn(
            f"fit: {result.undetermined} of the bump table's {unknowns.n_unknowns(loop.anchor)} "
            "directions are invisible to the lookup and stay at the start (null_modes); "
            "jaxshade.fit_bump_table reports how many the targets determine",
            stacklevel=2,
        )
    if throw and not result.succeeded:
        raise FitError(_failure(pb, loop), result)
    return result
