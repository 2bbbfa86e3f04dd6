"""Running one optimistix solve, one step at a time, for a fixed topology.

The solver is any optimistix least-squares solver (``optx.LevenbergMarquardt``,
``optx.GaussNewton``, ``optx.Dogleg``, ...: the residual vector is handed over) or minimiser
(``optx.BFGS``, ``optx.NonlinearCG``, ...: the loss ``0.5 * sum(r**2)`` is). The loop is the
documented "interactively step through a solve" pattern (``solver.init`` / ``step`` /
``terminate`` / ``postprocess``), with exactly the termination and result rules of
``optx.least_squares``; stepping from Python costs one dispatch per step, and buys a
per-iteration loss history and a progress callback.

Many unknowns (a bump table): use the default (:func:`default_solver`), Levenberg–Marquardt
with CG on the normal equations, which needs only JVPs and VJPs of the render; or
``optx.NonlinearCG``. ``optx.BFGS`` forms no Jacobian either, but keeps a dense n × n
inverse Hessian (128 MiB for a 64 × 64 table), so it is for tens, not thousands, of unknowns.
"""

from __future__ import annotations

import contextvars
import threading
import time
from collections import OrderedDict
from collections.abc import Callable, Hashable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import equinox as eqx
import jax
import jax.flatten_util
import jax.numpy as jnp
import jax.tree_util as jtu
import lineax as lx
import numpy as np
import optimistix as optx

from ..compilation.options import jit as xla_jit
from ..compilation.options import options_key

if TYPE_CHECKING:  # annotations only: strings, never evaluated (__future__)
    from jaxtyping import Array, PyTree

# Dense Jacobians above this many entries (float64: 8 bytes each) are not formed by default.
_DENSE_JACOBIAN_ENTRIES = 2**25
_DENSE_UNKNOWNS = 64


def default_solver(
    n_unknowns: int,
    n_residuals: int | None = None,
    *,
    rtol: float = 1e-8,
    atol: float = 1e-8,
) -> optx.AbstractLeastSquaresSolver:
    """A solver for a least-squares fit of ``n_unknowns`` variables to ``n_residuals`` values.

    - Small problems (``n_unknowns <= 64``, and a dense Jacobian of at most 2**25 entries when
      ``n_residuals`` is given): ``optx.LevenbergMarquardt(rtol, atol)``, which forms the
      Jacobian (one JVP per unknown) and takes QR-based damped steps.
    - Large ones (a bump table): ``optx.LevenbergMarquardt`` with a matrix-free linear solver,
      ``lx.Normal(lx.CG(...))`` on the damped system ``[J; sqrt(λ) I]``: each CG iteration is
      one JVP and one VJP of the render, and no Jacobian matrix is ever formed.
    """
    if isinstance(n_unknowns, bool) or not isinstance(n_unknowns, int) or n_unknowns < 1:
        raise ValueError(f"default_solver: n_unknowns must be a positive int, got {n_unknowns!r}")
    dense = n_unknowns <= _DENSE_UNKNOWNS
    if n_residuals is not None:
        dense = dense and n_unknowns * n_residuals <= _DENSE_JACOBIAN_ENTRIES
    if dense:
        return optx.LevenbergMarquardt(rtol=rtol, atol=atol)
    return optx.LevenbergMarquardt(rtol=rtol, atol=atol, linear_solver=matrix_free_linear_solver())


def matrix_free_linear_solver(
    rtol: float = 1e-10, atol: float = 1e-14, max_steps: int = 2000
) -> lx.AbstractLinearSolver:
    """CG on the normal equations: needs only ``J v`` and ``Jᵀ w`` (JVP and VJP).

    The tolerances are relative to the current residual, which shrinks as the fit converges,
    so the steps stay accurate enough for a Newton-like final rate.
    """
    return lx.Normal(lx.CG(rtol=rtol, atol=atol, max_steps=max_steps))


def is_least_squares_solver(solver: object, where: str) -> bool:
    """True for a least-squares solver, False for a minimiser; ``TypeError`` otherwise."""
    if isinstance(solver, optx.AbstractLeastSquaresSolver):
        return True
    if isinstance(solver, optx.AbstractMinimiser):
        return False
    raise TypeError(
        f"{where}: solver must be an optimistix least-squares solver (e.g. "
        f"optx.LevenbergMarquardt) or minimiser (e.g. optx.BFGS), got {type(solver).__name__}"
    )


@dataclass(frozen=True)
class SolveOutcome:
    """The end of one fixed-topology solve. ``losses[i]`` is the loss after step ``i + 1``.

    ``overflowed``: the solve stopped because a step's evaluation point failed the
    ``overflow_fn`` test of :func:`run_solve` (that step's outcome is dropped: ``y`` is the
    estimate before it); the caller re-buckets and solves again.
    """

    y: PyTree[Array]
    result: optx.RESULTS
    steps: int
    losses: tuple[float, ...]
    compile_seconds: float
    overflowed: bool = False


def _state_loss(state: Any) -> Array | None:
    # Gauss-Newton and quasi-Newton states keep the function info of the last accepted
    # point; reading it avoids a second render per step.
    f_info = getattr(state, "f_info", None)
    if f_info is not None and hasattr(f_info, "as_min"):
        return f_info.as_min()
    return None


class _Compiled:
    """One solver's init, step and postprocess, compiled for one problem.

    The solver state is split as in ``optx``'s own loop: the static part (structure,
    jaxprs) is captured at trace time and only its array leaves go in and out of the
    compiled calls, so a cached step accepts the state of any later solve of the same
    problem.

    With ``store_key`` (the in-process key: it describes the computation) and the program
    store on (:mod:`jaxshade.compilation.store`), the three programs come from the store: a later
    process neither traces nor lowers them. Their outputs are flat arrays, rebuilt here (the
    estimate's structure is ``y0``'s, the result an ``optx.RESULTS`` item).
    """

    def __init__(self, fn, residual_fn, solver, y0, args, options, overflow_fn=None,
                 store_key=None):  # fmt: skip
        self.fn, self.solver, self.options = fn, solver, options
        self.store_key = store_key
        self._y_def = jtu.tree_structure(y0)
        self._n_y = self._y_def.num_leaves
        # shapes only (for _ensure_static): a cached solve must not keep the target alive
        self._y0, self._args = jtu.tree_map(
            lambda x: jax.ShapeDtypeStruct(jnp.shape(x), jnp.result_type(x)), (y0, args))

        def init(y, a):
            # Compiled too: an eager init would re-trace the render (GN's init linearises).
            # The output structure is found here, at trace time: a stored init needs none.
            f_struct, aux_struct = jax.eval_shape(fn, y, a)
            state = solver.init(fn, y, a, options, f_struct, aux_struct, _TAGS)
            dynamic, self.static = eqx.partition(state, eqx.is_array)
            leaves, self.treedef = jtu.tree_flatten(dynamic)
            return (leaves, *self.terminate(y, state, a))

        def step(y, leaves, a):
            state = self.state(leaves)
            new_y, new_state, _ = solver.step(fn, y, a, options, state, _TAGS)
            # As optx's own loop does: terminate is judged on the state after the step.
            terminate, result = self.terminate(y, new_state, a)
            loss = _state_loss(new_state)
            if loss is None:
                loss = 0.5 * jnp.sum(residual_fn(new_y, a) ** 2)
            new_leaves = jtu.tree_leaves(eqx.filter(new_state, eqx.is_array))
            # The optimistix solvers evaluate fn at state.y_eval in a step (the trial point):
            # that is where a fixed-size buffer of the model can overflow.
            overflow = (jnp.asarray(False) if overflow_fn is None
                        else overflow_fn(getattr(state, "y_eval", y), a))  # fmt: skip
            return new_y, new_leaves, terminate, result, loss, overflow

        def post(y, leaves, a, result):
            return solver.postprocess(fn, y, None, a, options, self.state(leaves), _TAGS,
                                      result)[0]  # fmt: skip

        self._traced = (init, step, post)
        self.compile_seconds = 0.0
        self._from_store = False
        if store_key is not None:
            t0 = time.perf_counter()
            self._from_store = self._stored_init(init, y0, args)
            self.compile_seconds = time.perf_counter() - t0
        if not self._from_store:
            t0 = time.perf_counter()
            self.init = xla_jit(init).lower(y0, args).compile()
            leaves0 = self.init.out_info[0]  # ShapeDtypeStructs of the state leaves
            self.step = xla_jit(step).lower(y0, leaves0, args).compile()
            self.compile_seconds = time.perf_counter() - t0

    # -- the program-store path: flat outputs, rebuilt here ---------------------------------
    def _ensure_static(self):
        """self.static / self.treedef, which tracing init sets: a process that read init from
        the store but must trace step or post itself traces init first (abstractly)."""
        if not hasattr(self, "static"):
            jax.eval_shape(self._traced[0], self._y0, self._args)

    def _stored_init(self, init, y0, args) -> bool:
        """Take init from the store (and step, on its first call); False when it cannot be."""
        from ..compilation import store as program_store

        def flat_init(y, a):
            leaves, terminate, result = init(y, a)
            return (*leaves, terminate, *jtu.tree_leaves(result))

        call = program_store.stored("fit-init", flat_init, self.store_key, (y0, args))
        if call is None:
            return False

        def run_init(y, a):
            out = call(y, a)
            return list(out[:-2]), out[-2], _result(out[-1])

        self.init = run_init
        self.step = self._stored_step
        return True

    def _stored_step(self, y, leaves, a):
        from ..compilation import store as program_store

        _, step, _ = self._traced

        def flat_step(y, leaves, a):
            self._ensure_static()
            new_y, new_leaves, terminate, result, loss, overflow = step(y, leaves, a)
            return (*jtu.tree_leaves(new_y), *new_leaves, terminate, *jtu.tree_leaves(result),
                    loss, overflow)  # fmt: skip

        t0 = time.perf_counter()
        call = program_store.stored("fit-step", flat_step, self.store_key, (y, leaves, a))
        if call is None:  # the step could not be exported: trace it here, once
            self._ensure_static()
            jitted = xla_jit(step)
        self.compile_seconds += time.perf_counter() - t0
        n = self._n_y

        def run_step(y, leaves, a):
            if call is None:
                return jitted(y, leaves, a)
            out = call(y, leaves, a)
            new_y = jtu.tree_unflatten(self._y_def, list(out[:n]))
            return new_y, list(out[n:-4]), out[-4], _result(out[-3]), out[-2], out[-1]

        self.step = run_step
        return run_step(y, leaves, a)

    def postprocess(self, y, leaves, args, result):
        """The solver's postprocess of the final estimate (compiled; from the store when on)."""
        _, _, post = self._traced
        if not self._from_store:  # eager, as optx's own loop (the usual postprocess: y as is)
            return post(y, leaves, args, result)
        from ..compilation import store as program_store

        def flat_post(y, leaves, a, result):
            self._ensure_static()
            return tuple(jtu.tree_leaves(post(y, leaves, a, result)))

        if not hasattr(self, "_post_call"):  # read (and compiled) once, on the first solve
            t0 = time.perf_counter()
            self._post_call = program_store.stored("fit-post", flat_post, self.store_key,
                                                   (y, leaves, args, result))  # fmt: skip
            self.compile_seconds += time.perf_counter() - t0
        call = self._post_call
        if call is None:
            self._ensure_static()
            return post(y, leaves, args, result)
        return jtu.tree_unflatten(self._y_def, list(call(y, leaves, args, result)))

    def terminate(self, y, state, args):
        terminate, result = self.solver.terminate(self.fn, y, args, self.options, state, _TAGS)
        finite = jnp.all(jnp.stack([jnp.all(jnp.isfinite(x)) for x in jtu.tree_leaves(y)]))
        return terminate, optx.RESULTS.where(finite, result, optx.RESULTS.nonfinite)

    def state(self, leaves):
        return eqx.combine(self.static, jtu.tree_unflatten(self.treedef, leaves))


def _result(value) -> optx.RESULTS:
    """An ``optx.RESULTS`` item from its value (a stored program's flat output), held on the
    host: the solve loop's ``result == RESULTS.successful`` is then a NumPy comparison, not a
    small program compiled in every process."""
    return jtu.tree_unflatten(jtu.tree_structure(optx.RESULTS.successful), [np.asarray(value)])


_TAGS = frozenset()

class _Lru:
    """At most ``size`` entries, least recently used dropped first; each entry holds an
    object alive beside its value (the model whose ``id`` is in the key stays unique)."""

    def __init__(self, size: int):
        self.size = size
        self._entries: OrderedDict[Hashable, tuple[Any, Any]] = OrderedDict()

    def get(self, key: Hashable, keep_alive: Any = None) -> Any:
        """The value stored under ``key`` (``None`` if none, or if it was stored for
        another ``keep_alive`` object: an id that was reused)."""
        hit = self._entries.get(key)
        if hit is None or (keep_alive is not None and hit[0] is not keep_alive):
            return None
        self._entries.move_to_end(key)
        return hit[1]

    def put(self, key: Hashable, value: Any, keep_alive: Any = None) -> None:
        self._entries[key] = (keep_alive, value)
        self._entries.move_to_end(key)
        while len(self._entries) > self.size:
            self._entries.popitem(last=False)

    def clear(self) -> None:
        self._entries.clear()

    def __len__(self) -> int:
        return len(self._entries)


class CompiledSteps:
    """What a process keeps between fits so that repeated fits of one problem (a noise study,
    a second start) trace and compile nothing: the compiled init and step of each solve
    (``size`` of them, keyed by problem), and each model's image shape.

    :func:`jaxshade.fit` uses :data:`COMPILED_STEPS` unless given another instance;
    :meth:`clear` (or :func:`clear_caches`) drops everything, so the compiled programs can be
    freed (the test suite does so after every module).
    """

    def __init__(self, size: int = 16):
        self.solves = _Lru(size)
        self.image_shapes = _Lru(size)

    def image_shape(self, model: Any, params: Any) -> tuple[int, ...]:
        """``model.image(params).shape``: the model's ``image_shape`` when it has one (the
        Renderer knows it without tracing its image, which costs seconds per process), else
        traced once per model (``jax.eval_shape``)."""
        known = getattr(model, "image_shape", None)
        if isinstance(known, tuple):
            return known
        shape = self.image_shapes.get(id(model), keep_alive=model)
        if shape is None:
            shape = tuple(jax.eval_shape(model.image, params).shape)
            self.image_shapes.put(id(model), shape, keep_alive=model)
        return shape

    def clear(self) -> None:
        self.solves.clear()
        self.image_shapes.clear()


COMPILED_STEPS = CompiledSteps()


def clear_caches() -> None:
    """Drop the compiled fit steps and image shapes that :data:`COMPILED_STEPS` holds."""
    COMPILED_STEPS.clear()


def _structure_key(tree: Any) -> Hashable:
    leaves, treedef = jtu.tree_flatten(tree)
    return treedef, tuple(
        (jnp.shape(x), jnp.result_type(x), bool(getattr(x, "weak_type", False))) for x in leaves
    )


class _DtypeBridge:
    """The solver's own arithmetic runs in the default float type. Under jax_enable_x64 with a
    float32 model, optimistix's scalars (step sizes, LM's damping) are float64 and would
    promote part of a float32 state (a lineax structure mismatch in LM, a state leaf that
    changes dtype between compiled steps in BFGS); so y is float64 for the solver and cast
    to the model's dtype inside the residual, and the residual back."""

    def __init__(self, y0: PyTree[Array]):
        self.y0 = jtu.tree_map(jnp.asarray, y0)
        self.model_dtypes = jtu.tree_map(lambda a: a.dtype, self.y0)
        self.solve_dtype = jnp.result_type(float)

    def to_solver(self, tree):
        return jtu.tree_map(lambda a: a.astype(self.solve_dtype)
                            if jnp.issubdtype(a.dtype, jnp.floating) else a, tree)  # fmt: skip

    def to_model(self, tree):
        return jtu.tree_map(lambda a, d: a.astype(d), tree, self.model_dtypes)

    def functions(self, residual_fn, overflow_fn, least_squares: bool, dense: bool = False):
        """(the solver's fn: residuals or 0.5 |r|², with aux None; the residual; the overflow
        flag or None), all taking the solver's y. ``dense``: the residuals' derivative is
        their Jacobian, formed in one pass (:func:`with_dense_jacobian`)."""

        def solver_residual(y, a):
            return residual_fn(self.to_model(y), a).astype(self.solve_dtype)

        solver_overflow = None
        if overflow_fn is not None:
            def solver_overflow(y, a):
                return overflow_fn(self.to_model(y), a)

        if least_squares and dense:
            def fn(y, a):
                return with_dense_jacobian(solver_residual, y, a), None
        elif least_squares:
            def fn(y, a):
                return solver_residual(y, a), None
        else:
            def fn(y, a):
                r = solver_residual(y, a)
                return 0.5 * jnp.sum(r**2), None
        return fn, solver_residual, solver_overflow


def forms_jacobian(solver: object, y0: PyTree[Array]) -> bool:
    """Whether ``solver`` uses the Jacobian as a matrix, so that forming it once per step
    (:func:`with_dense_jacobian`) replaces its own uses of the linearised residual: a
    Gauss–Newton-family solver (LM, GN, Dogleg) with a dense linear solver (QR, SVD, LU,
    lineax's automatic choice) and at most 64 unknowns. Not the matrix-free CG of a bump
    table, whose Jacobian is never formed."""
    if not isinstance(solver, optx.AbstractGaussNewton):
        return False
    linear = getattr(getattr(solver, "descent", None), "linear_solver", None)
    n = sum(int(jnp.size(x)) for x in jtu.tree_leaves(y0))
    return isinstance(linear, lx.QR | lx.SVD | lx.LU | lx.AutoLinearSolver) and n <= _DENSE_UNKNOWNS


def with_dense_jacobian(residual: Callable[[PyTree[Array], Any], Array], y: PyTree[Array],
                        a: Any) -> Array:
    """``residual(y, a)``, whose derivative in ``y`` is its Jacobian J (R × n), formed with
    one batched forward-mode pass (``jax.jacfwd``) at ``y``.

    Why: optimistix's LM linearises the residual and then applies the linear map twice per
    step (batched over the n unknowns to materialise J for QR, and once more for the trust
    region's predicted reduction), so the compiled step held two copies of the image's
    tangent program. With J formed here, the linear map is ``J @ t``: one copy, a smaller
    step to trace, lower and compile (the numbers: ``experiments/README.md``, "Time to first
    answer").

    How: ``r + J @ (y - stop_gradient(y))`` with ``(J, r)`` formed at ``stop_gradient(y)``:
    the value is ``r`` (the product is of J with exact zeros) and the derivative ``J``. The
    pass itself then carries no tangent of the linearisation around it, so JAX's linearise
    stages it once as plain code, where a ``custom_jvp`` rule holding the same pass was
    partially evaluated equation by equation (measured: a cold ``fit-light``'s step traced,
    lowered and compiled 1.0-2.5 s faster, 4 runs alternating). Consequences, none of which a
    Gauss–Newton-family solver meets: evaluated without differentiation it still forms J,
    and its second derivative in ``y`` is zero, not the residual's.
    """
    flat, unravel = jax.flatten_util.ravel_pytree(y)
    at = jax.lax.stop_gradient(flat)
    jac, r = jax.jacfwd(lambda x: (residual(unravel(x), a),) * 2, has_aux=True)(at)
    return r + jac @ (flat - at)


class PendingArray(jax.ShapeDtypeStruct):
    """An array of ``args`` still being computed by ``fn()`` in a thread: its shape and
    dtype, which are all that tracing, lowering and compiling a solver need, and
    :meth:`result`, its value (the thread joined; its exception raised here).

    :func:`run_solve` takes the value only when the solver's init first runs, so the thread's
    work overlaps the solver's own compile (a fit computes the eye's layer so:
    ``fitting.refresh``). ``fn`` runs in a copy of the caller's context (the XLA setting a
    :func:`jaxshade.compilation.options.preferring` chose holds there too)."""

    def __init__(self, fn: Callable[[], Array], shape, dtype):
        super().__init__(shape, dtype)
        self._out: list = []
        ctx = contextvars.copy_context()

        def work():
            try:
                self._out.append((True, ctx.run(fn)))
            except BaseException as e:  # noqa: BLE001 - raised in the caller by result()
                self._out.append((False, e))

        self._thread = threading.Thread(target=work, name="jaxshade-pending", daemon=True)
        self._thread.start()

    def wait(self) -> None:
        """Wait for the thread, its outcome unread."""
        self._thread.join()

    def result(self) -> Array:
        self.wait()
        ok, value = self._out[0]
        if not ok:
            raise value
        if (jnp.shape(value), jnp.result_type(value)) != (self.shape, self.dtype):
            # the solver was compiled for the announced type: a mismatch is a bug upstream
            raise TypeError(f"PendingArray: announced {self.dtype}{list(self.shape)}, got "
                            f"{jnp.result_type(value)}{list(jnp.shape(value))}")
        return value


def _join_pending(args: Any) -> None:
    """Wait for the threads of ``args``' pending values, their outcome unread."""
    for x in jtu.tree_leaves(args):
        if isinstance(x, PendingArray):
            x.wait()


def _resolved(args: Any) -> Any:
    """``args`` with each :class:`PendingArray` replaced by its value."""
    return jtu.tree_map(lambda x: x.result() if isinstance(x, PendingArray) else x, args)


def run_solve(
    residual_fn: Callable[[PyTree[Array], Any], Array],
    solver: optx.AbstractLeastSquaresSolver | optx.AbstractMinimiser,
    y0: PyTree[Array],
    args: Any,
    *,
    max_steps: int,
    options: dict[str, Any] | None = None,
    on_step: Callable[[int, float, PyTree[Array]], None] | None = None,
    cache_key: Hashable | None = None,
    keep_alive: Any = None,
    cache: CompiledSteps | None = None,
    overflow_fn: Callable[[PyTree[Array], Any], Array] | None = None,
) -> SolveOutcome:
    """Minimise ``0.5 * sum(residual_fn(y, args)**2)`` from ``y0`` with ``solver``.

    ``residual_fn`` and everything it closes over are baked into the compiled steps (so a
    model need not be a pytree); ``args`` (arrays only, or :class:`PendingArray`) are passed
    at run time.
    ``on_step(step, loss, y)`` is called after every step (``step`` counts from 1).
    ``cache_key``: when given, it must identify ``residual_fn``'s computation (given the
    structure of ``y0`` and ``args``); compiled steps are then reused across calls.
    ``keep_alive`` is held with the cache entry (e.g. the model whose ``id`` is in the key).
    ``cache``: where compiled steps are kept (default :data:`COMPILED_STEPS`).
    ``overflow_fn(y, args)``: traced, a bool scalar, True where ``residual_fn`` is not to be
    trusted because a fixed-size buffer of the model overflowed (the renderer's slot buckets,
    ``Renderer.split_flagged``). Each compiled step evaluates it at the point the solver
    evaluates; the first step that flags stops the solve, its outcome dropped
    (``SolveOutcome.overflowed``). This is the value-returning form of an ``eqx.error_if``
    in the model: the compiled steps hold no host callback, so JAX's persistent compilation
    cache keeps them and a second process compiles nothing.
    """
    least_squares = is_least_squares_solver(solver, "fit")
    options = {} if options is None else dict(options)

    bridge = _DtypeBridge(y0)
    fn, solver_residual, solver_overflow = bridge.functions(
        residual_fn, overflow_fn, least_squares, least_squares and forms_jacobian(solver, y0))
    key = None
    if cache_key is not None:
        # the model's dtypes (y0 before the cast) are part of the compiled computation
        # and so are XLA's options (a local fit's steps compile with other ones)
        key = (cache_key, solver, tuple(sorted(options.items())),
               _structure_key((bridge.y0, args)), overflow_fn is not None,
               options_key())  # fmt: skip
    y0 = bridge.to_solver(bridge.y0)
    if key is not None:
        try:
            hash(key)
        except TypeError:
            key = None
    cache = COMPILED_STEPS if cache is None else cache
    compiled = None if key is None else cache.solves.get(key)
    # compile_seconds of this solve: what compiled.compile_seconds grows by (a stored step and
    # postprocess are read and compiled on first use, inside the loop below)
    before = 0.0 if compiled is None else compiled.compile_seconds
    if compiled is None:
        # the in-process key describes the computation across processes too (it is
        # hashable, so it holds no arrays; program_store refuses what it cannot pin)
        try:
            compiled = _Compiled(fn, solver_residual, solver, y0, args, options,
                                 solver_overflow, store_key=key)  # fmt: skip
        except BaseException:
            _join_pending(args)  # no thread of a pending value outlives the solve that failed
            raise
        if key is not None:
            cache.solves.put(key, compiled, keep_alive)
    to_model = bridge.to_model

    args = _resolved(args)  # only now: a pending value was computed while the init compiled
    leaves, terminate, result = compiled.init(y0, args)
    y, losses, n = y0, [], 0
    while not bool(terminate) and bool(result == optx.RESULTS.successful) and n < max_steps:
        new = compiled.step(y, leaves, args)
        if bool(new[5]):
            return SolveOutcome(y=to_model(y), result=result, steps=n, losses=tuple(losses),
                                compile_seconds=compiled.compile_seconds - before,
                                overflowed=True)  # fmt: skip
        y, leaves, terminate, result, loss = new[:5]
        n += 1
        losses.append(float(loss))
        if on_step is not None:
            on_step(n, losses[-1], to_model(y))
    if bool(result == optx.RESULTS.successful) and not bool(terminate):
        result = optx.RESULTS.nonlinear_max_steps_reached
    y = compiled.postprocess(y, leaves, args, result)
    return SolveOutcome(
        y=to_model(y), result=result, steps=n, losses=tuple(losses),
        compile_seconds=compiled.compile_seconds - before
    )
