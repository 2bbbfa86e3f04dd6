"""Blinn bump mapping in JAX ("Simulation of Wrinkled Surfaces", 1978).

A bump table F holds one period of a displacement function: ``table[r, c]`` is F at
(u, v) = (c / w, r / h) (``docs/conventions.md``, ``docs/scene-format.md``). The surface
point P(u, v) is imagined displaced to P + F N/|N|; Blinn's first-order normal of that surface is

    N' = N + D,   D = (Fu (N × Pv) − Fv (N × Pu)) / |N|          (mode "blinn")

and his scale-invariant variant (section 4) rescales D to D' = a D |N| / |D| with
a = sqrt(Fu² + Fv²) (mode "scale_invariant"), so that tan(angle(N, N')) = a whatever the size of
the object.

Frames (Pu, Pv, N)
------------------
* Planar polygon with affine uv: Pu = ∂P/∂u and Pv = ∂P/∂v are constant vectors in the plane
  (:func:`uv_tangents`, least squares on the affine map) and N = Pu × Pv.
* Orientation: the renderer wants N on the polygon's *front*. When the uv map is mirrored
  (Pu × Pv points to the back), flipping N flips D as well (D is linear in N), and the plain
  formula would then turn every bump into a dent seen from the front. :func:`perturbed_normal`
  therefore multiplies D by σ = sign(N · (Pu × Pv)) (σ = +1 when N = Pu × Pv, i.e. exactly
  Blinn's formula): F always displaces the surface toward the given N, whatever the
  handedness of the uv map. Seen from the back of a two-sided polygon (N flipped by the caller)
  the correspondence reverses, as Blinn notes: bumps look like dents.
* Smooth-shaded tessellations: :func:`bump_normal` takes the normal's *direction* only (the
  unit front normal, or the interpolated vertex normal) and rescales it to |Pu × Pv|, the length
  Blinn's derivation assumes (in "blinn" mode the ratio |D| / |N| sets the bump angle).

Everything here is differentiable with respect to the table values, uv, the frame vectors and
``scale``; every square root and division is guarded (double ``where``) so flat tables, zero D
and zero a give finite values and finite gradients in float32 and float64.
"""

from __future__ import annotations

import abc
import functools
import math
import numbers
from typing import TYPE_CHECKING, ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..scene.model import newell_normal
from .numerics import safe_norm, safe_normalize

if TYPE_CHECKING:  # annotations only: strings, never evaluated (__future__)
    from jaxtyping import Array, ArrayLike, Float

MODES = ("blinn", "scale_invariant")
INTERPOLANTS = ("bilinear", "bicubic")


# ---------------------------------------------------------------------------- guarded helpers
def _safe_sqrt(s: Float[Array, " ..."]) -> Float[Array, " ..."]:
    """sqrt(s) for s ≥ 0 with a zero (not NaN/inf) gradient at s = 0."""
    pos = s > 0
    return jnp.where(pos, jnp.sqrt(jnp.where(pos, s, 1)), 0)


# ---------------------------------------------------------------------------- argument checks
def _as_table(table: ArrayLike, where: str) -> Float[Array, "h w"]:
    table = jnp.asarray(table)
    if table.ndim != 2:
        raise ValueError(f"{where}: table must be 2-D (h, w), got shape {table.shape}")
    if table.shape[0] < 2 or table.shape[1] < 2:
        # one-cell tables have no neighbours to difference: F would be constant, Fu = Fv = 0
        raise ValueError(f"{where}: table must be at least 2x2, got shape {table.shape}")
    if not jnp.issubdtype(table.dtype, jnp.floating):
        table = table.astype(float)
    return table


def _check_choice(value: str, allowed: tuple[str, ...], name: str, where: str) -> None:
    if not isinstance(value, str) or value not in allowed:
        raise ValueError(f"{where}: {name} must be one of {allowed}, got {value!r}")


def _as_repeat(repeat, where: str) -> tuple:
    try:
        ru, rv = repeat
    except (TypeError, ValueError):
        raise ValueError(f"{where}: repeat must be a pair (ru, rv), got {repeat!r}") from None
    return ru, rv


def _broadcast_frame(n, pu, pv, fu, fv, dtype=None):
    """Broadcast (..., 3) vectors and (...) scalars explicitly to one batch shape.

    Explicit, so that the module works under ``jax_numpy_rank_promotion="raise"``.
    """
    vecs = [jnp.asarray(a, dtype=dtype) for a in (n, pu, pv)]
    scal = [jnp.asarray(a, dtype=dtype) for a in (fu, fv)]
    for name, a in zip(("n", "pu", "pv"), vecs):
        if a.ndim < 1 or a.shape[-1] != 3:
            raise ValueError(f"{name} must have shape (..., 3), got {a.shape}")
    try:
        batch = jnp.broadcast_shapes(*(a.shape[:-1] for a in vecs), *(a.shape for a in scal))
    except ValueError:
        shapes = [a.shape for a in vecs + scal]
        raise ValueError(f"n, pu, pv, fu, fv do not broadcast: shapes {shapes}") from None
    vecs = [jnp.broadcast_to(a, batch + (3,)) for a in vecs]
    scal = [jnp.broadcast_to(a, batch) for a in scal]
    return (*vecs, *scal)


# ---------------------------------------------------------------------------- interpolation weights
def _catmull_rom_weights(f: Float[Array, " ..."]) -> Float[Array, "... 4"]:
    f2, f3 = f * f, f * f * f
    return 0.5 * jnp.stack(
        [-f3 + 2 * f2 - f, 3 * f3 - 5 * f2 + 2, -3 * f3 + 4 * f2 + f, f3 - f2], axis=-1
    )


def _catmull_rom_dweights(f: Float[Array, " ..."]) -> Float[Array, "... 4"]:
    """d/df of :func:`_catmull_rom_weights` (the analytic derivative, per table cell)."""
    f2 = f * f
    return 0.5 * jnp.stack(
        [-3 * f2 + 4 * f - 1, 9 * f2 - 10 * f, -9 * f2 + 8 * f + 1, 3 * f2 - 2 * f], axis=-1
    )


def _bilinear_lookup(table, x0, y0, fx, fy, su, sv):
    """Blinn's scheme with the 12 entries it uses gathered one by one (no 4×4 patch, no einsum:
    several times faster, same values). Entries are taken relative to the cell's corner so
    that a constant table gives Fu = Fv = 0 exactly. ``su``, ``sv``: ru·w and rv·h."""
    h, w = table.shape
    c = [jnp.mod(x0 + o, w).astype(jnp.int32) for o in (-1, 0, 1, 2)]
    r = [jnp.mod(y0 + o, h).astype(jnp.int32) for o in (-1, 0, 1, 2)]
    flat = table.reshape(-1)
    corner = flat[r[1] * w + c[1]]

    def t(i, j):  # F at row offset i − 1, column offset j − 1 from the corner, minus the corner
        return flat[r[i] * w + c[j]] - corner

    def lerp(a, b, s):
        return a + (b - a) * s

    f12, f21, f22 = t(1, 2), t(2, 1), t(2, 2)
    f11 = jnp.zeros_like(f12)
    f = corner + lerp(lerp(f11, f12, fx), lerp(f21, f22, fx), fy)
    du = lerp(lerp(f12 - t(1, 0), t(1, 3) - f11, fx), lerp(f22 - t(2, 0), t(2, 3) - f21, fx), fy)
    dv = lerp(lerp(f21 - t(0, 1), f22 - t(0, 2), fx), lerp(t(3, 1) - f11, t(3, 2) - f12, fx), fy)
    return f, 0.5 * du * su, 0.5 * dv * sv


# ---------------------------------------------------------------------------- strategies
class AbstractInterpolant(eqx.Module):
    """How F and (Fu, Fv) are read from the table between its entries."""

    name: eqx.AbstractClassVar[str]

    @abc.abstractmethod
    def lookup(self, table, x0, y0, fx, fy, su, sv):
        """(F, Fu, Fv) in the cell with corner (x0, y0) at fractions (fx, fy); ``su`` = ru·w
        and ``sv`` = rv·h convert per-cell derivatives to per-unit-u (v) ones."""


class Bilinear(AbstractInterpolant):
    """Blinn section 3: F bilinear; Fu, Fv central differences one table cell apart."""

    name: ClassVar[str] = "bilinear"

    def lookup(self, table, x0, y0, fx, fy, su, sv):
        return _bilinear_lookup(table, x0, y0, fx, fy, su, sv)


class Bicubic(AbstractInterpolant):
    """Catmull–Rom on the 4×4 neighbourhood (C¹, interpolates the entries)."""

    name: ClassVar[str] = "bicubic"

    def lookup(self, table, x0, y0, fx, fy, su, sv):
        return _bicubic_lookup(table, x0, y0, fx, fy, su, sv)


class AbstractBumpMode(eqx.Module):
    """How Blinn's displacement D of the normal is scaled."""

    name: eqx.AbstractClassVar[str]

    @abc.abstractmethod
    def scaled(self, d, fu, fv, nn):
        """D for N' = N + D, from Blinn's first-order D, (Fu, Fv) and |N|."""


class BlinnMode(AbstractBumpMode):
    """``"blinn"``: N' = N + D (the ratio |D| / |N| sets the bump angle)."""

    name: ClassVar[str] = "blinn"

    def scaled(self, d, fu, fv, nn):
        return d


class ScaleInvariantMode(AbstractBumpMode):
    """``"scale_invariant"`` (Blinn section 4): D' = a |N| D / |D|, a = sqrt(Fu² + Fv²)."""

    name: ClassVar[str] = "scale_invariant"

    def scaled(self, d, fu, fv, nn):
        a = _safe_sqrt(fu * fu + fv * fv)
        nd = safe_norm(d)
        dpos = nd > 0
        return d * jnp.where(dpos, a * nn / jnp.where(dpos, nd, 1), 0)[..., None]


_INTERPOLANTS = {c.name: c for c in (Bilinear, Bicubic)}
_MODES = {c.name: c for c in (BlinnMode, ScaleInvariantMode)}


def as_interpolant(value: str | AbstractInterpolant, where: str = "lookup") -> AbstractInterpolant:
    """The interpolant object for ``"bilinear"`` / ``"bicubic"`` (objects pass through)."""
    if isinstance(value, AbstractInterpolant):
        return value
    _check_choice(value, INTERPOLANTS, "interpolant", where)
    return _INTERPOLANTS[value]()


def as_bump_mode(
    value: str | AbstractBumpMode, where: str = "perturbed_normal"
) -> AbstractBumpMode:
    """The mode object for ``"blinn"`` / ``"scale_invariant"`` (objects pass through)."""
    if isinstance(value, AbstractBumpMode):
        return value
    _check_choice(value, MODES, "mode", where)
    return _MODES[value]()


# ---------------------------------------------------------------------------- public API
@functools.partial(jax.jit, static_argnames=("interpolant",))
def lookup(
    table: Float[ArrayLike, "h w"],
    uv: Float[ArrayLike, "... 2"],
    *,
    repeat=(1.0, 1.0),
    interpolant: str | AbstractInterpolant = "bilinear",
) -> tuple[Float[Array, " ..."], Float[Array, " ..."], Float[Array, " ..."]]:
    """F and its surface derivatives (Fu, Fv) = (∂F/∂u, ∂F/∂v) at surface parameters ``uv``.

    The table is periodic: F is evaluated at (ru·u, rv·v) modulo 1 by modular indexing (any
    table size, not only powers of two). With x = ru·u·w and y = rv·v·h in table cells:

    * ``"bilinear"`` (Blinn section 3): F is bilinear between the four surrounding entries;
      Fu = ru · (F(x + 1) − F(x − 1)) · w / 2, i.e. a central difference one table cell apart
      (e = 1/w in table units) followed by the chain rule for ``repeat``; likewise Fv with h.
      Fu, Fv are then continuous although F's own slope is not.
    * ``"bicubic"``: Catmull–Rom (C¹, interpolates the entries) on the 4×4 neighbourhood, with
      its analytic derivative times ru·w (resp. rv·h).

    Args:
        table: (h, w) one period of F, at least 2×2.
        uv: (..., 2) surface parameters (u, v); any real values (the table wraps).
        repeat: (ru, rv) replication counts per unit of u and v.
        interpolant: ``"bilinear"`` or ``"bicubic"``, or the strategy object
            (:class:`Bilinear`, :class:`Bicubic`).

    Returns:
        (F, Fu, Fv), each of shape (...), in units of the table values (per unit u or v).
    """
    where = "lookup"
    table = _as_table(table, where)
    interp = as_interpolant(interpolant, where)
    ru, rv = _as_repeat(repeat, where)
    uv = jnp.asarray(uv, dtype=table.dtype)
    if uv.ndim < 1 or uv.shape[-1] != 2:
        raise ValueError(f"{where}: uv must have shape (..., 2), got {uv.shape}")
    h, w = table.shape

    x = ru * uv[..., 0] * w
    y = rv * uv[..., 1] * h
    x0, y0 = jnp.floor(x), jnp.floor(y)
    return interp.lookup(table, x0, y0, x - x0, y - y0, ru * w, rv * h)


def _bicubic_lookup(table, x0, y0, fx, fy, su, sv):
    """Catmull–Rom on the 4×4 neighbourhood of the cell, with its analytic derivative."""
    h, w = table.shape
    # the 4x4 neighbourhood, rows y0-1..y0+2 and columns x0-1..x0+2, wrapped
    # (wrapping in floating point is exact for integers below 2**24 / 2**53; then cast)
    offs = jnp.arange(-1, 3, dtype=table.dtype).reshape((1,) * x0.ndim + (4,))
    cols = jnp.mod(x0[..., None] + offs, w).astype(jnp.int32)
    rows = jnp.mod(y0[..., None] + offs, h).astype(jnp.int32)
    patch = table[rows[..., :, None], cols[..., None, :]]  # (..., 4 rows, 4 cols)
    # work relative to the cell's corner entry: every derivative stencil sums to zero, so a
    # constant table gives Fu = Fv = 0 exactly (not float32 noise times w·scale)
    corner = patch[..., 1, 1]
    patch = patch - corner[..., None, None]

    def combine(wy, wx):
        return jnp.einsum("...a,...ab,...b->...", wy, patch, wx)

    cy, cx = _catmull_rom_weights(fy), _catmull_rom_weights(fx)
    f = corner + combine(cy, cx)
    fu = combine(cy, _catmull_rom_dweights(fx)) * su
    fv = combine(_catmull_rom_dweights(fy), cx) * sv
    return f, fu, fv


@functools.partial(jax.jit, static_argnames=("mode",))
def perturbed_normal(
    n: Float[ArrayLike, "... 3"], pu: Float[ArrayLike, "... 3"], pv: Float[ArrayLike, "... 3"],
    fu: Float[ArrayLike, " ..."],
    fv: Float[ArrayLike, " ..."],
    *,
    mode: str | AbstractBumpMode = "blinn",
) -> Float[Array, "... 3"]:
    """Blinn's perturbed unit normal from the frame and the derivatives of F.

    D = σ (Fu (N × Pv) − Fv (N × Pu)) / |N| with σ = sign(N · (Pu × Pv)) (+1 for N = Pu × Pv:
    see the module docstring, "Orientation"); ``"blinn"``: N' = N + D; ``"scale_invariant"``:
    N' = N + a |N| D / |D| with a = sqrt(Fu² + Fv²). Blinn's D is perpendicular to N, so N'
    never flips to the back, however large F is: it tends to the tangent plane.

    Args:
        n: (..., 3) unnormalised surface normal N (for Blinn's formula, |N| = |Pu × Pv|).
        pu, pv: (..., 3) ∂P/∂u and ∂P/∂v.
        fu, fv: (...) ∂F/∂u and ∂F/∂v of the displacement (already multiplied by any scale).
        mode: ``"blinn"`` or ``"scale_invariant"``, or the strategy object
            (:class:`BlinnMode`, :class:`ScaleInvariantMode`).

    Returns:
        (..., 3) unit N' (the zero vector where N = 0). All arguments broadcast.
    """
    strategy = as_bump_mode(mode, "perturbed_normal")
    n, pu, pv, fu, fv = _broadcast_frame(n, pu, pv, fu, fv)
    nn = safe_norm(n)
    pos = nn > 0
    inv_nn = jnp.where(pos, 1 / jnp.where(pos, nn, 1), 0)
    sigma = jnp.where(jnp.sum(n * jnp.cross(pu, pv), axis=-1) < 0, -1, 1)
    factor = (sigma * inv_nn)[..., None]
    d = (fu[..., None] * jnp.cross(n, pv) - fv[..., None] * jnp.cross(n, pu)) * factor
    return safe_normalize(n + strategy.scaled(d, fu, fv, nn))


@functools.partial(jax.jit, static_argnames=("mode", "interpolant"))
def bump_normal(
    table: Float[ArrayLike, "h w"],
    uv: Float[ArrayLike, "... 2"],
    n: Float[ArrayLike, "... 3"], pu: Float[ArrayLike, "... 3"], pv: Float[ArrayLike, "... 3"],
    *,
    repeat=(1.0, 1.0),
    scale=1.0,
    mode: str | AbstractBumpMode = "blinn",
    interpolant: str | AbstractInterpolant = "bilinear",
) -> Float[Array, "... 3"]:
    """The bump-mapped unit normal at ``uv``: :func:`lookup` then :func:`perturbed_normal`.

    Args:
        table: (h, w) one period of F (apply :func:`filter_table` first for Blinn section 5).
        uv: (..., 2) surface parameters.
        n: (..., 3) direction of the front normal (flat polygon) or of the interpolated vertex
            normal (smooth shading); any non-zero length: it is rescaled to |Pu × Pv|.
        pu, pv: (..., 3) ∂P/∂u, ∂P/∂v (see :func:`uv_tangents`).
        repeat: (ru, rv) replication counts.
        scale: F is multiplied by it; units of the surface's own length.
        mode, interpolant: as in :func:`perturbed_normal` and :func:`lookup`.

    Returns:
        (..., 3) unit perturbed normal.
    """
    mode = as_bump_mode(mode, "bump_normal")
    _, fu, fv = lookup(table, uv, repeat=repeat, interpolant=interpolant)
    n, pu, pv, fu, fv = _broadcast_frame(n, pu, pv, fu, fv, dtype=fu.dtype)
    big_n = safe_normalize(n) * safe_norm(jnp.cross(pu, pv))[..., None]
    return perturbed_normal(big_n, pu, pv, scale * fu, scale * fv, mode=mode)


@functools.partial(jax.jit, static_argnames=("width",))
def filter_table(table: Float[ArrayLike, "h w"], width: float) -> Float[Array, "h w"]:
    """Periodic Gaussian smoothing of F against aliasing (Blinn section 5).

    The kernel is the sampled Gaussian exp(−d² / (2 width²)) over all integer offsets d,
    wrapped onto the period and normalised to sum 1 (truncated at 12 σ, where it is below
    1e-31); the convolution is circular, done with real FFTs along each axis, so it is exact
    and differentiable in the table. ``width`` (σ in table cells) is static; 0 is the identity.
    """
    table = _as_table(table, "filter_table")
    if (
        isinstance(width, bool)
        or not isinstance(width, numbers.Real)
        or not math.isfinite(width)
        or width < 0
    ):
        raise ValueError(f"filter_table: width must be a finite number >= 0, got {width!r}")
    if width == 0:
        return table
    for axis in (0, 1):
        size = table.shape[axis]
        radius = math.ceil(12 * width)
        d = np.arange(-radius, radius + 1)
        g = np.exp(-0.5 * (d / width) ** 2)
        kernel = np.zeros(size)
        np.add.at(kernel, d % size, g / g.sum())
        # a symmetric kernel has a real spectrum; casting keeps float32 tables in float32
        spectrum = jnp.asarray(np.real(np.fft.rfft(kernel)), dtype=table.dtype)
        shape = [1, 1]
        shape[axis] = -1
        table = jnp.fft.irfft(
            jnp.fft.rfft(table, axis=axis) * spectrum.reshape(shape), n=size, axis=axis
        )
    return table


# ---------------------------------------------------------------------------- frames (numpy)
def uv_tangents(
    vertices: Float[np.ndarray, "n 3"], uv: Float[np.ndarray, "n 2"]
) -> tuple[Float[np.ndarray, " 3"], Float[np.ndarray, " 3"]]:
    """Pu = ∂P/∂u and Pv = ∂P/∂v of a planar polygon's affine uv map (numpy, float64).

    Fits P ≈ P0 + u Pu + v Pv to all vertices by least squares (exact when the map is affine,
    as the scene format requires). Raises ValueError for fewer than 3 vertices, mismatched
    shapes, or uv coordinates that are collinear (no affine map exists).
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    uv = np.asarray(uv, dtype=np.float64)
    if vertices.ndim != 2 or vertices.shape[1] != 3 or vertices.shape[0] < 3:
        raise ValueError(f"uv_tangents: vertices must have shape (n>=3, 3), got {vertices.shape}")
    if uv.shape != (vertices.shape[0], 2):
        raise ValueError(
            f"uv_tangents: uv must have shape ({vertices.shape[0]}, 2), got {uv.shape}"
        )
    if not (np.all(np.isfinite(vertices)) and np.all(np.isfinite(uv))):
        raise ValueError("uv_tangents: vertices and uv must be finite")
    # centring both sides keeps the fit well conditioned far from the origin
    duv = uv - uv.mean(axis=0)
    dp = vertices - vertices.mean(axis=0)
    sv = np.linalg.svd(duv, compute_uv=False)
    if sv[1] <= 1e-12 * max(sv[0], 1e-300):
        raise ValueError(f"uv_tangents: uv coordinates are collinear, got {uv.tolist()}")
    sol, *_ = np.linalg.lstsq(duv, dp, rcond=None)
    return sol[0], sol[1]


def uv_frame(
    vertices: Float[np.ndarray, "n 3"], uv: Float[np.ndarray, "n 2"]
) -> tuple[Float[np.ndarray, " 3"], Float[np.ndarray, " 3"], Float[np.ndarray, " 3"]]:
    """(N, Pu, Pv) for a planar polygon: N = ±Pu × Pv, flipped to the front (Newell) side.

    A flip means the uv map is mirrored; :func:`perturbed_normal` then reverses D so that F
    still displaces toward the front.
    """
    pu, pv = uv_tangents(vertices, uv)
    big_n = np.cross(pu, pv)
    if big_n @ newell_normal(vertices) < 0:
        big_n = -big_n
    return big_n, pu, pv
