"""JAX shading of ``docs/image-model.md``: ambient, Lambert, Phong, smooth, bumped normals.

Shading is evaluated at x_fp, the point where the ray through the centre of pixel p meets the
plane of the fragment's polygon. Per-polygon constants (plane, albedo, smooth-normal and uv
frames) live in a :class:`SurfaceTable` built once from the scene (numpy); the functions here
gather rows of it by polygon index, so one call shades any mix of polygons and pixels.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from ..scene.model import Scene, polygon_planes
from .camera import pixel_rays
from .numerics import lift, safe_divide, safe_norm, safe_normalize
from .params import RenderParams

if TYPE_CHECKING:  # annotations only: strings, never evaluated (__future__)
    from jaxtyping import Array, Bool, Float, Int


class Surface(eqx.Module):
    """The :class:`SurfaceTable` as JAX arrays (floats in the renderer's dtype): the per-polygon
    shading constants the traced image reads, indexed by global polygon index (N rows, padded;
    K: the largest smooth ring). Field meanings as in :class:`SurfaceTable`."""

    normal: Float[Array, "N 3"]
    offset: Float[Array, " N"]
    albedo: Float[Array, "N 3"]
    specular: Float[Array, " N"]
    shininess: Float[Array, " N"]
    two_sided: Bool[Array, " N"]
    smooth: Bool[Array, " N"]
    p0: Float[Array, "N 3"]
    bary: Float[Array, "N 2 3"]
    vnormals: Float[Array, "N K 3"]
    mvc: Bool[Array, " N"]
    frame: Float[Array, "N 2 3"]
    ring2: Float[Array, "N K 2"]
    has_uv: Bool[Array, " N"]
    uv_grad: Float[Array, "N 2 3"]
    uv0: Float[Array, "N 2"]
    pu: Float[Array, "N 3"]
    pv: Float[Array, "N 3"]
    bump: Int[Array, " N"]
    obj: Int[Array, " N"]


@dataclass(frozen=True, eq=False)
class SurfaceTable:
    """Per-polygon shading constants (numpy, float64), indexed by global polygon index.

    Smooth normals: for a triangle with vertex normals (n0, n1, n2), the barycentric
    coordinates of a point x are λ1 = (x − p0)·g1, λ2 = (x − p0)·g2 (g1, g2 in-plane dual
    vectors) and the interpolated normal is (1 − λ1 − λ2) n0 + λ1 n1 + λ2 n2. A polygon with
    more vertices (``mvc``) uses mean value coordinates (:func:`mean_value_weights`) of its
    outer ring, stored in the in-plane frame ``frame`` relative to p0 (``ring2``). The vertex
    axis K is the largest smooth ring of the scene (3 when every smooth polygon is a triangle);
    shorter rings repeat their last vertex (and normal), which changes no interpolated value.
    uv: u = (x − p0)·gu + u0, v = (x − p0)·gv + v0 (the affine map of the polygon).
    """

    normal: Float[np.ndarray, "N 3"]  # unit front normal
    offset: Float[np.ndarray, " N"]  # n·x = offset
    albedo: Float[np.ndarray, "N 3"]
    specular: Float[np.ndarray, " N"]
    shininess: Float[np.ndarray, " N"]
    two_sided: np.ndarray  # bool (N,)
    smooth: np.ndarray  # bool (N,)
    p0: Float[np.ndarray, "N 3"]
    bary: Float[np.ndarray, "N 2 3"]  # g1, g2
    vnormals: Float[np.ndarray, "N K 3"]  # unit vertex normals (padded) or zeros
    mvc: np.ndarray  # bool (N,): smooth with more than 3 vertices
    frame: Float[np.ndarray, "N 2 3"]  # orthonormal in-plane axes (mvc rows)
    ring2: Float[np.ndarray, "N K 2"]  # outer ring in frame coordinates relative to p0
    has_uv: np.ndarray  # bool (N,)
    uv_grad: Float[np.ndarray, "N 2 3"]  # gu, gv
    uv0: Float[np.ndarray, "N 2"]
    pu: Float[np.ndarray, "N 3"]  # ∂P/∂u
    pv: Float[np.ndarray, "N 3"]  # ∂P/∂v
    bump: Int[np.ndarray, " N"]  # index into RenderParams.bump_tables, -1 for none
    obj: Int[np.ndarray, " N"]  # the polygon's object (scene order): what moves it

    def padded(self, n: int) -> SurfaceTable:
        """The table with rows appended (copies of row 0, never indexed by a fragment) up to
        ``n`` rows, so renderers of scenes with different polygon counts share a shape."""
        rows = len(self.normal)
        if n <= rows:
            return self
        return SurfaceTable(**{
            k: np.concatenate([v, np.repeat(v[:1], n - rows, axis=0)])
            for k, v in self.__dict__.items()
        })

    def to_jax(self, dtype=None) -> Surface:
        """The table as a :class:`Surface`: JAX arrays with floats in ``dtype``, or, with
        ``dtype=None``, the numpy arrays themselves (the renderer casts and moves them)."""
        if dtype is None:
            return Surface(**self.__dict__)
        out = {}
        for name, val in self.__dict__.items():
            val = np.asarray(val)
            out[name] = jnp.asarray(val, dtype=dtype) if val.dtype.kind == "f" else jnp.asarray(val)
        return Surface(**out)

    @staticmethod
    def from_scene(scene: Scene) -> SurfaceTable:
        from .params import bump_material_names

        bump_names = bump_material_names(scene)
        rows = scene.flat_polygons()
        n = len(rows)
        k = max([3] + [len(poly.vertices) for _, _, poly, _ in rows if poly.normals is not None])
        square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
        t = {
            "normal": np.zeros((n, 3)),
            "offset": np.zeros(n),
            "albedo": np.zeros((n, 3)),
            "specular": np.zeros(n),
            "shininess": np.ones(n),
            "two_sided": np.zeros(n, bool),
            "smooth": np.zeros(n, bool),
            "p0": np.zeros((n, 3)),
            "bary": np.zeros((n, 2, 3)),
            "vnormals": np.zeros((n, k, 3)),
            "mvc": np.zeros(n, bool),
            "frame": np.tile(np.eye(3)[:2], (n, 1, 1)),
            # rows that are not mvc get a unit square: their weights are computed, never used
            "ring2": np.tile(square[np.minimum(np.arange(k), 3)], (n, 1, 1)),
            "has_uv": np.zeros(n, bool),
            "uv_grad": np.zeros((n, 2, 3)),
            "uv0": np.zeros((n, 2)),
            "pu": np.zeros((n, 3)),
            "pv": np.zeros((n, 3)),
            "bump": -np.ones(n, np.int32),
            "obj": np.array([oi for oi, _, _, _ in rows], dtype=np.int32).reshape(n),
        }
        if n:
            t["normal"], t["offset"] = polygon_planes([poly for _, _, poly, _ in rows])
        for g, (oi, _pi, poly, mat) in enumerate(rows):
            nrm = t["normal"][g]
            t["albedo"][g] = mat.albedo
            t["specular"][g], t["shininess"][g] = mat.specular, mat.shininess
            t["two_sided"][g] = poly.two_sided
            p0 = poly.vertices[0]
            t["p0"][g] = p0
            if poly.normals is not None:
                t["smooth"][g] = True
                t["bary"][g] = _dual_vectors(poly.vertices[1] - p0, poly.vertices[2] - p0, nrm)
                vn = np.asarray(poly.normals, dtype=np.float64)
                vn = vn / np.linalg.norm(vn, axis=1, keepdims=True)
                m = len(poly.vertices)
                pad = np.minimum(np.arange(k), m - 1)  # repeat the last vertex up to K
                t["vnormals"][g] = vn[pad]
                if m > 3:
                    t["mvc"][g] = True
                    e1 = poly.vertices[1] - p0
                    e1 = e1 - (e1 @ nrm) * nrm
                    e1 /= np.linalg.norm(e1)
                    t["frame"][g] = np.stack([e1, np.cross(nrm, e1)])
                    t["ring2"][g] = ((poly.vertices - p0) @ t["frame"][g].T)[pad]
            if poly.uv is not None:
                t["has_uv"][g] = True
                gu, gv, uv0, pu, pv = _affine_uv(poly.vertices, poly.uv, nrm)
                t["uv_grad"][g] = np.stack([gu, gv])
                t["uv0"][g] = uv0
                t["pu"][g], t["pv"][g] = pu, pv
            if mat.bump is not None:
                t["bump"][g] = bump_names.index(scene.objects[oi].material)
        return SurfaceTable(**t)


def _dual_vectors(e1, e2, n):
    """In-plane vectors g1, g2 with g_i · e_j = δ_ij (barycentric gradients)."""
    m = np.stack([e1, e2, n])  # rows
    inv = np.linalg.inv(m)  # columns are the duals
    return np.stack([inv[:, 0], inv[:, 1]])


def _affine_uv(vertices, uv, n):
    """The polygon's affine uv map as gradients (gu, gv), uv at vertex 0, and Pu, Pv."""
    p0 = vertices[0]
    d = vertices - p0
    uv = np.asarray(uv, dtype=np.float64)
    duv = uv - uv[0]
    # least squares: duv ≈ d @ G^T with G constrained to the plane (add n·g = 0 rows)
    a = np.concatenate([d, n[None, :]])
    b = np.concatenate([duv, np.zeros((1, 2))])
    g, *_ = np.linalg.lstsq(a, b, rcond=None)  # (3, 2)
    gu, gv = g[:, 0], g[:, 1]
    # P(u, v): Pu, Pv are the in-plane vectors dual to (gu, gv)
    inv = np.linalg.inv(np.stack([gu, gv, n]))
    return gu, gv, uv[0], inv[:, 0], inv[:, 1]


def pixel_points(
    params: RenderParams,
    surf: Surface,
    poly: Int[Array, "..."],
    cols: Float[Array, "..."],
    rows: Float[Array, "..."],
    width: int,
    height: int,
) -> tuple[Float[Array, "... 3"], Float[Array, "... 3"]]:
    """x_fp = pixel-centre ray ∩ polygon plane, and the unit vector from x toward the eye."""
    cam = params.camera
    ray = pixel_rays(cam, cols, rows, width, height)
    n = surf.normal[poly]
    eye = lift(cam.eye, ray.ndim)
    t = safe_divide(surf.offset[poly] - jnp.sum(n * eye, -1), jnp.sum(n * ray, -1))
    x = eye + t[..., None] * ray
    # v = (eye − x)/|eye − x| = −sign(t)·ray: on a plane seen almost edge-on, a partly covered
    # pixel's centre ray can meet the plane behind the eye (t < 0), where v is +ray
    return x, safe_normalize(jnp.where((t < 0)[..., None], ray, -ray))


def shading_normal(
    params: RenderParams,
    surf: Surface,
    poly: Int[Array, "..."],
    x: Float[Array, "... 3"],
    bump_fn=None,
) -> Float[Array, "... 3"]:
    """The unit normal n' used for shading: flat, smooth-interpolated, or bump-perturbed.

    Oriented toward the eye for two-sided polygons (image-model.md); one-sided polygons keep
    their front normal (seen from the back they get no light terms at all, by topology).
    """
    n = surf.normal[poly]
    d = x - surf.p0[poly]
    lam = jnp.einsum("...ij,...j->...i", surf.bary[poly], d)
    w = jnp.concatenate([1.0 - lam.sum(-1, keepdims=True), lam], axis=-1)
    k = surf.vnormals.shape[-2]
    if k > 3:  # static: some smooth polygon has more than 3 vertices
        w = jnp.concatenate([w, jnp.zeros(w.shape[:-1] + (k - 3,), w.dtype)], axis=-1)
        x2 = jnp.einsum("...ij,...j->...i", surf.frame[poly], d)
        w_mvc = mean_value_weights(surf.ring2[poly], x2)
        w = jnp.where(surf.mvc[poly][..., None], w_mvc, w)
    n_smooth = safe_normalize(jnp.einsum("...i,...ij->...j", w, surf.vnormals[poly]))
    n = jnp.where(surf.smooth[poly][..., None], n_smooth, n)
    if bump_fn is not None:
        n = bump_fn(params, surf, poly, x, n)
    eye = lift(params.camera.eye, x.ndim)
    eye_side = jnp.sum(surf.normal[poly] * eye, -1) - surf.offset[poly]
    flip = surf.two_sided[poly] & (eye_side < 0)
    return jnp.where(flip[..., None], -n, n)


def mean_value_weights(
    ring: Float[Array, "... K 2"], x: Float[Array, "... 2"]
) -> Float[Array, "... K"]:
    """Mean value coordinates (Hormann & Floater 2006, signed angles) of 2D points ``x``.

    w_i = (tan(α_{i−1}/2) + tan(α_i/2)) / r_i, r_i = |v_i − x|, α_i the signed angle at x from
    v_i to v_{i+1}, normalised to sum 1; tan(α/2) = 2A/(r r' + D) (A: half the cross product,
    D: the dot product). On an edge (collinear, opposite directions: α = π) the coordinates are
    the linear ones along the first such edge, at a vertex that vertex's. A repeated vertex
    (zero-length edge, the padding) shares its weight with its copy. Guards keep every value
    and gradient finite (double ``where``); the on-edge test is relative, 1e-12 in float64
    (as in the reference) and 1e-5 in float32.
    """
    s = ring - x[..., None, :]
    r = safe_norm(s)
    s1 = jnp.roll(s, -1, axis=-2)
    r1 = jnp.roll(r, -1, axis=-1)
    cross = s[..., 0] * s1[..., 1] - s[..., 1] * s1[..., 0]
    dot = jnp.sum(s * s1, -1)
    rel = 1e-12 if s.dtype == jnp.float64 else 1e-5
    on_edge = (jnp.abs(cross) <= rel * (r * r1)) & (dot <= 0)
    tan_half = jnp.where(on_edge, 0.0, safe_divide(cross, jnp.where(on_edge, 1.0, r * r1 + dot)))
    w = safe_divide(jnp.roll(tan_half, 1, axis=-1) + tan_half, r)
    lam = safe_divide(w, jnp.sum(w, -1, keepdims=True))
    # on an edge: linear along the first edge that x lies on
    k = ring.shape[-2]
    first = jnp.argmax(on_edge, axis=-1)
    idx = lift(jnp.arange(k), first.ndim + 1)
    oh_i = idx == first[..., None]
    oh_j = idx == ((first + 1) % k)[..., None]
    ri = jnp.sum(jnp.where(oh_i, r, 0.0), -1)
    rj = jnp.sum(jnp.where(oh_j, r, 0.0), -1)
    a = safe_divide(rj, ri + rj, 1.0)  # the weight of v_i (1 when x is at v_i)
    b = safe_divide(ri, ri + rj, 0.0)
    lam_edge = jnp.where(oh_i, a[..., None], 0.0) + jnp.where(oh_j, b[..., None], 0.0)
    return jnp.where(jnp.any(on_edge, -1)[..., None], lam_edge, lam)


def light_terms(
    light: tuple[Float[Array, "3"], Array, Float[Array, ""]], x: Float[Array, "... 3"]
) -> tuple[Float[Array, "... 3"], Float[Array, "..."]]:
    """Unit direction ω toward a light and its irradiance E at points x.

    ``light = (source, is_point, strength)``: a point light's position and intensity I
    (E = I / d²), or a directional light's travel direction and irradiance (E constant). Both
    branches are computed and one is selected, so one traced body serves every light.
    """
    src, is_point, strength = light
    d = lift(src, x.ndim) - x
    dist2 = jnp.sum(d * d, -1)
    w_point, e_point = safe_normalize(d), safe_divide(strength, dist2)
    w_dir = jnp.broadcast_to(lift(safe_normalize(-src), x.ndim), x.shape)
    w = jnp.where(is_point, w_point, w_dir)
    e = jnp.where(is_point, e_point, strength)
    return w, e


def shade_light(
    params: RenderParams,
    surf: Surface,
    light: tuple[Float[Array, "3"], Array, Float[Array, ""]],
    poly: Int[Array, "..."],
    x: Float[Array, "... 3"],
    view: Float[Array, "... 3"],
    normal: Float[Array, "... 3"],
) -> Float[Array, "... 3"]:
    """ρ·E·max(0, n'·ω) + ks·E·max(0, r·v)^shininess for one light (RGB; see light_terms).

    Zero where the light is on the other side of the polygon's true plane from the eye
    (image-model.md: a two-sided polygon lit from behind shows no light term there; the
    Lambert factor is already 0 by n', but the specular lobe is not gated by n'·ω).
    """
    w, e = light_terms(light, x)
    n_geo = surf.normal[poly]
    # the eye's side from the eye itself (x_fp may lie behind the eye on a plane seen almost
    # edge-on, where v would flip); x lies on the plane, so n·ω gives the light's side
    eye_side = jnp.sum(n_geo * lift(params.camera.eye, x.ndim), -1) - surf.offset[poly]
    seen_side = eye_side * jnp.sum(n_geo * w, -1) > 0
    e = jnp.where(seen_side, e, 0.0)
    ndotl = jnp.sum(normal * w, -1)
    diffuse = surf.albedo[poly] * (e * jnp.maximum(ndotl, 0.0))[..., None]
    refl = 2.0 * ndotl[..., None] * normal - w
    rv = jnp.sum(refl * view, -1)
    pos = rv > 0
    shin = surf.shininess[poly]
    # double where: rv**shin has an infinite slope at rv = 0 when shininess < 1
    spec_lobe = jnp.where(pos, jnp.power(jnp.where(pos, rv, 1.0), shin), 0.0)
    spec = surf.specular[poly] * e * spec_lobe
    return diffuse + spec[..., None]


__all__ = [
    "SurfaceTable",
    "light_terms",
    "mean_value_weights",
    "pixel_points",
    "safe_norm",
    "shade_light",
    "shading_normal",
    "Surface",
]
