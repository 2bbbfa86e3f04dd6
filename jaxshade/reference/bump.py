"""Reference Blinn bump mapping in plain numpy: slow, explicit, written to be read.

It computes the same quantities as :mod:`jaxshade.rendering.bump` but shares no code with it (no
imports either way), so that agreement between the two means something. The structure follows
Blinn's own Fortran (section 3): a function FVAL(u, v) that interpolates the table with explicit
``floor`` / ``%`` index arithmetic, and derivatives taken as FVAL differences one table cell apart;
the bicubic option is the Catmull–Rom spline in Hermite form, one axis at a time.

Conventions (``docs/scene-format.md``): ``table[r, c]`` is F at (u, v) = (c/w, r/h), one
period; F is evaluated at (ru·u, rv·v) modulo 1. D = σ (Fu (N × Pv) − Fv (N × Pu)) / |N| with
σ = sign(N · (Pu × Pv)) (+1 when N = Pu × Pv: then F displaces toward N even when the caller
flipped N to the front of a mirrored uv map).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # annotations only: strings, never evaluated (__future__)
    from jaxtyping import Float


def _check_table(table) -> np.ndarray:
    table = np.asarray(table, dtype=np.float64)
    if table.ndim != 2 or table.shape[0] < 2 or table.shape[1] < 2:
        raise ValueError(f"reference bump: table must be 2-D and at least 2x2, got {table.shape}")
    return table


# ---------------------------------------------------------------------------- FVAL, bilinear
def _cell(table: Float[np.ndarray, "h w"], s, t):
    """(iu, iv, du, dv): the table cell holding table coordinates (s, t) — x = s·w and
    y = t·h in cells, iu = ⌊x⌋, iv = ⌊y⌋ (not wrapped) — and the position in it."""
    h, w = table.shape
    x = np.asarray(s, dtype=np.float64) * w
    y = np.asarray(t, dtype=np.float64) * h
    iu = np.floor(x).astype(np.int64)
    iv = np.floor(y).astype(np.int64)
    return iu, iv, x - iu, y - iv


def fval_bilinear(table: Float[np.ndarray, "h w"], s, t) -> np.ndarray:
    """Bilinear F at table coordinates (s, t) (one period = [0, 1)), wrapping with ``%``."""
    h, w = table.shape
    iu, iv, du, dv = _cell(table, s, t)
    f00 = table[iv % h, iu % w]
    f10 = table[iv % h, (iu + 1) % w]
    f01 = table[(iv + 1) % h, iu % w]
    f11 = table[(iv + 1) % h, (iu + 1) % w]
    fu0 = f00 + du * (f10 - f00)
    fu1 = f01 + du * (f11 - f01)
    return fu0 + dv * (fu1 - fu0)


# ---------------------------------------------------------------------------- Catmull-Rom
def _hermite(p0, p1, p2, p3, t):
    """Catmull–Rom segment between p1 and p2: cubic Hermite with tangents (p2−p0)/2, (p3−p1)/2."""
    m1 = (p2 - p0) / 2
    m2 = (p3 - p1) / 2
    h00 = 2 * t**3 - 3 * t**2 + 1
    h10 = t**3 - 2 * t**2 + t
    h01 = -2 * t**3 + 3 * t**2
    h11 = t**3 - t**2
    return h00 * p1 + h10 * m1 + h01 * p2 + h11 * m2


def _hermite_slope(p0, p1, p2, p3, t):
    """d/dt of :func:`_hermite` (per table cell)."""
    m1 = (p2 - p0) / 2
    m2 = (p3 - p1) / 2
    return (
        (6 * t**2 - 6 * t) * p1
        + (3 * t**2 - 4 * t + 1) * m1
        + (-6 * t**2 + 6 * t) * p2
        + (3 * t**2 - 2 * t) * m2
    )


def _catmull_rom(table, s, t):
    """(F, dF/dx, dF/dy) of the Catmull–Rom surface, x = s·w and y = t·h in table cells."""
    h, w = table.shape
    iu, iv, du, dv = _cell(table, s, t)
    along_u = []  # per row iv-1 .. iv+2: (value, slope) of the spline along u
    for k in (-1, 0, 1, 2):
        row = (iv + k) % h
        p = [table[row, (iu + j) % w] for j in (-1, 0, 1, 2)]
        along_u.append((_hermite(*p, du), _hermite_slope(*p, du)))
    values = [a[0] for a in along_u]
    slopes = [a[1] for a in along_u]
    f = _hermite(*values, dv)
    fx = _hermite(*slopes, dv)
    fy = _hermite_slope(*values, dv)
    return f, fx, fy


# ---------------------------------------------------------------------------- lookup
def lookup(table, uv, repeat=(1.0, 1.0), interpolant="bilinear"):
    """(F, Fu, Fv) at surface parameters uv (..., 2); see :mod:`jaxshade.rendering.bump` for the
    contract."""
    table = _check_table(table)
    h, w = table.shape
    ru, rv = repeat
    uv = np.asarray(uv, dtype=np.float64)
    s = ru * uv[..., 0]  # table coordinates, not yet wrapped (FVAL wraps the indices)
    t = rv * uv[..., 1]
    if interpolant == "bilinear":
        e_u, e_v = 1.0 / w, 1.0 / h  # Blinn's E: one table cell
        f = fval_bilinear(table, s, t)
        dfds = (fval_bilinear(table, s + e_u, t) - fval_bilinear(table, s - e_u, t)) / (2 * e_u)
        dfdt = (fval_bilinear(table, s, t + e_v) - fval_bilinear(table, s, t - e_v)) / (2 * e_v)
    elif interpolant == "bicubic":
        f, fx, fy = _catmull_rom(table, s, t)
        dfds, dfdt = fx * w, fy * h  # per table cell -> per table unit
    else:
        raise ValueError(f"reference lookup: unknown interpolant {interpolant!r}")
    return f, ru * dfds, rv * dfdt  # chain rule: s = ru·u, t = rv·v


# ---------------------------------------------------------------------------- normals
def cross(a, b):
    """Cross product written out by components, (..., 3) x (..., 3)."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    ax, ay, az = a[..., 0], a[..., 1], a[..., 2]
    bx, by, bz = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx], axis=-1)


def _length(a):
    return np.sqrt(np.sum(a * a, axis=-1))


def perturbed_normal(n, pu, pv, fu, fv, mode="blinn"):
    """Unit N' = (N + D) / |N + D| (Blinn) or with D' = a D |N| / |D| (scale invariant)."""
    n, pu, pv, fu, fv = np.broadcast_arrays(
        *(np.asarray(a, dtype=np.float64) for a in (n, pu, pv)),
        *(np.asarray(a, dtype=np.float64)[..., None] for a in (fu, fv)),
    )
    fu, fv = fu[..., 0], fv[..., 0]
    length_n = _length(n)
    sigma = np.where(np.sum(n * cross(pu, pv), axis=-1) < 0, -1.0, 1.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        d = (fu[..., None] * cross(n, pv) - fv[..., None] * cross(n, pu)) / length_n[..., None]
        d = np.where(length_n[..., None] > 0, sigma[..., None] * d, 0.0)
        if mode == "scale_invariant":
            a = np.sqrt(fu**2 + fv**2)
            length_d = _length(d)
            d = np.where(length_d[..., None] > 0, d * (a * length_n / length_d)[..., None], 0.0)
        elif mode != "blinn":
            raise ValueError(f"reference perturbed_normal: unknown mode {mode!r}")
        out = n + d
        length_out = _length(out)
        return np.where(length_out[..., None] > 0, out / length_out[..., None], 0.0)


def bump_normal(
    table, uv, n, pu, pv, repeat=(1.0, 1.0), scale=1.0, mode="blinn", interpolant="bilinear"
):
    """Lookup, then N rescaled to |Pu × Pv| along the given direction, then the perturbation."""
    _, fu, fv = lookup(table, uv, repeat, interpolant)
    n = np.asarray(n, dtype=np.float64)
    direction = n / _length(n)[..., None]
    big_n = direction * _length(cross(pu, pv))[..., None]
    return perturbed_normal(big_n, pu, pv, scale * fu, scale * fv, mode)


# ---------------------------------------------------------------------------- filter, frames
def _gaussian_weights(width: float) -> np.ndarray:
    """Sampled Gaussian exp(−x² / (2 width²)) at x = −r..r, r = int(12 width + 0.5), sum 1."""
    radius = int(12.0 * width + 0.5)  # truncated at 12 σ: below 1e-31 of the peak there
    x = np.arange(-radius, radius + 1)
    phi = np.exp(-0.5 / (width * width) * x**2)
    return phi / phi.sum()


def _blur_periodic(table: np.ndarray, weights: np.ndarray, axis: int) -> np.ndarray:
    """out[i] = Σ_j w_j · table[(i + j) % n] along ``axis``, written as a direct sum.

    The symmetric kernel is summed in pairs from the outside in, w_0 x_i + Σ_{j=r..1}
    w_j (x_{i−j} + x_{i+j}): the order scipy.ndimage.correlate1d uses, so the result matches
    ``scipy.ndimage.gaussian_filter(..., mode="grid-wrap", truncate=12)`` to the last bit.
    """
    n = table.shape[axis]
    radius = len(weights) // 2
    idx = np.arange(n)
    out = table * weights[radius]
    for j in range(radius, 0, -1):
        pair = np.take(table, (idx - j) % n, axis=axis) + np.take(table, (idx + j) % n, axis=axis)
        out = out + pair * weights[radius + j]
    return out


def filter_table(table, width):
    """Periodic Gaussian blur with σ = width table cells: a direct circular sum per axis."""
    table = _check_table(table)
    if width == 0:
        return table.copy()
    weights = _gaussian_weights(float(width))
    return _blur_periodic(_blur_periodic(table, weights, 0), weights, 1)


def uv_tangents(vertices, uv):
    """Pu, Pv solved exactly from the best-conditioned triangle of vertices (2x2 systems)."""
    vertices = np.asarray(vertices, dtype=np.float64)
    uv = np.asarray(uv, dtype=np.float64)
    n = len(vertices)
    best = None
    for i in range(n):
        for j in range(n):
            for k in range(n):
                du1, dv1 = uv[j] - uv[i]
                du2, dv2 = uv[k] - uv[i]
                det = du1 * dv2 - du2 * dv1
                if best is None or abs(det) > abs(best[0]):
                    best = (det, i, j, k)
    det, i, j, k = best
    if det == 0:
        raise ValueError("reference uv_tangents: uv coordinates are collinear")
    du1, dv1 = uv[j] - uv[i]
    du2, dv2 = uv[k] - uv[i]
    e1 = vertices[j] - vertices[i]
    e2 = vertices[k] - vertices[i]
    # e1 = du1 Pu + dv1 Pv, e2 = du2 Pu + dv2 Pv  (Cramer's rule)
    pu = (e1 * dv2 - e2 * dv1) / det
    pv = (e2 * du1 - e1 * du2) / det
    return pu, pv
