"""Shading of ``docs/image-model.md`` in plain numpy (reference path).

For a fragment of polygon R, at the point x where a pixel-centre ray meets R's plane:

* ambient:  ρ·a (every visible fragment),
* light k:  ρ·E_k(x)·max(0, n'·ω_k(x)) + ks·E_k(x)·max(0, r·v)^shininess (lit fragments only),

with ρ the RGB albedo, n the unit normal of the side of R that faces the eye, n' the shading
normal (n, or the smooth normal interpolated from ``Polygon.normals``, or the bump-perturbed
normal), r the mirror of ω about n' and v the unit vector from x toward the eye. The specular
term is white (the same in every channel) and not scaled by ρ.

Sidedness (image-model.md): a one-sided polygon seen from its back shows ambient only; for a
two-sided polygon, n is the normal of the side facing the eye. Either way a light on the other
side of the plane from the eye contributes nothing, whatever n' says (a smooth or bumped normal
can lean toward a light that the true face cannot see): that is checked on the true plane.

Smooth normals: barycentric interpolation on triangles; on polygons with more vertices, mean value
coordinates (Floater 2003; Hormann & Floater 2006, signed angles, so they are defined, smooth and
reproduce linear fields everywhere in the plane except on the boundary, where they reduce to
linear interpolation along the edge). Only the outer ring carries normals.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..scene.model import DirectionalLight, Light, Material, PointLight, Polygon, polygon_plane

if TYPE_CHECKING:  # annotations only: strings, never evaluated (__future__)
    from jaxtyping import Float


@dataclass(frozen=True, eq=False)
class Facing:
    """How polygon R is seen from the eye.

    ``normal``, ``offset``: the plane {x : normal·x = offset} with ``normal`` the unit normal of
    the side facing the eye (the front normal, reversed for a two-sided polygon seen from its
    back). ``shaded``: False for a one-sided polygon seen from its back (ambient only).
    ``sign``: +1 if the eye sees the front, −1 if it sees the back (orients ``Polygon.normals``).
    """

    normal: Float[np.ndarray, " 3"]
    offset: float
    shaded: bool
    sign: float


def facing(poly: Polygon, eye: Float[np.ndarray, " 3"]) -> Facing:
    """The side of ``poly`` that the eye at ``eye`` sees (an eye on the plane counts as front)."""
    n, o = polygon_plane(poly)
    front = float(n @ np.asarray(eye, dtype=np.float64)) - o >= 0.0
    if front:
        return Facing(n, o, True, 1.0)
    if poly.two_sided:
        return Facing(-n, -o, True, -1.0)
    return Facing(n, o, False, -1.0)


def ambient_term(albedo: Float[np.ndarray, " 3"], ambient: float) -> Float[np.ndarray, " 3"]:
    """ρ·a: the value of a visible fragment that no light reaches (the paper's darker range)."""
    return np.asarray(albedo, dtype=np.float64) * float(ambient)


def light_at(
    light: Light, x: Float[np.ndarray, "k 3"]
) -> tuple[Float[np.ndarray, "k 3"], Float[np.ndarray, " k"]]:
    """Unit direction ω toward the light and irradiance E at each point of ``x``.

    Point light at L, intensity I: ω = (L − x)/|L − x|, E = I/|L − x|². Directional light
    travelling along d with irradiance E: ω = −d/|d|, E constant.
    """
    if isinstance(light, PointLight):
        to_light = np.asarray(light.position, dtype=np.float64) - x
        d2 = np.einsum("ki,ki->k", to_light, to_light)
        return to_light / np.sqrt(d2)[:, None], float(light.intensity) / d2
    if isinstance(light, DirectionalLight):
        d = np.asarray(light.direction, dtype=np.float64)
        omega = np.broadcast_to(-d / np.linalg.norm(d), x.shape)
        return omega, np.full(x.shape[0], float(light.irradiance))
    raise TypeError(f"light_at: expected a PointLight or DirectionalLight, got {type(light)!r}")


def light_on_seen_side(light: Light, face: Facing) -> bool:
    """Whether ``light`` is strictly on the side of the plane that the eye sees."""
    if isinstance(light, PointLight):
        return float(face.normal @ np.asarray(light.position, dtype=np.float64)) > face.offset
    if isinstance(light, DirectionalLight):
        return float(face.normal @ np.asarray(light.direction, dtype=np.float64)) < 0.0
    raise TypeError(f"light_on_seen_side: expected a light, got {type(light)!r}")


def direct_term(
    x: Float[np.ndarray, "k 3"],
    n_shade: Float[np.ndarray, "k 3"],
    face: Facing,
    material: Material,
    light: Light,
    eye: Float[np.ndarray, " 3"],
) -> Float[np.ndarray, "k 3"]:
    """Light ``light``'s contribution (diffuse + specular, RGB) at points ``x`` of a lit fragment.

    ``n_shade`` are unit shading normals already oriented to the seen side. Returns zeros when
    the eye sees a one-sided polygon's back or the light is on the other side of the plane.
    """
    out = np.zeros((x.shape[0], 3))
    if not face.shaded or not light_on_seen_side(light, face):
        return out
    omega, e = light_at(light, x)
    cos = np.einsum("ki,ki->k", n_shade, omega)
    albedo = np.asarray(material.albedo, dtype=np.float64)
    out += albedo[None, :] * (e * np.maximum(cos, 0.0))[:, None]  # Lambert, scaled by ρ
    if material.specular > 0.0:
        r = 2.0 * cos[:, None] * n_shade - omega  # mirror of ω about n'
        v = np.asarray(eye, dtype=np.float64) - x
        v = v / np.linalg.norm(v, axis=1, keepdims=True)
        rv = np.maximum(np.einsum("ki,ki->k", r, v), 0.0)
        # Phong: white, not scaled by ρ; not gated by n'·ω (image-model.md gives none)
        out += (float(material.specular) * e * rv ** float(material.shininess))[:, None]
    return out


def shading_normals(
    poly: Polygon, material: Material, face: Facing, x: Float[np.ndarray, "k 3"]
) -> Float[np.ndarray, "k 3"]:
    """Unit shading normals n' at points ``x`` on ``poly``'s plane, oriented to the seen side.

    n' is the plane normal, or the normal interpolated from ``poly.normals``; then the bump
    perturbation (:func:`bump_perturbed_normals`) where the material has a bump table.
    """
    if poly.normals is None:
        n = np.broadcast_to(face.normal, x.shape).copy()
    else:
        # vertex normals are directions (scene-format.md asks for unit ones; a scene built in
        # code may not give them): each is normalised before interpolation
        vn = np.asarray(poly.normals, dtype=np.float64)
        vn = vn / np.linalg.norm(vn, axis=1, keepdims=True)
        n = face.sign * interpolate_vertex_values(poly, vn, x)
        n = n / np.linalg.norm(n, axis=1, keepdims=True)
    if material.bump is not None:
        n = bump_perturbed_normals(poly, material, face, x, n)
    return n


def bump_perturbed_normals(
    poly: Polygon,
    material: Material,
    face: Facing,
    x: Float[np.ndarray, "k 3"],
    n: Float[np.ndarray, "k 3"],
) -> Float[np.ndarray, "k 3"]:
    """Unit bump-perturbed normals N' (Blinn; scene-format.md) at points ``x`` of ``poly``.

    ``n`` (k, 3) are the unit normals before perturbation, oriented to the seen side ``face``.
    The (u, v) of each point comes from the polygon's affine uv map, Pu and Pv from
    :func:`jaxshade.reference.bump.uv_tangents`; the table is smoothed first when the material's
    ``filter`` is > 0. The lookup and perturbation are :mod:`jaxshade.reference.bump`'s.
    """
    from . import bump as ref_bump

    b = material.bump
    if poly.uv is None:
        raise ValueError(
            f"reference shading: a polygon with a bump-mapped material needs 'uv' "
            f"(polygon with first vertex {poly.vertices[0].tolist()} has none)"
        )
    pu, pv = ref_bump.uv_tangents(poly.vertices, poly.uv)
    uv = surface_uv(poly, pu, pv, x)
    table = ref_bump.filter_table(b.table, b.filter) if b.filter > 0 else b.table
    return ref_bump.bump_normal(
        table, uv, n, pu, pv, repeat=tuple(b.repeat), scale=b.scale, mode=b.mode
    )


def surface_uv(
    poly: Polygon,
    pu: Float[np.ndarray, " 3"],
    pv: Float[np.ndarray, " 3"],
    x: Float[np.ndarray, "k 3"],
) -> Float[np.ndarray, "k 2"]:
    """(u, v) of points of the plane: x − v0 = (u − u0)·Pu + (v − v0)·Pv (the affine uv map)."""
    basis = np.stack([pu, pv], axis=1)  # (3, 2); x − v0 lies in its span
    duv = np.linalg.lstsq(basis, (np.asarray(x) - poly.vertices[0]).T, rcond=None)[0].T
    return np.asarray(poly.uv[0], dtype=np.float64) + duv


# --- interpolation of per-vertex values over a planar polygon ---------------------------------


def plane_coords(
    poly: Polygon, points: Float[np.ndarray, "k 3"]
) -> Float[np.ndarray, "k 2"]:
    """2D coordinates of points in an orthonormal basis of ``poly``'s plane (origin: vertex 0)."""
    n, _ = polygon_plane(poly)
    e1 = poly.vertices[1] - poly.vertices[0]
    e1 = e1 - (e1 @ n) * n
    e1 = e1 / np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    d = np.asarray(points, dtype=np.float64) - poly.vertices[0]
    return np.stack([d @ e1, d @ e2], axis=-1)


def interpolate_vertex_values(
    poly: Polygon, values: Float[np.ndarray, "n c"], x: Float[np.ndarray, "k 3"]
) -> Float[np.ndarray, "k c"]:
    """Interpolate per-outer-vertex ``values`` to points ``x`` of the plane.

    Triangles: barycentric (affine, also outside the triangle). More vertices: mean value
    coordinates (:func:`mean_value_weights`).
    """
    verts2 = plane_coords(poly, poly.vertices)
    x2 = plane_coords(poly, x)
    if verts2.shape[0] == 3:
        w = barycentric_weights(verts2, x2)
    else:
        w = mean_value_weights(verts2, x2)
    return w @ np.asarray(values, dtype=np.float64)


def barycentric_weights(
    tri: Float[np.ndarray, "3 2"], x: Float[np.ndarray, "k 2"]
) -> Float[np.ndarray, "k 3"]:
    """Barycentric coordinates of 2D points with respect to a non-degenerate triangle."""
    a, b, c = tri
    m = np.array([[b[0] - a[0], c[0] - a[0]], [b[1] - a[1], c[1] - a[1]]])
    st = np.linalg.solve(m, (x - a).T).T  # x = a + s (b − a) + t (c − a)
    return np.stack([1.0 - st[:, 0] - st[:, 1], st[:, 0], st[:, 1]], axis=-1)


def mean_value_weights(
    ring: Float[np.ndarray, "n 2"], x: Float[np.ndarray, "k 2"]
) -> Float[np.ndarray, "k n"]:
    """Mean value coordinates (Hormann & Floater 2006) of 2D points for a simple polygon.

    w_i = (tan(α_{i−1}/2) + tan(α_i/2)) / r_i with r_i = |v_i − x| and α_i the signed angle at x
    between v_i and v_{i+1}; normalised to sum to 1. tan(α/2) is computed as 2A/(r r' + D)
    (A: half the cross product, D: the dot product), which is stable except on an edge, where
    the coordinates are the linear ones along that edge (and at a vertex, that vertex's).
    """
    n = ring.shape[0]
    s = ring[None, :, :] - x[:, None, :]  # (k, n, 2)
    r = np.linalg.norm(s, axis=2)
    s_next = np.roll(s, -1, axis=1)
    r_next = np.roll(r, -1, axis=1)
    cross = s[..., 0] * s_next[..., 1] - s[..., 1] * s_next[..., 0]  # = 2A_i
    dot = np.einsum("kni,kni->kn", s, s_next)
    scale = np.maximum(r * r_next, np.finfo(float).tiny)
    # on edge i (between v_i and v_{i+1}): collinear and pointing opposite ways
    on_edge = (np.abs(cross) <= 1e-12 * scale) & (dot <= 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        tan_half = cross / (r * r_next + dot)
        w = (np.roll(tan_half, 1, axis=1) + tan_half) / r
        w = w / w.sum(axis=1, keepdims=True)
    special = on_edge.any(axis=1)
    for k in np.nonzero(special)[0]:
        i = int(np.nonzero(on_edge[k])[0][0])
        j = (i + 1) % n
        length = r[k, i] + r[k, j]
        w[k] = 0.0
        if length == 0.0:  # degenerate edge: on a vertex
            w[k, i] = 1.0
        else:
            w[k, i] = r[k, j] / length
            w[k, j] = r[k, i] / length
    return w
