"""Rank-deficient least squares: Levenberg–Marquardt steps that are minimum-norm.

Minimise ``0.5 · |r(x)|²`` over x ∈ Rⁿ when the data determine only part of x (a bump
table seen by too few pixels). At each iterate the Gram matrix G = JᵀJ is formed without
the Jacobian (:func:`~jaxshade.fitting.identifiability.gram_function`: blocks of JVPs and
VJPs) and eigen-decomposed, G = V Λ Vᵀ; the step is restricted to the determined subspace
V_k (singular values s_i = sqrt(λ_i) > τ · s_max, :mod:`~jaxshade.fitting.identifiability`):

    δ(μ) = −V_k (Λ_k + μ I)⁻¹ V_kᵀ g,      g = Jᵀ r,

a Levenberg–Marquardt step (damping μ adapted by the gain ratio, Nielsen's rule) that is
also the minimum-norm one: it has no component in the undetermined directions, so those
stay at the start; at μ → 0 it is the truncated-SVD (pseudo-inverse) Gauss–Newton step.
There is no inner iterative linear solve, so no inner iteration limit can end the fit; the
fit ends when a step is small (``rtol``, ``atol``), when the gradient in the determined
subspace vanishes, or at ``max_steps`` outer iterations. The returned point is then
``x0 + P_k (x − x0)`` with P_k the projector on the determined subspace *at the solution*:
the start plus the minimum-norm change (components the data do not determine there, which
by definition change the residual by ≤ τ · s_max per unit, are put back at the start).

Why not optimistix with a lineax solver: optimistix's least-squares solvers hand the linear
solver the m × n Jacobian operator, so a minimum-norm lineax solver either materialises it
(``lx.SVD``, ``lx.QR``: 25 GB for a 64 × 64 table seen at 256², three lights) or iterates on
it (``lx.Normal(lx.CG)``, whose ``max_steps`` failure on these ill-conditioned systems ends
the whole LM solve — the failure of issue 14). The n × n eigenproblem here is small next to
the n JVPs that build G, and it gives the rank, the determined subspace and the uncertainty
map of the answer for free.
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import jax
import jax.numpy as jnp
import numpy as np

from .identifiability import (
    DEFAULT_TOLERANCE,
    AbstractGram,
    BlockGram,
    Identifiability,
    as_traced_fn,
    identifiability_from_gram,
)

if TYPE_CHECKING:  # annotations only: strings, never evaluated (__future__)
    from jaxtyping import Array, Float


@dataclass(frozen=True)
class MinNormResult:
    """The outcome of :func:`min_norm_least_squares`.

    - ``x``: shape (n,), the start plus the minimum-norm change (see the module docstring).
    - ``loss``: ``0.5 · |r(x)|²`` at ``x``; ``losses``: after each accepted step.
    - ``iterations``: accepted steps (each one Gram matrix and eigen-decomposition).
    - ``converged``: a step or gradient criterion held (not just ``max_steps`` running out);
      ``message`` says which.
    - ``identifiability``: the rank analysis of r's Jacobian at the solution.
    - ``seconds``: wall time; ``compile_seconds``: of it, the first (compiling) Gram call.
    """

    x: Float[np.ndarray, " n"]
    loss: float
    losses: tuple[float, ...]
    iterations: int
    converged: bool
    message: str
    identifiability: Identifiability
    seconds: float
    compile_seconds: float


@dataclass
class _Damping:
    """Nielsen's Levenberg–Marquardt damping update (μ, ν)."""

    mu: float
    nu: float = 2.0

    def accept(self, rho: float) -> None:
        self.mu *= max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3)
        self.nu = 2.0

    def reject(self) -> None:
        self.mu *= self.nu
        self.nu *= 2.0


def _damped_step(ident: Identifiability, g: np.ndarray, loss: float, loss_fn, x, damping,
                 max_trials: int = 40):
    """Try δ(μ) until the gain ratio is positive; returns (δ, new loss) or (None, loss)."""
    vk = ident.basis
    lam = ident.singular_values[: ident.determined] ** 2
    c = vk.T @ g
    for _ in range(max_trials):
        dc = -c / (lam + damping.mu)
        pred = -(c @ dc + 0.5 * np.sum(lam * dc**2))
        if not pred > 0:
            return None, loss
        delta = vk @ dc
        new = float(loss_fn(jnp.asarray(x + delta)))
        rho = (loss - new) / pred
        if math.isfinite(new) and rho > 1e-4:
            damping.accept(rho)
            return delta, new
        damping.reject()
    return None, loss


@jax.jit
def _half_square(fn, x):
    return 0.5 * jnp.sum(fn(x) ** 2)


def _check_args(x0, rtol, atol, max_steps) -> np.ndarray:
    x0 = np.asarray(x0, dtype=np.float64)
    if x0.ndim != 1 or x0.size == 0 or not np.all(np.isfinite(x0)):
        raise ValueError(f"min_norm_least_squares: x0 must be a finite flat vector, got {x0.shape}")
    for name, v in (("rtol", rtol), ("atol", atol)):
        if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
            raise ValueError(f"min_norm_least_squares: {name} must be finite and >= 0, got {v!r}")
    if isinstance(max_steps, bool) or not isinstance(max_steps, int) or max_steps < 1:
        raise ValueError(
            f"min_norm_least_squares: max_steps must be an int >= 1, got {max_steps!r}"
        )
    return x0


def min_norm_least_squares(
    fn: Callable[[Float[Array, " n"]], Float[Array, " m"]],
    x0: Float[np.ndarray, " n"],
    *,
    tolerance: float = DEFAULT_TOLERANCE,
    rtol: float = 1e-10,
    atol: float = 1e-12,
    max_steps: int = 64,
    gram: AbstractGram | None = None,
    callback: Callable[[int, float, np.ndarray], None] | None = None,
) -> MinNormResult:
    """Minimise ``0.5 · |fn(x)|²`` from ``x0`` with minimum-norm LM steps (module docstring).

    **Arguments:** ``fn``, a jit-able map from n unknowns (float64) to m residuals;
    ``x0``, shape (n,); ``tolerance``, τ, the relative rank tolerance on J's singular
    values; ``rtol``, ``atol``: converged when a step δ has |δ| ≤ rtol · |x − x0| + atol;
    ``max_steps``: accepted steps at most; ``gram``: how G = JᵀJ is formed (default
    :class:`~jaxshade.fitting.identifiability.BlockGram`; :class:`~jaxshade.fitting.coloured.
    ColouredGram` for a bump table: 33 JVPs instead of n JVPs and n VJPs);
    ``callback(step, loss, x)`` after each accepted step.
    """
    t_start = time.perf_counter()
    x0 = _check_args(x0, rtol, atol, max_steps)
    fn = as_traced_fn(fn)  # compiled once per kind of residual (as_traced_fn)
    gram_at = (gram if gram is not None else BlockGram()).build(fn, x0.size)
    loss_fn = functools.partial(_half_square, fn)
    x, losses, damping = x0.copy(), [], None
    compile_seconds, message, converged, step_small = 0.0, "", False, False
    for it in range(max_steps + 1):
        t0 = time.perf_counter()
        gmat, r, g = (np.asarray(a, dtype=np.float64) for a in gram_at(jnp.asarray(x)))
        if it == 0:
            compile_seconds = time.perf_counter() - t0
        ident = identifiability_from_gram(gmat, tolerance)
        loss = 0.5 * float(r @ r)
        if step_small:
            converged, message = True, "step below rtol·|x − x0| + atol"
            break
        if ident.determined == 0 or not np.any(ident.basis.T @ g):
            converged, message = True, "zero gradient in the determined subspace"
            break
        if it == max_steps:
            message = f"max_steps={max_steps} accepted steps taken"
            break
        if damping is None:
            damping = _Damping(mu=1e-8 * float(ident.singular_values[0]) ** 2)
        delta, new = _damped_step(ident, g, loss, loss_fn, x, damping)
        if delta is None:
            converged, message = True, "no step decreases the loss (at a minimum to rounding)"
            break
        x = x + delta
        losses.append(new)
        step_small = np.linalg.norm(delta) <= rtol * np.linalg.norm(x - x0) + atol
        if callback is not None:
            callback(it + 1, new, x)
    x_out = x0 + ident.project(x - x0)
    loss_out = float(loss_fn(jnp.asarray(x_out)))
    return MinNormResult(
        x=x_out, loss=loss_out, losses=tuple(losses), iterations=len(losses),
        converged=converged, message=message, identifiability=ident,
        seconds=time.perf_counter() - t_start, compile_seconds=compile_seconds,
    )
