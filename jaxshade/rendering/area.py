"""Area lights in JAX: irradiance from the clipper's labelled visible parts, exact.

The image model (``docs/image-model.md``) shades a VISIBLE fragment f of polygon g in pixel p
with area light k's irradiance at x_gp (the pixel-centre ray ∩ g's plane):

    E_k(x) = L · ∫_{A_k(x)} max(0, n'·ω) dω = −s · L/2 · Σ_edges Θ_i n'·Γ_i,

A_k(x) the part of the emitter x sees, cut by x's tangent plane (n'·(y − x) ≥ 0), s = +1 in
front of the emitter and −1 behind it (two-sided emitters), the edges' rings running
counter-clockwise seen from the emitter's front. Here:

1. **Samples** (numpy, :func:`area_topology`): every (polygon, pixel) pair a VISIBLE
   fragment's image box touches, its x at the clipper's numbers, and what the clipper sees
   of the emitter from there (:func:`jaxshade.topology.emitter.visible_parts`): nothing, all
   of it, or a boundary whose every edge is labelled by the line it lies on.
2. **Vertices** (traced): every boundary vertex is the meeting point of the emitter's plane
   with the planes of its two edges' lines — an emitter edge's (through the edge, normal
   n_e × edge), an occluder edge's (through x and the edge: it moves with x, the occluder and
   the object motions) or an occluder's own plane — one 3×3 solve each.
3. **Horizon** (traced): each boundary edge is cut by x's tangent plane analytically
   (Sutherland–Hodgman edge by edge), and the boundary's pieces along the horizon are summed
   without pairing them: between an exit point Q and the next entry point Q' the edge lies in
   the tangent plane, where Θ n'·Γ is the signed angle about n' from Q − x to Q' − x, so the
   whole horizon contributes Σ_entries ψ(Q) − Σ_exits ψ(Q), ψ the angle about n' from a fixed
   direction of the tangent plane.
4. **Lambert** (traced): Θ = atan2(|r × r'|, r·r'), Γ = (r × r') / |r × r'|, guarded so that a
   zero-length edge contributes 0 with a finite gradient.

So value and gradient are one traced function of the lights, the camera, the geometry (object
motions) and the bump tables, exact wherever the labels hold; they hold in a neighbourhood of
the parameters they were made at, and the renderer's refresh and checks re-run the clipper
(the visible parts' signature is part of the renderer's). Area lights add no specular term.
"""

from __future__ import annotations

import dataclasses
import hashlib
from typing import TYPE_CHECKING

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..scene.model import AreaLight, Scene
from ..topology.emitter import (
    EMITTER_EDGE,
    OCCLUDER_EDGE,
    WHOLE,
    VisibleParts,
    visible_parts,
)
from ..topology.polygon_data import poly_data
from ..topology.types import VISIBLE, Topology
from .numerics import safe_divide, safe_norm, safe_normalize
from .params import AreaLightParams
from .raster import bucket_size
from .shading import Surface, pixel_points

if TYPE_CHECKING:  # annotations only: strings, never evaluated (__future__)
    from jaxtyping import Array, Float, Int


# ---------------------------------------------------------------------------- numpy: samples


@dataclasses.dataclass(frozen=True, eq=False)
class AreaTopology:
    """The samples of one area light and what each sees of it (numpy, the clipper's).

    ``poly``, ``row``, ``col`` (S,): each sample's polygon and pixel; ``x`` (S, 3): its point
    at the clipper's numbers; ``parts``: the clipper's :class:`VisibleParts` there.
    """

    light: int
    poly: Int[np.ndarray, " S"]
    row: Int[np.ndarray, " S"]
    col: Int[np.ndarray, " S"]
    x: Float[np.ndarray, "S 3"]
    parts: VisibleParts

    def signature(self) -> tuple:
        """What must be equal for two of these to be the same topology (a short hash of the
        samples and the boundaries' labels: equal hashes, equal structure)."""
        p = self.parts
        h = hashlib.sha256()
        for a in (self.poly, self.row, self.col, p.status, p.edge_sample, p.edge_kind,
                  p.edge_index, p.edge_next):  # fmt: skip
            h.update(np.ascontiguousarray(a, dtype=np.int64).tobytes())
        return (self.light, h.hexdigest())


def area_topology(scene: Scene, topo: Topology, k: int) -> AreaTopology:
    """The samples of area light ``k`` for the camera view of ``topo`` (``scene`` at the
    parameters the topology was made at): every (polygon, pixel) pair whose pixel lies in the
    image box (grown by a pixel) of one of the polygon's VISIBLE fragments — a superset of the
    pairs the coverage shades — and the visible part of the emitter from each."""
    cam = scene.camera
    h, w = cam.height, cam.width
    xy = _project(scene, topo.vertex_xyz)
    polys, rows, cols = [], [], []
    for f in topo.select(VISIBLE).tolist():
        idx = np.concatenate(topo.rings_of(f))
        lo = np.floor(np.nanmin(xy[idx], axis=0)).astype(np.int64) - 1
        hi = np.ceil(np.nanmax(xy[idx], axis=0)).astype(np.int64) + 1
        c0, r0 = max(int(lo[0]), 0), max(int(lo[1]), 0)
        c1, r1 = min(int(hi[0]), w - 1), min(int(hi[1]), h - 1)
        if c1 < c0 or r1 < r0:
            continue
        rr, cc = np.mgrid[r0 : r1 + 1, c0 : c1 + 1]
        polys.append(np.full(rr.size, int(topo.frag_polygon[f])))
        rows.append(rr.ravel())
        cols.append(cc.ravel())
    if polys:
        key = np.unique(np.stack([np.concatenate(polys), np.concatenate(rows),
                                  np.concatenate(cols)], axis=1), axis=0)  # fmt: skip
    else:
        key = np.zeros((0, 3), dtype=np.int64)
    x = _sample_points(scene, key[:, 0], key[:, 1], key[:, 2])
    ok = np.all(np.isfinite(x), axis=1)
    key, x = key[ok], x[ok]
    parts = visible_parts(scene, k, x, key[:, 0], pd=poly_data(scene))
    return AreaTopology(k, key[:, 0], key[:, 1], key[:, 2], x, parts)


def _project(scene: Scene, xyz: np.ndarray) -> np.ndarray:
    from .camera import project_numpy

    cam = scene.camera
    return project_numpy(xyz, cam, cam.width, cam.height)


def _sample_points(scene: Scene, poly, row, col) -> np.ndarray:
    """x = the pixel-centre ray ∩ the polygon's plane (numpy; NaN where the ray is parallel)."""
    from ..scene.model import polygon_planes
    from .camera import frame_numpy

    cam = scene.camera
    eye, f, r, u, focal = frame_numpy(cam, cam.height)
    d = (focal * f[None, :] + (col[:, None] + 0.5 - cam.width / 2.0) * r[None, :]
         - (row[:, None] + 0.5 - cam.height / 2.0) * u[None, :])  # fmt: skip
    n, o = polygon_planes([p for _, _, p, _ in scene.flat_polygons()])
    nn, oo = n[poly], o[poly]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (oo - nn @ eye) / np.sum(nn * d, axis=1)
    return eye[None, :] + t[:, None] * d


# ---------------------------------------------------------------------------- the arrays


class AreaArrays(eqx.Module):
    """One area light's samples and labelled boundaries, padded, as the traced image reads
    them (``S`` samples, ``T`` boundary edges, ``K`` samples per pixel at most).

    ``s_poly``, ``s_row``, ``s_col`` (S,): each sample's polygon (−1: padding) and pixel;
    ``pix_poly``, ``pix_sample`` (H, W, K): each pixel's samples (polygon −1: none);
    ``whole`` (V,): the samples that see all of the emitter (padding: S, dropped by the
    sums); their boundary is the emitter's own, J edges each, its vertices the light's, so
    they need no plane solves; ``e_sample``, ``e_kind``, ``e_index``, ``e_prev``, ``e_next``
    (T,): each CLIPPED boundary edge's sample, line (kind and index,
    :mod:`jaxshade.topology.emitter`) and neighbours in its ring (padding: sample 0, its own
    neighbour, so it adds nothing); ``emit_a``, ``emit_b`` (J,): each emitter edge's
    vertices (indices into the light's ``vertices``); ``occ_a``, ``occ_b`` (E, 3),
    ``occ_obj`` (E,): the scene's ring edges and their objects.
    """

    s_poly: Int[Array, " S"]
    s_row: Int[Array, " S"]
    s_col: Int[Array, " S"]
    pix_poly: Int[Array, "H W K"]
    pix_sample: Int[Array, "H W K"]
    whole: Int[Array, " V"]
    e_sample: Int[Array, " T"]
    e_kind: Int[Array, " T"]
    e_index: Int[Array, " T"]
    e_prev: Int[Array, " T"]
    e_next: Int[Array, " T"]
    emit_a: Int[Array, " J"]
    emit_b: Int[Array, " J"]
    occ_a: Float[Array, "E 3"]
    occ_b: Float[Array, "E 3"]
    occ_obj: Int[Array, " E"]
    light: int = eqx.field(static=True)


def area_arrays(scene: Scene, at: AreaTopology, least: int = 8) -> AreaArrays:
    """The padded arrays of ``at`` (numpy leaves): WHOLE samples are listed (their boundary
    is the emitter's own), CLIPPED ones get the clipper's boundary, EMPTY ones none."""
    cam = scene.camera
    light = scene.lights[at.light]
    sizes = [len(r) for r in light.rings]
    starts = np.cumsum([0, *sizes])
    j = np.arange(starts[-1])
    ring_of = np.repeat(np.arange(len(sizes)), sizes)
    emit_b = starts[ring_of] + (j - starts[ring_of] + 1) % np.asarray(sizes)[ring_of]
    parts = at.parts
    n_s = bucket_size(max(at.poly.size, 1), least)
    whole = np.flatnonzero(parts.status == WHOLE)
    whole = _pad(whole, bucket_size(max(whole.size, 1), least), n_s)
    e_sample, e_next = parts.edge_sample, parts.edge_next
    e_prev = np.empty_like(e_next)
    e_prev[e_next] = np.arange(e_next.size)
    n_t = bucket_size(max(e_sample.size, 1), least)
    pad_t = np.arange(e_sample.size, n_t)
    pd = poly_data(scene)
    obj = np.repeat([oi for oi, o in enumerate(scene.objects) for _ in o.polygons],
                    np.diff(pd.poly_estart))  # fmt: skip
    pix_poly, pix_sample = _pixel_table(at, cam.height, cam.width)
    return AreaArrays(
        s_poly=_pad(at.poly, n_s, -1), s_row=_pad(at.row, n_s, 0), s_col=_pad(at.col, n_s, 0),
        pix_poly=pix_poly, pix_sample=pix_sample, whole=whole,
        e_sample=_pad(e_sample, n_t, 0), e_kind=_pad(parts.edge_kind, n_t, EMITTER_EDGE),
        e_index=_pad(parts.edge_index, n_t, 0), e_prev=np.concatenate([e_prev, pad_t]),
        e_next=np.concatenate([e_next, pad_t]), emit_a=j, emit_b=emit_b,
        occ_a=pd.vert[pd.edge_a], occ_b=pd.vert[pd.edge_b], occ_obj=obj, light=at.light,
    )  # fmt: skip


def _pad(a, n: int, fill) -> np.ndarray:
    a = np.asarray(a)
    out = np.full(n, fill, dtype=a.dtype if a.size else np.int64)
    out[: a.shape[0]] = a
    return out


def _pixel_table(at: AreaTopology, h: int, w: int):
    """(H, W, K) polygon and sample index of each pixel's samples (K: the most in a pixel)."""
    pix = at.row * w + at.col
    order = np.argsort(pix, kind="stable")
    counts = np.bincount(pix, minlength=h * w)
    k = max(int(counts.max(initial=0)), 1)
    slot = np.arange(order.size) - np.repeat(np.cumsum(counts) - counts, counts)
    poly = np.full((h * w, k), -1, dtype=np.int64)
    sample = np.zeros((h * w, k), dtype=np.int64)
    poly[pix[order], slot] = at.poly[order]
    sample[pix[order], slot] = order
    return poly.reshape(h, w, k), sample.reshape(h, w, k)


# ---------------------------------------------------------------------------- traced


def emitter_vertices(light: AreaLightParams) -> Float[Array, "J 3"]:
    """The emitter's world vertices: its ``vertices`` moved by its motion about ``centre``."""
    from .motion import rotation_matrix

    rot = rotation_matrix(light.rotation)
    s = jnp.exp(light.log_scale)
    c = light.centre[None, :]
    return c + light.translation[None, :] + s * (light.vertices - c) @ rot.T


def area_irradiance(
    arr: AreaArrays, surf: Surface, params, bump_fn, width: int, height: int
) -> Float[Array, " S"]:
    """E at every sample (S,) of one area light (module docstring), ``surf`` moved already."""
    from .motion import Stacked
    from .shading import shading_normal

    light = params.lights[arr.light]
    poly = jnp.maximum(arr.s_poly, 0)
    x, _ = pixel_points(params, surf, poly, arr.s_col + 0.5, arr.s_row + 0.5, width, height)
    n_sh = shading_normal(params, surf, poly, x, bump_fn)
    ev = emitter_vertices(light)
    c = ev[: light.ring_sizes[0]].mean(axis=0)
    c1 = c[None, :]
    ring0 = ev[: light.ring_sizes[0]] - c1
    n_e = safe_normalize(jnp.sum(jnp.cross(ring0, jnp.roll(ring0, -1, axis=0)), axis=0))
    xr = x - c1  # everything relative to the emitter's centre: its plane passes through 0
    a, b = ev[arr.emit_a] - c1, ev[arr.emit_b] - c1
    occ_a, occ_b = arr.occ_a.astype(x.dtype), arr.occ_b.astype(x.dtype)
    if params.motions:
        st = Stacked.of(params.motions)
        occ_a, occ_b = st.points(arr.occ_obj, occ_a), st.points(arr.occ_obj, occ_b)
    plane = _edge_planes(arr, n_e, a, b, occ_a - c1, occ_b - c1, surf, c, xr)
    v = _meet(n_e, plane[arr.e_prev], plane)  # (T, 3): each edge's start vertex
    xs, ns = xr[arr.e_sample], n_sh[arr.e_sample]
    n_samples = arr.s_poly.shape[0]
    r = v - xs
    f = jnp.sum(ns * r, -1)  # per vertex, once
    share = _horizon_lambert(r, r[arr.e_next], f, f[arr.e_next], ns, n_e)
    total = jax.ops.segment_sum(share, arr.e_sample, num_segments=n_samples)
    # WHOLE samples (V, J): the emitter's own vertices, no solves, no gathers of x or n'
    w = jnp.minimum(arr.whole, n_samples - 1)
    xw, nw = xr[w][:, None, :], n_sh[w][:, None, :]
    rw = a[None, :, :] - xw
    fw = jnp.sum(nw * rw, -1)
    share_w = _horizon_lambert(rw, rw[:, arr.emit_b], fw, fw[:, arr.emit_b], nw, n_e)
    # padding's index S is out of range: dropped
    total = total.at[arr.whole].add(jnp.sum(share_w, -1), mode="drop")
    side = jnp.sum(xr * n_e[None, :], -1)
    sgn = jnp.where(side > 0, 1.0, -1.0)
    e = -sgn * 0.5 * light.radiance * total
    if not light.two_sided:
        e = jnp.where(side > 0, e, 0.0)
    # a one-sided polygon seen from its back shows ambient only (image model)
    eye_side = surf.normal[poly] @ params.camera.eye - surf.offset[poly]
    e = jnp.where(surf.two_sided[poly] | (eye_side >= 0), e, 0.0)
    return jnp.where(arr.s_poly >= 0, jnp.maximum(e, 0.0), 0.0)


def _edge_planes(arr, n_e, a, b, occ_a, occ_b, surf, c, xr):
    """(T, 4): the plane (m, d), m·y = d relative to the emitter's centre, of each boundary
    edge's line: an emitter edge's (through it, normal n_e × edge), an occluder edge's
    (through x and the edge) or an occluder's plane."""
    j = jnp.clip(arr.e_index, 0, a.shape[0] - 1)
    e = jnp.clip(arr.e_index, 0, occ_a.shape[0] - 1)
    g = jnp.clip(arr.e_index, 0, surf.normal.shape[0] - 1)
    ea, eb = a[j], b[j]
    m_emit = jnp.cross(jnp.broadcast_to(n_e, ea.shape), eb - ea)
    d_emit = jnp.sum(m_emit * ea, -1)
    x = xr[arr.e_sample]
    oa, ob = occ_a[e] - x, occ_b[e] - x
    m_occ = jnp.cross(oa, ob)
    d_occ = jnp.sum(m_occ * x, -1)
    m_pl = surf.normal[g]
    d_pl = surf.offset[g] - jnp.sum(m_pl * c[None, :], -1)
    kind = arr.e_kind[:, None]
    m = jnp.where(kind == EMITTER_EDGE, m_emit, jnp.where(kind == OCCLUDER_EDGE, m_occ, m_pl))
    d = jnp.where(arr.e_kind == EMITTER_EDGE, d_emit,
                  jnp.where(arr.e_kind == OCCLUDER_EDGE, d_occ, d_pl))  # fmt: skip
    return jnp.concatenate([m, d[:, None]], axis=-1)


def _meet(n_e, p1, p2):
    """The point on the emitter's plane (n_e·y = 0) and on the planes p1, p2 (T, 4)."""
    m1, d1, m2, d2 = p1[:, :3], p1[:, 3], p2[:, :3], p2[:, 3]
    c12 = jnp.cross(m1, m2)
    det = jnp.sum(c12 * n_e[None, :], -1)
    num = (d1[:, None] * jnp.cross(m2, jnp.broadcast_to(n_e, m2.shape))
           + d2[:, None] * jnp.cross(jnp.broadcast_to(n_e, m1.shape), m1))  # fmt: skip
    return safe_divide(num, det[:, None])


def _lambert(r0, r1, n):
    """Θ n'·Γ of the edge seen as r0 → r1 from x (vectors from x), 0 for a zero-length one."""
    cr = jnp.cross(r0, r1)
    s = safe_norm(cr)
    theta = jnp.arctan2(s, jnp.sum(r0 * r1, -1))
    # Θ / |r0 × r1| → 1 / (|r0| |r1|) as the edge shrinks: the guarded ratio keeps that limit
    limit = safe_divide(1.0, safe_norm(r0) * safe_norm(r1))
    ratio = jnp.where(s > 1e-30, theta / jnp.where(s > 1e-30, s, 1.0), limit)
    return ratio * jnp.sum(cr * n, -1)


def _horizon_lambert(r0, r1, f0, f1, n, n_e):
    """Each edge's share of Σ Θ n'·Γ after the cut by x's tangent plane (module docstring,
    step 3): its part in front of the plane, plus ±ψ at the point where it crosses. ``r0``,
    ``r1`` (..., 3): the edge's start and end relative to its sample's x; ``f0``, ``f1``
    (...): n'·r0 and n'·r1; ``n`` (..., 3) the sample's shading normal (broadcast).

    Which side of the plane a vertex is on must be decided once per vertex and read by both
    of its edges (the callers compute f per vertex and gather it): computed twice, as one
    edge's end and the next's start, a vertex on the horizon to rounding could fall on both
    sides, and the ring would be cut inconsistently.
    """
    in0, in1 = f0 >= 0, f1 >= 0
    cross = in0 != in1
    t = safe_divide(f0, jnp.where(cross, f0 - f1, 1.0))
    rq = r0 + t[..., None] * (r1 - r0)
    # the edge's part in front: the whole edge, from its start to the crossing (an exit) or
    # from the crossing to its end (an entry); one Lambert term on the clipped ends
    part = _lambert(jnp.where(in0[..., None], r0, rq), jnp.where(in1[..., None], r1, rq), n)
    # ψ: the signed angle about n' from b, b the tangent-plane direction toward the horizon
    # line (perpendicular to it, n_e × n'): every crossing lies within ±π/2 of b
    ell = safe_normalize(jnp.cross(jnp.broadcast_to(n_e, n.shape), n))
    b0 = jnp.cross(n, ell)
    b = jnp.where((jnp.sum(rq * b0, -1) < 0)[..., None], -b0, b0)
    psi = jnp.arctan2(jnp.sum(n * jnp.cross(b, rq), -1), jnp.sum(b * rq, -1))
    return jnp.where(in0 | in1, part, 0.0) + jnp.where(in0 == in1, 0.0,
                                                        jnp.where(in0, -psi, psi))  # fmt: skip


def area_image(spec, arrays, surf: Surface, params, cov, fpoly, bump_fn):
    """Σ_f c_fp ρ Σ_k E_k(x_fp) over the VISIBLE layer's coverage ``cov`` (H, W, 3)."""
    es = [area_irradiance(a, surf, params, bump_fn, spec.width, spec.height)
          for a in arrays.areas]  # fmt: skip

    def values(f, cols, rows):
        poly = fpoly[f]
        r = jnp.clip(jnp.floor(rows).astype(jnp.int32), 0, spec.height - 1)
        col = jnp.clip(jnp.floor(cols).astype(jnp.int32), 0, spec.width - 1)
        total = jnp.zeros(poly.shape, es[0].dtype)
        for a, e in zip(arrays.areas, es, strict=True):
            match = a.pix_poly[r, col] == poly[..., None]
            total = total + jnp.sum(jnp.where(match, e[a.pix_sample[r, col]], 0.0), -1)
        return surf.albedo[poly] * total[..., None]

    return cov.shade(values, es[0].dtype)[0]


def area_lights(scene: Scene) -> tuple[int, ...]:
    """The indices of the scene's area lights."""
    return tuple(k for k, lt in enumerate(scene.lights) if isinstance(lt, AreaLight))
