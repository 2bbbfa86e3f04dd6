"""Does the whole pipeline run in float32, without NaN, and how far is each stage from float64?

Question (issue 8 item 4): on the data scenes (cube-on-floor, demo, two-lights, holes), run
the JAX pipeline once in float64 and once in float32 for the same topology (the exact clipper
is numpy float64 and runs once) and measure, stage by stage, the float32 error against float64:

=============  ===================================================================  ==========
stage          metric                                                               unit
=============  ===================================================================  ==========
planes         max over planes of max(|δn|, |δo| / diagonal) (unit normals n)        1
vertices       max |δx| / scene diagonal (``Renderer.vertices``)                    1
image_xy       max |δ(px, py)| of the vertices of visible fragments (``project``)   pixels
coverage[L]    max |δc_fp| of layer L's exact coverage (``raster.exact_coverage``)  pixel area
shading[k]     max |δS| / max |S| of light k's term at covered pixel centres        1
image          max |δI| of the rendered image                                       1 (linear)
grad_light     |δg| / |g|, g = ∂(Σ W·I)/∂(light 0), W fixed random weights          1
grad_eye       |δg| / |g|, g = ∂(Σ W·I)/∂(eye)                                      1
bump_normal    max |δN'| of ``bump.bump_normal`` on a 64 x 64 uv grid (bump scenes)  1
fit            |v32 − truth| / diagonal of a short Gauss–Newton light fit            1
=============  ===================================================================  ==========

Each row also says whether the float32 values are all finite, and the ratio of the error to a
*bound*, ``err / bound`` (max over items: planes, vertices, pixels...). The bounds are first-order
roundoff propagation with u = float32 eps (2⁻²³ ≈ 1.19e-7) and condition numbers computed here
in numpy from the scene and the topology (not from the code under test), each times a stated
safety constant ``C`` (``SAFETY``):

* planes: a plane through a light / eye point s and an occluder edge a→b has normal
  n ∝ u × v (u = a − s, v = b − s; directional: u = b − a, v = d). Inputs rounded to float32
  move u, v by δu, δv ≤ u·(magnitudes of the rounded inputs), so
  |δn| ≤ 2 (δu |v| + |u| δv + u |u||v|) / |u × v| + 2u and
  |δo| ≤ |δn| |a − origin| + 2u |a − origin|
  (fixed planes: |δn| ≤ 2u, |δo| ≤ 3u |o|). ``κ_plane = |u||v| / |u × v|`` is 1 / sin of the
  angle the edge subtends at the light.
* vertices: x solves A x = o (rows of A: the three unit normals), so
  |δx| ≤ κ_A (max |δo| + max |δn| |x − origin| + 4u (Σ|o| + |x − origin|)) + u (|x| + |origin|),
  κ_A = max(‖A⁻¹‖₂, 1 / |det A|) (Cramer's rule divides by det A).
* image_xy: |δp| ≤ ‖J‖ (|δx| bound + u (|x| + |eye|)) + u (|px| + |py| + 4 F |x − eye| / zc),
  J = ∂(px, py)/∂x of the pinhole (F the focal length in pixels, zc the depth).
* coverage: a pixel's area moves by at most (boundary length in the pixel ≤ 4√2) × the vertex
  motion, plus the roundoff of the area sums, whose coordinates are O(max(H, W)) pixels:
  |δc| ≤ 4√2 max|δp| + 64 u max(H, W) (a documented fixed allowance for the sums).
* shading: the shading point x = eye + t·ray (t from the ray–plane intersection) carries
  |δx| ≤ u |x − eye| ((|o| + |n·eye|) / |o − n·eye| + 2 / cos θ + 3) + 2u |eye| (θ: ray to normal);
  E = I / d² and ω move by 2|δx| / d and |δx| / d; a bump-mapped normal by the bump bound below;
  the Phong lobe rv^s multiplies relative errors by the shininess s.
* bump normal: N' = normalise(N + D), D ⊥ N, so |δN'| ≤ |δD| / |N| + 4u with
  |δD| ≤ δFu |Pv| + δFv |Pu|, δFu ≤ scale · ru·w/2 · (8u max|F| + D2 δcells), D2 the largest
  change of a central difference between neighbouring cells, δcells the roundoff of the table
  coordinate ru·u·w (2u (|ru·u·w| + 1) plus the motion of u itself).
* image: Σ over layers of (4 fragments per pixel × coverage bound × max shading + the shading
  bound), plus u × max |I|.
* grad_light, grad_eye: a fixed documented bound 512 u max(H, W): the gradient is a sum of
  boundary-cell terms whose coordinates are O(max(H, W)) pixels (absolute roundoff
  u max(H, W) per term), with cancellation between the terms of one edge; 512 is a stated
  allowance, measured ratios are reported so that it can be checked.
* fit: |δv| ≤ ‖J⁺‖₂ (√N × image bound) with J = ∂I/∂v at the truth (float64 Jacobian of the
  renderer, 3 columns), plus the solver tolerance (rtol 1e-5 relative): a documented bound.

Command:  .venv/bin/python experiments/float32_stages.py [--quick] [--size 64]
          [--scenes cube-on-floor demo two-lights holes] [--no-fit] [--out experiments/out]

Writes ``<out>/float32_stages.csv`` and ``.md`` and prints the table.

Notes on float32 (found while writing this): the float32 render contains no strongly-typed
float64 operation (checked on the jaxpr by ``float64_ops``); ``Renderer.check`` (the fit's
final check) uses a float32-sized tolerance for a float32 renderer (1e3 eps × diagonal);
under ``jax_enable_x64`` only Gauss–Newton works on float32 unknowns (LM: lineax structure
mismatch; BFGS: AOT dtype mismatch in the fit's compiled steps).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from bench_render import (  # a sibling script (its folder is on sys.path)
    ROOT,
    light0,
    load_bench_scene,
    machine_header,
    markdown_table,
    resized,
    with_light0,
    write_csv,
)

U32 = float(np.finfo(np.float32).eps)  # 2**-23, the float32 unit roundoff used in the bounds
# Safety constants C of the bounds (module docstring): first-order bounds drop second-order terms
# and use max-norm shortcuts, so a small constant covers them; the ratios err / bound printed in
# the table show how much room each stage actually has.
SAFETY = {
    "planes": 4.0, "vertices": 4.0, "image_xy": 4.0, "coverage": 1.0, "shading": 4.0,
    "image": 1.0, "grad_light": 1.0, "grad_eye": 1.0, "bump_normal": 4.0, "fit": 4.0,
}
GRAD_ALLOWANCE = 512.0
DEFAULT_SCENES = ("cube-on-floor", "demo", "two-lights", "holes")


# ---- float64 leaks ---------------------------------------------------------------------------
def float64_ops(fn, *args) -> list[str]:
    """Primitives in the jaxpr of ``fn(*args)`` (sub-jaxprs included) that produce a
    strongly-typed float64 value: empty when the computation is float32 throughout (weakly
    typed Python-scalar constants, which never promote a float32 array, are not counted)."""
    found: list[str] = []

    def walk(jaxpr):
        for eqn in jaxpr.eqns:
            for v in eqn.outvars:
                aval = getattr(v, "aval", None)
                if getattr(aval, "dtype", None) == jnp.float64 and not aval.weak_type:
                    found.append(str(eqn.primitive))
            for p in eqn.params.values():
                for sub in p if isinstance(p, (tuple, list)) else (p,):
                    inner = getattr(sub, "jaxpr", sub)
                    if hasattr(inner, "eqns"):
                        walk(inner)

    walk(jax.make_jaxpr(fn)(*args).jaxpr)
    return found


# ---- a float32-tolerant fit model -------------------------------------------------------------
# ---- the pieces of one render, in either dtype ----------------------------------------------
def _planes(table, params, dt):
    from jaxshade.rendering.geometry import plane_equations
    from jaxshade.rendering.prepare import to_jax

    return plane_equations(to_jax(table, dt), params.lights, params.camera)


def _dense_coverage(lc, n_frag: int, h: int, w: int) -> np.ndarray:
    """(F, H, W) float64 coverage of every fragment from a sparse LayerCoverage."""
    dense = np.zeros((n_frag, h, w))
    f = np.asarray(lc.cell_frag)
    ok = f >= 0
    np.add.at(dense, (f[ok], np.asarray(lc.cell_row)[ok], np.asarray(lc.cell_col)[ok]),
              np.asarray(lc.cell_cov, np.float64)[ok])
    interior = np.asarray(lc.interior)
    rr, cc = np.nonzero(interior >= 0)
    dense[interior[rr, cc], rr, cc] += 1.0
    return dense


def _bump_fn(scene, tables):
    """The renderer's bump lookup (render.py ``_make_bump_fn``) from public pieces."""
    from jaxshade.rendering.bump import bump_normal, filter_table
    from jaxshade.rendering.params import bump_material_names

    specs = [scene.materials[n].bump for n in bump_material_names(scene)]
    tabs = [filter_table(t, b.filter) if b.filter > 0 else t for t, b in zip(tables, specs,
                                                                             strict=True)]

    def fn(params, surf, poly, x, n):
        m = surf.bump[poly]
        d = x - surf.p0[poly]
        uv = jnp.einsum("...ij,...j->...i", surf.uv_grad[poly], d) + surf.uv0[poly]
        out = n
        for i, (b, t) in enumerate(zip(specs, tabs, strict=True)):
            nb = bump_normal(t, uv, n, surf.pu[poly], surf.pv[poly],
                             repeat=tuple(float(r) for r in b.repeat), scale=float(b.scale),
                             mode=b.mode)
            out = jnp.where((m == i)[..., None], nb, out)
        return out

    return fn if specs else None


def _shade(scene, params, surf, k, poly, cols, rows, dt):
    from jaxshade.rendering.geometry import light_sources
    from jaxshade.rendering.params import PointLightParams
    from jaxshade.rendering.shading import pixel_points, shade_light, shading_normal

    cam = scene.camera
    src, is_point = light_sources(params.lights)
    lt = params.lights[k]
    strength = lt.intensity if isinstance(lt, PointLightParams) else lt.irradiance
    light = (src[k], jnp.asarray(is_point)[k], strength)
    poly = jnp.asarray(poly)
    cols, rows = jnp.asarray(cols, dt), jnp.asarray(rows, dt)
    x, view = pixel_points(params, surf, poly, cols, rows, cam.width, cam.height)
    normal = shading_normal(params, surf, poly, x, _bump_fn(scene, params.bump_tables))
    return shade_light(params, surf, light, poly, x, view, normal)


# ---- numpy condition numbers ------------------------------------------------------------------
def plane_bounds(topo, scene, origin):
    """(bn, bo): first-order float32 bounds on |δn| and |δo| of every plane (docstring)."""
    from jaxshade.topology.types import FIXED, NEAR, SHADOW, SIGHT

    p = topo.planes
    u = U32
    cam = scene.camera
    eye, tgt = np.asarray(cam.eye, float), np.asarray(cam.target, float)
    no = np.linalg.norm(origin)
    bn, bo = np.zeros(len(p)), np.zeros(len(p))
    for i in range(len(p)):
        a_rel, b_rel = p.a[i] - origin, p.b[i] - origin
        ka = np.linalg.norm(a_rel)
        if p.kind[i] == FIXED:
            o_rel = p.fixed[i, 3] - p.fixed[i, :3] @ origin
            bn[i], bo[i] = 2 * u, 3 * u * abs(o_rel) + 2 * u * no
            continue
        if p.kind[i] == NEAR:
            e_rel = eye - origin
            fwd = np.linalg.norm(tgt - eye)
            bn[i] = 2 * u * (np.linalg.norm(tgt) + np.linalg.norm(eye)) / fwd + 2 * u
            bo[i] = bn[i] * np.linalg.norm(e_rel) + u * (np.linalg.norm(eye) + no
                                                         + np.linalg.norm(e_rel) + p.fixed[i, 3])
            continue
        if p.kind[i] == SIGHT or (p.kind[i] == SHADOW and hasattr(scene.lights[p.light[i]],
                                                                 "position")):
            s = eye if p.kind[i] == SIGHT else np.asarray(scene.lights[p.light[i]].position)
            uu, vv = p.a[i] - s, p.b[i] - s
            mag = ka + np.linalg.norm(b_rel) + 2 * (np.linalg.norm(s) + no)
            du = u * (mag + np.linalg.norm(uu))
            dv = u * (mag + np.linalg.norm(vv))
        else:  # SHADOW of a directional light: n = (b − a) × d
            d = np.asarray(scene.lights[p.light[i]].direction, float)
            uu, vv = p.b[i] - p.a[i], d
            du = u * (ka + np.linalg.norm(b_rel) + np.linalg.norm(uu))
            dv = u * np.linalg.norm(d)
        nu, nv = np.linalg.norm(uu), np.linalg.norm(vv)
        cr = np.linalg.norm(np.cross(uu, vv))
        bn[i] = 2 * (du * nv + nu * dv + u * nu * nv) / cr + 2 * u
        bo[i] = bn[i] * ka + 2 * u * ka
    return bn, bo


def camera_numpy(cam):
    """(forward, right, up, F) of the pinhole in float64 numpy (docs/conventions.md)."""
    eye, tgt, up = (np.asarray(v, float) for v in (cam.eye, cam.target, cam.up))
    f = (tgt - eye) / np.linalg.norm(tgt - eye)
    r = np.cross(f, up)
    r /= np.linalg.norm(r)
    return f, r, np.cross(r, f), (cam.height / 2) / np.tan(np.deg2rad(cam.fov_y_deg) / 2)


def table_d2(table: np.ndarray) -> tuple[float, float]:
    """Largest change of a one-cell-apart central difference between neighbouring cells,
    along columns (u) and rows (v) of a periodic table."""
    cd_u = np.roll(table, -1, 1) - np.roll(table, 1, 1)
    cd_v = np.roll(table, -1, 0) - np.roll(table, 1, 0)
    return (float(np.max(np.abs(np.roll(cd_u, -1, 1) - cd_u))),
            float(np.max(np.abs(np.roll(cd_v, -1, 0) - cd_v))))


def bump_bound(bump, pu, pv, uv_cells, d_cells) -> np.ndarray:
    """First-order float32 bound on |δN'| (docstring), per point.

    ``uv_cells``: (..., 2) table coordinates (ru·u·w, rv·v·h); ``d_cells``: (..., 2) extra motion
    of those coordinates (from the motion of the shading point), in cells."""
    t = np.asarray(bump.table, float)
    hh, ww = t.shape
    ru, rv = bump.repeat
    d2u, d2v = table_d2(t)
    fmax = float(np.max(np.abs(t)))
    dc = 2 * U32 * (np.abs(uv_cells) + 1) + d_cells
    dfu = bump.scale * 0.5 * ru * ww * (8 * U32 * fmax + d2u * dc[..., 0] + d2v * dc[..., 1])
    dfv = bump.scale * 0.5 * rv * hh * (8 * U32 * fmax + d2v * dc[..., 1] + d2u * dc[..., 0])
    big_n = np.linalg.norm(np.cross(pu, pv), axis=-1)
    return (dfu * np.linalg.norm(pv, axis=-1) + dfv * np.linalg.norm(pu, axis=-1)) / big_n + 4 * U32


# ---- the study -------------------------------------------------------------------------------
def _row(scene_name, size, stage, metric, err, bound, finite, items):
    """One table row: ``err`` and ``bound`` are per-item arrays (the bound without SAFETY)."""
    err, bound = np.atleast_1d(np.asarray(err, float)), np.atleast_1d(np.asarray(bound, float))
    key = stage.split("[")[0]
    ratio = err / (SAFETY[key] * bound)
    worst = int(np.argmax(ratio)) if ratio.size else 0
    return {"scene": scene_name, "size": size, "stage": stage, "metric": metric,
            "finite": bool(finite), "max_err": float(np.max(err, initial=0.0)),
            "bound_at_worst": float(SAFETY[key] * bound[worst]) if bound.size else float("nan"),
            "err_over_bound": float(np.max(ratio, initial=0.0)), "items": int(items)}


def _finite(*xs) -> bool:
    return all(bool(np.all(np.isfinite(np.asarray(x)))) for x in jax.tree.leaves(xs))


def stage_table(name: str, size: int, *, with_fit: bool = False) -> list[dict]:
    """All stage rows of one scene at ``size``² (with the fit row when ``with_fit``)."""
    from jaxshade import Renderer
    from jaxshade.rendering import raster
    from jaxshade.rendering.camera import project
    from jaxshade.rendering.geometry import PlaneArrays
    from jaxshade.rendering.params import bump_material_names
    from jaxshade.rendering.shading import SurfaceTable
    from jaxshade.topology import compute_topology
    from jaxshade.topology.types import VISIBLE, VISLIT

    scene = resized(load_bench_scene(name), size)
    topo = compute_topology(scene)
    cam = scene.camera
    h, w, diag = cam.height, cam.width, scene.diagonal
    lo, hi = scene.bounding_box()
    origin = 0.5 * (lo + hi)
    table = PlaneArrays.from_topology(topo, origin)
    dts = (jnp.float64, jnp.float32)
    rend = {dt: Renderer(scene, topo, dtype=dt) for dt in dts}
    par = {dt: rend[dt].params0 for dt in dts}
    rows: list[dict] = []

    # planes
    # every stage is jitted: eager dispatch of hundreds of small ops is slow on a shared CPU
    planes = {dt: jax.jit(lambda q, dt=dt: _planes(table, q, dt))(par[dt]) for dt in dts}
    n64, o64 = (np.asarray(a, float) for a in planes[jnp.float64])
    n32, o32 = (np.asarray(a, float) for a in planes[jnp.float32])
    bn, bo = plane_bounds(topo, scene, origin)
    dn, do = np.linalg.norm(n32 - n64, axis=1), np.abs(o32 - o64)
    ratio = np.maximum(dn / bn, do / bo)
    err_p = np.maximum(dn, do / diag)
    # per plane, the bound column is scaled so that err / bound is the worse of the two ratios
    rows.append(_row(name, size, "planes", "max(|δn|, |δo|/diag)", err_p,
                     np.where(err_p > 0, err_p / np.maximum(ratio, 1e-300), bn),
                     _finite(n32, o32), len(dn)))

    # vertices
    x = {dt: np.asarray(jax.jit(rend[dt].vertices)(par[dt]), float) for dt in dts}
    vp = topo.vertex_planes
    xr = x[jnp.float64] - origin
    kap = np.zeros(len(vp))
    bx = np.zeros(len(vp))
    for v in range(len(vp)):
        a = n64[vp[v]]
        kap[v] = max(1.0 / np.linalg.svd(a, compute_uv=False)[-1], 1.0 / abs(np.linalg.det(a)))
        bx[v] = kap[v] * (bo[vp[v]].max() + bn[vp[v]].max() * np.linalg.norm(xr[v])
                          + 4 * U32 * (np.abs(o64[vp[v]]).sum() + np.linalg.norm(xr[v])))
        bx[v] += U32 * (np.linalg.norm(x[jnp.float64][v]) + np.linalg.norm(origin))
    dx = np.linalg.norm(x[jnp.float32] - x[jnp.float64], axis=1)
    rows.append(_row(name, size, "vertices", "max |δx| / diag", dx / diag, bx / diag,
                     _finite(x[jnp.float32]), len(dx)))

    # projected vertices of the camera's fragments
    cam_frags = np.nonzero((topo.frag_kind == VISIBLE) | (topo.frag_kind == VISLIT))[0]
    used = np.unique(np.concatenate([np.concatenate(topo.rings_of(int(f))) for f in cam_frags]))
    proj = jax.jit(lambda pts, c: project(pts, c, w, h)[0])
    xy = {dt: np.asarray(proj(jnp.asarray(x[dt], dt), par[dt].camera), float) for dt in dts}
    fw, rt, up, F = camera_numpy(cam)
    d = x[jnp.float64][used] - np.asarray(cam.eye)
    xc, yc, zc = d @ rt, d @ up, d @ fw
    jx = F / zc[:, None] * (rt[None] - (xc / zc)[:, None] * fw[None])
    jy = -F / zc[:, None] * (up[None] - (yc / zc)[:, None] * fw[None])
    jn = np.sqrt(np.sum(jx**2 + jy**2, axis=1))
    px = xy[jnp.float64][used]
    bp = jn * (bx[used] + U32 * (np.linalg.norm(x[jnp.float64][used], axis=1)
                                 + np.linalg.norm(cam.eye)))
    bp += U32 * (np.abs(px).sum(axis=1) + 4 * F * np.linalg.norm(d, axis=1) / zc)
    dp = np.linalg.norm(xy[jnp.float32][used] - px, axis=1)
    rows.append(_row(name, size, "image_xy", "max |δp| (pixels)", dp, bp,
                     _finite(xy[jnp.float32][used]), len(used)))
    bp_all = np.zeros(len(vp))
    bp_all[used] = bp

    # coverage per layer
    n_l = len(scene.lights)
    layers = [("visible", topo.select(VISIBLE))] + [(f"light {k}", topo.select(VISLIT, k))
                                                    for k in range(n_l)]
    dense, cov_bounds = {}, {}
    for label, frags in layers:
        if len(frags) == 0:
            continue
        lay = raster.layer_from_rings([topo.rings_of(int(f)) for f in frags], h, w)
        need = raster.count_slots(lay, xy[jnp.float64])
        lay = lay.with_slots(raster.bucket_size(int(1.5 * need) + 16))
        out = {}
        cov_fn = jax.jit(raster.exact_coverage)
        for dt in dts:
            lc = cov_fn(lay, jnp.asarray(xy[dt], dt))
            out[dt] = (_dense_coverage(lc, lay.n_frag, h, w), _finite(lc.cell_cov))
        verts = np.unique(lay.edges[lay.edge_frag >= 0])
        bc = 4 * np.sqrt(2) * bp_all[verts].max() + 64 * U32 * max(h, w)
        err = np.abs(out[jnp.float32][0] - out[jnp.float64][0])
        dense[label], cov_bounds[label] = (frags, out[jnp.float64][0]), bc
        rows.append(_row(name, size, f"coverage[{label}]", "max |δc| (pixel area)",
                         err.max(), bc, out[jnp.float32][1], lay.n_frag))

    # shading terms of each light at the centres of the pixels its fragments cover
    surf = {dt: SurfaceTable.from_scene(scene).to_jax(dt) for dt in dts}
    st = SurfaceTable.from_scene(scene)
    bump_names = bump_material_names(scene)
    shade_bounds = {}
    eye = np.asarray(cam.eye, float)
    for k in range(n_l):
        label = f"light {k}"
        if label not in dense:
            continue
        frags, cov = dense[label]
        fl, rr, cc = np.nonzero(cov > 0)
        poly = topo.frag_polygon[frags[fl]]
        val = {dt: np.asarray(jax.jit(
            lambda q, sf, pl, c_, r_, k=k, dt=dt: _shade(scene, q, sf, k, pl, c_, r_, dt))(
                par[dt], surf[dt], poly, cc + 0.5, rr + 0.5), float) for dt in dts}
        s64 = val[jnp.float64]
        # numpy: the shading point and its first-order roundoff
        nrm, off = st.normal[poly], st.offset[poly]
        ray = (F * fw[None] + (cc + 0.5 - w / 2)[:, None] * rt[None]
               - (rr + 0.5 - h / 2)[:, None] * up[None])
        cos = np.abs(np.sum(nrm * ray, 1)) / np.linalg.norm(ray, axis=1)
        tnum = off - nrm @ eye
        t = tnum / np.sum(nrm * ray, 1)
        xp = eye[None] + t[:, None] * ray
        dist_eye = np.linalg.norm(xp - eye, axis=1)
        dxp = U32 * dist_eye * ((np.abs(off) + np.abs(nrm @ eye)) / np.abs(tnum) + 2 / cos + 3)
        dxp += 2 * U32 * np.linalg.norm(eye)
        light = scene.lights[k]
        if hasattr(light, "position"):
            dl = np.linalg.norm(np.asarray(light.position) - xp, axis=1)
            e = light.intensity / dl**2
            d_w, d_e = dxp / dl + 2 * U32, 2 * dxp / dl + 2 * U32
        else:
            e = np.full(len(xp), light.irradiance)
            d_w, d_e = np.full(len(xp), 2 * U32), np.full(len(xp), 2 * U32)
        d_n = np.full(len(xp), 2 * U32)
        for m, bname in enumerate(bump_names):
            sel = st.bump[poly] == m
            if not sel.any():
                continue
            b = scene.materials[bname].bump
            hh, ww = b.table.shape
            uvv = np.einsum("nij,nj->ni", st.uv_grad[poly[sel]], xp[sel] - st.p0[poly[sel]])
            uvv += st.uv0[poly[sel]]
            cells = uvv * np.array([b.repeat[0] * ww, b.repeat[1] * hh])
            gnorm = np.linalg.norm(st.uv_grad[poly[sel]], axis=2)  # |gu|, |gv|
            dcell = gnorm * dxp[sel, None] * np.array([b.repeat[0] * ww, b.repeat[1] * hh])
            d_n[sel] = bump_bound(b, st.pu[poly[sel]], st.pv[poly[sel]], cells, dcell)
        rho = st.albedo[poly].max(axis=1)
        ks, shin = st.specular[poly], st.shininess[poly]
        d_v = 2 * dxp / dist_eye + 2 * U32
        bs = rho * (e * d_e + e * (d_w + d_n)) + ks * e * (d_e + shin * (3 * d_n + 2 * d_w + d_v))
        smax = float(np.max(np.abs(s64), initial=0.0))
        err = np.max(np.abs(val[jnp.float32] - s64), axis=1) / smax
        shade_bounds[label] = (smax, float(bs.max()))
        rows.append(_row(name, size, f"shading[{k}]", "max |δS| / max |S|", err, bs / smax,
                         _finite(val[jnp.float32]), len(err)))

    # final image
    img = {dt: np.asarray(rend[dt](par[dt]), float) for dt in dts}
    err_img = float(np.max(np.abs(img[jnp.float32] - img[jnp.float64])))
    amb_max = float(np.max(st.albedo)) * scene.ambient
    b_img = U32 * float(np.max(np.abs(img[jnp.float64])))
    for label, bc in cov_bounds.items():
        smax, bsh = shade_bounds.get(label, (max(amb_max, scene.background), U32 * amb_max))
        b_img += 4 * bc * smax + bsh
    rows.append(_row(name, size, "image", "max |δI|", err_img, b_img, _finite(img[jnp.float32]),
                     img[jnp.float64].size))

    # gradients of a fixed linear functional of the image, w.r.t. light 0 and the eye (one
    # jitted gradient of both per dtype: compiling the render's gradient dominates this script)
    wts = np.random.default_rng(0).uniform(size=img[jnp.float64].shape)

    def put(p, v):
        return eqx.tree_at(lambda q: q.camera.eye, with_light0(p, v[0]), v[1])

    g = {}
    for dt in dts:
        r, p0, wj = rend[dt], par[dt], jnp.asarray(wts, dt)
        gl, ge = jax.jit(jax.grad(lambda v, r=r, p0=p0, wj=wj: jnp.sum(wj * r(put(p0, v)))))(
            (light0(p0), p0.camera.eye))
        g[dt] = (np.asarray(gl, float), np.asarray(ge, float))
    for i, stage in enumerate(("grad_light", "grad_eye")):
        g32, g64 = g[jnp.float32][i], g[jnp.float64][i]
        rel = np.linalg.norm(g32 - g64) / np.linalg.norm(g64)
        rows.append(_row(name, size, stage, "|δg| / |g|", rel, GRAD_ALLOWANCE * U32 * max(h, w),
                         _finite(g32), 3))

    # bump normal on a uv grid of the first bump-mapped polygon
    if bump_names:
        from jaxshade.rendering.bump import bump_normal

        poly_b = int(np.nonzero(st.bump == 0)[0][0])
        b = scene.materials[bump_names[0]].bump
        g1 = (np.arange(64) + 0.37) / 64
        uv = np.stack(np.meshgrid(g1, g1, indexing="xy"), -1).reshape(-1, 2)
        nb = {}
        for dt in dts:
            nb[dt] = np.asarray(bump_normal(
                jnp.asarray(b.table, dt), jnp.asarray(uv, dt), jnp.asarray(st.normal[poly_b], dt),
                jnp.asarray(st.pu[poly_b], dt), jnp.asarray(st.pv[poly_b], dt),
                repeat=tuple(float(r) for r in b.repeat), scale=float(b.scale), mode=b.mode),
                float)
        hh, ww = b.table.shape
        cells = uv * np.array([b.repeat[0] * ww, b.repeat[1] * hh])
        bb = bump_bound(b, st.pu[poly_b][None], st.pv[poly_b][None], cells, 0.0 * cells)
        err = np.linalg.norm(nb[jnp.float32] - nb[jnp.float64], axis=1)
        rows.append(_row(name, size, "bump_normal", "max |δN'|", err, bb,
                         _finite(nb[jnp.float32]), len(err)))

    if with_fit:
        rows.append(fit_row(name, size, rows_image_bound(rows)))
    return rows


def rows_image_bound(rows: list[dict]) -> float:
    """The image-stage bound (max |δI|) of a scene's rows: the fit bound's image error."""
    return next(r["bound_at_worst"] for r in rows if r["stage"] == "image")


def fit_row(name: str, size: int, b_img: float, offset: float = 0.05,
            max_steps: int = 40) -> dict:
    """Gauss–Newton light-0 fit in float32 and float64 from the same start to the same (float64)
    target; the row reports |v32 − truth| / diagonal against the bound of the docstring, with
    the float64 error and the times in extra columns."""
    import optimistix as optx

    from jaxshade import Renderer
    from jaxshade.fitting import fit
    from jaxshade.rendering.params import scene_with_params
    from jaxshade.topology import compute_topology

    scene = resized(load_bench_scene(name), size)
    diag = scene.diagonal
    r64 = Renderer(scene, dtype=jnp.float64)
    v0 = np.asarray(light0(r64.params0), float)
    truth = v0 + offset * max(1.0, np.linalg.norm(v0)) * np.array([1.0, 0.5, 0.0])
    p_true = with_light0(r64.params0, jnp.asarray(truth))
    r_true = Renderer(scene, compute_topology(scene_with_params(scene, p_true)),
                      dtype=jnp.float64, params=p_true)
    target = np.asarray(r_true(p_true))
    sel = _light0_selection(scene)
    out = {}
    for dt, rtol in ((jnp.float64, 1e-9), (jnp.float32, 1e-5)):
        r = Renderer(scene, dtype=dt)
        model = r
        solver = optx.GaussNewton(rtol=rtol, atol=rtol)
        t0 = time.perf_counter()
        res = fit(model, r.params0, jnp.asarray(target, dt), select=sel, solver=solver,
                  max_steps=max_steps, throw=False)
        out[dt] = (np.asarray(res.value, float), res, time.perf_counter() - t0)
    # bound: ‖J⁺‖ √N × (image bound) with J from the float64 renderer at the truth
    jac = np.asarray(jax.jacfwd(lambda v: r_true(with_light0(p_true, v)).reshape(-1))(
        jnp.asarray(truth)), float)
    pinv = np.linalg.norm(np.linalg.pinv(jac), 2)
    bound = (pinv * np.sqrt(target.size) * b_img + 1e-5 * np.linalg.norm(truth)) / diag
    v32, res32, t32 = out[jnp.float32]
    v64, res64, t64 = out[jnp.float64]
    err32 = np.linalg.norm(v32 - truth) / diag
    row = _row(name, size, "fit", "|v32 − truth| / diag", err32, bound,
               _finite(v32) and res32.succeeded, 1)
    row.update(fit_err64=float(np.linalg.norm(v64 - truth) / diag),
               fit_iters32=res32.iterations, fit_iters64=res64.iterations,
               fit_s32=t32, fit_s64=t64, fit_compile_s32=res32.compile_seconds,
               fit_compile_s64=res64.compile_seconds)
    return row


def _light0_selection(scene):
    from jaxshade.fitting import select_light_direction, select_light_position

    return select_light_position(0) if hasattr(scene.lights[0], "position") else \
        select_light_direction(0)


COLUMNS = (
    ("scene", "scene", "{}"),
    ("stage", "stage", "{}"),
    ("metric", "metric", "{}"),
    ("finite", "finite", "{}"),
    ("max_err", "max err (f32 vs f64)", "{:.2e}"),
    ("bound_at_worst", "bound (C·b) at worst", "{:.2e}"),
    ("err_over_bound", "err / bound", "{:.3f}"),
    ("items", "items", "{}"),
)


def main(argv=None) -> list[dict]:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--size", type=int, default=64)
    p.add_argument("--scenes", nargs="+", default=list(DEFAULT_SCENES))
    p.add_argument("--no-fit", action="store_true", help="leave out the (slow to compile) fit")
    p.add_argument("--fit-scene", default="cube-on-floor")
    p.add_argument("--quick", action="store_true", help="cube-on-floor and demo at 24², no fit")
    p.add_argument("--out", type=Path, default=ROOT / "experiments" / "out")
    a = p.parse_args(argv)
    if a.quick:
        a.size, a.scenes, a.no_fit = 24, ["cube-on-floor", "demo"], True
    jax.config.update("jax_enable_x64", True)
    header = machine_header()
    print("\n".join(header))
    rows: list[dict] = []
    t0 = time.perf_counter()
    for name in a.scenes:
        rows += stage_table(name, a.size, with_fit=not a.no_fit and name == a.fit_scene)
        print(markdown_table([r for r in rows if r["scene"] == name], COLUMNS), flush=True)
    header.append(f"float32_stages: {a.size}², {time.perf_counter() - t0:.0f} s")
    write_csv([{k: r.get(k, "") for k in rows[-1] | rows[0]} for r in rows],
              a.out / "float32_stages.csv", header)
    md = "\n".join(["# float32 against float64, per stage", ""] + [f"- {h}" for h in header]
                   + ["", markdown_table(rows, COLUMNS)])
    (a.out / "float32_stages.md").write_text(md + "\n")
    print("\n" + markdown_table(rows, COLUMNS))
    return rows


if __name__ == "__main__":
    main()
