"""Area lights: jaxshade against Mitsuba 3, forward (error against time) and inverse (the
emitter's position), side by side in one run.

Question: (1) forward: on the penumbra scenes (``jaxshade.scene.penumbra``: ``slab``,
``frame``, ``tilted`` by default), how does a Monte Carlo render by Mitsuba 3 (``direct``
integrator, 16 … 4096 spp) approach jaxshade's exact image, and at what cost in time, against
jaxshade's own error (JAX against the numpy reference, float32 against float64)? How big is
the difference of the two image models (jaxshade shades each fragment at the pixel centre's
ray hit, Mitsuba integrates the shading over the pixel), i.e. where does Mitsuba's error stop
falling? (2) inverse: the slab scene's emitter moved by 0.3 units; how well and how fast do
jaxshade (``fit``, Levenberg–Marquardt on exact images and gradients) and Mitsuba
(``direct_projective``, Adam) recover the translation from an image, each from a target it
rendered itself; and what does jaxshade recover from a target *Mitsuba* rendered?

The task, made the same for both renderers:

- ambient, background and specular are 0 (Mitsuba has no ambient term and area lights add no
  specular term in jaxshade); albedos, geometry and the pinhole camera (eye, target, up,
  vertical fov, size) are the scene's; Mitsuba's pixel filter is a box (so its pixel is the
  pixel's average, which jaxshade's exact coverage is too);
- every scene polygon becomes triangles of one OBJ per object (constrained Delaunay in its
  plane, counter-clockwise about its normal; holes kept), a ``diffuse`` BSDF of the same
  albedo (``twosided`` around it for a two-sided polygon); the area light becomes a
  one-sided emissive mesh (``area`` emitter, radiance L, front = the ring's right-hand
  normal, which Mitsuba's face normal follows); point lights and suns (``mixed``) become
  ``point`` and ``directional`` emitters of the same intensity and irradiance;
- Mitsuba's ``diffuse`` BSDF is ρ/π and jaxshade's image model is ρ·E, so jaxshade's pixel =
  π × Mitsuba's; every Mitsuba image is multiplied by π and the factor is checked on a fully
  lit pixel (ratio printed, with its Monte Carlo standard error);
- the emitter lights the scene but the camera does not see it: Mitsuba's ``direct`` with
  ``hide_emitters`` skips area emitters along camera rays (the emitter is in view in all
  three scenes). Mitsuba 3.9.1's ``direct_projective`` does not skip them (a camera ray that
  hits the emitter stops there: a black quad), so the inverse runs a short subclass
  (``direct_projective_hidden``, below) that skips the emitter along camera rays and in the
  camera connection of its boundary samples, with the primary-visibility term off
  (``sppp = 0``: nothing the camera sees moves) and ``guiding none`` (as in
  ``peer_mitsuba.py``: the default octree guiding is far slower per gradient);
- the model difference is measured with jaxshade itself: its exact image at ``--supersample``
  × the size, box-averaged down, is the pixel-integrated image up to ~1/k² of the
  difference. Mitsuba's error against it should be its Monte Carlo noise alone: a deep
  render (``--check-spp``, 64 passes) tests that pixel by pixel, z = difference / Mitsuba's
  own standard error;
- checks beside the tables: π on a fully lit pixel and on the whole image; Mitsuba's
  derivative images with respect to the emitter's translation (forward mode) against
  jaxshade's exact Jacobian and the Jacobian of its pixel-integrated image; the stock
  ``direct_projective`` primal against the subclass's; the noise level of the cross fit
  (the linearised rms error of a least-squares fit to an image with Mitsuba's per-pixel
  noise), and that fit split into the model difference alone and the noise alone.

Setup (an experiment only; the tests and CI never need it)::

    apt-get install libllvm19                 # Debian 12: LLVM for Dr.Jit's CPU backend
    .venv/bin/pip install mitsuba             # 3.9.1 with drjit 1.5.0 when this was written
    DRJIT_LIBLLVM_PATH=/usr/lib/x86_64-linux-gnu/libLLVM-19.so \\
        .venv/bin/python experiments/peer_mitsuba_area.py [--scenes slab frame tilted] \\
        [--size 64] [--spp 16 64 256 1024 4096] [--iters 200] [--figure] [--quick]

Writes ``experiments/out/peer_mitsuba_area.csv`` (forward: one row per scene and render:
seconds, RMSE, max error, PSNR), ``peer_mitsuba_area_fit.csv`` (inverse: one row per iteration
and renderer), ``peer_mitsuba_area.md`` (machine header, tables) and ``peer_mitsuba_area.png``
(error against time, log-log, one panel per scene; the inverse's error against time); with
``--figure`` also ``docs/area-lights-penumbra.png`` (a crop of the slab's penumbra: jaxshade,
Mitsuba at 1024 spp, the difference). ``--quick``: one scene at 16², a few spp and
iterations (the smoke test, ``tests/test_experiments_peer_mitsuba_area.py``).

Last result: see ``experiments/README.md`` ("Peer comparison: area lights, Mitsuba 3").
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import os
import sys
import tempfile
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
from bench_render import machine_header  # noqa: E402  (a sibling script: its folder is on sys.path)
from peer_mitsuba import adam_translation, sensor, traced_fit, write_obj  # noqa: E402  (the point-light comparison's)

from jaxshade import Renderer, estimate_noise_sigma, render_reference  # noqa: E402
from jaxshade.scene import penumbra  # noqa: E402
from jaxshade.scene.model import (  # noqa: E402
    AreaLight,
    DirectionalLight,
    PointLight,
    Scene,
    newell_normal,
)

ROOT = Path(__file__).resolve().parent.parent
LIBLLVM = "/usr/lib/x86_64-linux-gnu/libLLVM-19.so"
SCENES = ("slab", "frame", "tilted", "grazing", "mixed")  # bumped: no bump maps in Mitsuba


# ---- the common task ------------------------------------------------------------------------
def task_scene(name: str, size: int) -> Scene:
    """The penumbra scene ``name`` at size², ambient, background and specular 0."""
    scene = getattr(penumbra, f"{name}_scene")(size)
    mats = {k: dataclasses.replace(m, specular=0.0) for k, m in scene.materials.items()}
    return dataclasses.replace(scene, materials=mats, ambient=0.0, background=0.0)


def moved_emitter(scene: Scene, offset) -> Scene:
    """``scene`` with its area light 0 translated by ``offset``."""
    lt = scene.lights[0]
    off = np.asarray(offset, dtype=np.float64)
    return scene.with_light(0, vertices=lt.vertices + off, holes=[h + off for h in lt.holes])


def offset_of(length: float) -> np.ndarray:
    """The inverse task's known translation: ``length`` along a fixed oblique direction."""
    u = np.array([0.8, 0.5, -0.3])
    return length * u / np.linalg.norm(u)


def errors(img: np.ndarray, exact: np.ndarray) -> dict:
    """RMSE, max |error| and PSNR (peak: the exact image's max) of ``img`` against ``exact``."""
    d = np.asarray(img, np.float64) - np.asarray(exact, np.float64)
    rmse = float(np.sqrt(np.mean(d**2)))
    peak = float(np.max(exact))
    return dict(rmse=rmse, max=float(np.max(np.abs(d))),
                psnr=float(20 * np.log10(peak / rmse)) if rmse > 0 else float("inf"))


# ---- jaxshade -----------------------------------------------------------------------------
def jaxshade_forward(scene: Scene, supersample: int, warm_reps: int = 5) -> dict:
    """Exact images and timings: reference, JAX float64 (set-up, first call, warm), JAX
    float32, and the pixel-integrated image (JAX at ``supersample`` × the size, averaged)."""
    out: dict = {}
    t = time.perf_counter()
    out["reference"] = render_reference(scene)
    out["t_reference"] = time.perf_counter() - t
    for key, dtype in (("f64", jnp.float64), ("f32", jnp.float32)):
        t = time.perf_counter()
        r = Renderer(scene, dtype=dtype)
        t_setup = time.perf_counter() - t
        t = time.perf_counter()
        img = np.asarray(r(r.params0), dtype=np.float64)
        t_first = time.perf_counter() - t
        warm = []
        for _ in range(warm_reps):
            t = time.perf_counter()
            jax.block_until_ready(r(r.params0))
            warm.append(time.perf_counter() - t)
        out[key] = img
        out[f"t_{key}"] = dict(setup=t_setup, first=t_first, warm=float(np.median(warm)))
    k, cam = supersample, scene.camera
    t = time.perf_counter()
    r = Renderer(scene.with_size(cam.width * k, cam.height * k))
    fine = np.asarray(r(r.params0), dtype=np.float64)
    out["t_pixel_integrated"] = time.perf_counter() - t
    out["pixel_integrated"] = fine.reshape(cam.height, k, cam.width, k, 3).mean(axis=(1, 3))
    return out


def jaxshade_fit(scene: Scene, target: np.ndarray, truth: np.ndarray,
                 noise_sigma: float | None = None) -> dict:
    """Fit light 0's translation to ``target`` from the scene's own emitter position
    (``noise_sigma``: the target's noise for the verdict; None: estimated from it)."""
    diag = scene.diagonal
    res, rows = traced_fit(Renderer(scene, dtype=jnp.float64), target,
                           lambda p: p.lights[0].translation, truth, diag,
                           noise_sigma=noise_sigma)  # fmt: skip
    value = np.asarray(res.value, dtype=np.float64)
    return dict(rows=rows, seconds=res.seconds, compile_seconds=res.compile_seconds,
                iterations=res.iterations, refreshes=res.topology_updates, verdict=res.verdict,
                error=float(np.linalg.norm(value - truth) / diag), value=value)


def noise_level(scene: Scene, sigma: np.ndarray) -> float:
    """The rms error of a least-squares fit of light 0's translation to an image with
    independent per-pixel noise of standard deviation ``sigma``, linearised at ``scene``:
    sqrt(trace((JᵀJ)⁻¹ Jᵀ diag(σ²) J (JᵀJ)⁻¹)), J the exact Jacobian (jax.jacfwd)."""
    import equinox as eqx

    r = Renderer(scene, dtype=jnp.float64)

    def image_at(t):
        return r(eqx.tree_at(lambda p: p.lights[0].translation, r.params0, t))

    jac = np.asarray(jax.jacfwd(image_at)(jnp.zeros(3)), dtype=np.float64).reshape(-1, 3)
    a = np.linalg.inv(jac.T @ jac)
    cov = a @ (jac.T * sigma.reshape(-1) ** 2) @ jac @ a
    return float(np.sqrt(np.trace(cov)))


# ---- Mitsuba 3 ----------------------------------------------------------------------------
def triangulate(rings) -> tuple[np.ndarray, np.ndarray]:
    """A planar polygon (outer ring, then holes) as triangles: vertices (V, 3) — the rings'
    own — and faces (F, 3), counter-clockwise about the outer ring's right-hand normal."""
    import shapely

    rings = [np.asarray(r, dtype=np.float64) for r in rings]
    pts = np.concatenate(rings)
    if len(rings) == 1 and len(pts) == 3:
        return pts, np.array([[0, 1, 2]])
    n = newell_normal(rings[0])
    n = n / np.linalg.norm(n)
    a = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
    a /= np.linalg.norm(a)
    b = np.cross(n, a)  # (a, b, n) right-handed: counter-clockwise in (a, b) is about n
    uv = np.stack([(pts - pts[0]) @ a, (pts - pts[0]) @ b], axis=1)
    ends = np.cumsum([len(r) for r in rings])
    poly = shapely.Polygon(uv[: ends[0]], [uv[s:e] for s, e in zip(ends[:-1], ends[1:])])
    faces = []
    for tri in shapely.get_parts(shapely.constrained_delaunay_triangles(poly)):
        corners = np.asarray(tri.exterior.coords)[:3]
        idx = [int(np.argmin(np.sum((uv - c) ** 2, axis=1))) for c in corners]
        p, q, r = uv[idx]
        if (q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0]) < 0:
            idx = [idx[0], idx[2], idx[1]]
        faces.append(idx)
    return pts, np.array(faces)


def mitsuba_scene(mi, scene: Scene, folder: Path, integrator: dict):
    """``scene`` in Mitsuba (see the module docstring); the first area light is the shape
    ``emitter`` (its ``emitter.vertex_positions`` is what the inverse moves)."""
    folder.mkdir(parents=True, exist_ok=True)
    cam = scene.camera
    d: dict = {
        "type": "scene",
        "integrator": integrator,
        "sensor": sensor(mi, cam),
    }
    for obj in scene.objects:
        mat = scene.materials[obj.material]
        if mat.bump is not None:
            raise ValueError(f"{obj.name}: bump maps are not exported to Mitsuba")
        verts, faces, base = [], [], 0
        for poly in obj.polygons:
            if poly.normals is not None:
                raise ValueError(f"{obj.name}: smooth normals are not exported to Mitsuba")
            v, f = triangulate(poly.rings)
            verts.append(v)
            faces.append(f + base)
            base += len(v)
        path = folder / f"obj_{obj.name}.obj"
        write_obj(path, np.concatenate(verts), np.concatenate(faces))
        bsdf = {"type": "diffuse",
                "reflectance": {"type": "rgb", "value": [float(x) for x in mat.albedo]}}
        if any(p.two_sided for p in obj.polygons):
            bsdf = {"type": "twosided", "bsdf": bsdf}
        d[f"obj_{obj.name}"] = {"type": "obj", "filename": str(path), "face_normals": True,
                                "bsdf": bsdf}
    n_area = 0
    for k, lt in enumerate(scene.lights):
        if isinstance(lt, AreaLight):
            v, f = triangulate(lt.rings)
            sides = [("", f)] + ([("_back", f[:, ::-1])] if lt.two_sided else [])
            for suffix, faces_k in sides:
                name = ("emitter" if n_area == 0 else f"emitter{k}") + suffix
                write_obj(folder / f"{name}.obj", v, faces_k)
                d[name] = {"type": "obj", "filename": str(folder / f"{name}.obj"),
                           "face_normals": True,
                           "emitter": {"type": "area", "radiance": {
                               "type": "rgb", "value": [float(lt.radiance)] * 3}}}
            n_area += 1
        elif isinstance(lt, PointLight):
            d[f"light{k}"] = {"type": "point", "position": [float(x) for x in lt.position],
                              "intensity": {"type": "rgb", "value": [float(lt.intensity)] * 3}}
        elif isinstance(lt, DirectionalLight):
            d[f"light{k}"] = {"type": "directional",
                              "direction": [float(x) for x in lt.direction],
                              "irradiance": {"type": "rgb",
                                             "value": [float(lt.irradiance)] * 3}}
    return mi.load_dict(d)


_REGISTERED = False


def register_hidden_projective(mi, dr) -> None:
    """Register ``direct_projective_hidden``: Mitsuba's ``direct_projective`` whose camera
    rays skip area emitters (as its ``direct`` and ``prb`` do under ``hide_emitters``), also
    in the sensor connection of the boundary (indirect-visibility) samples. One emitter per
    scene is assumed in that connection. Use it with ``sppp = 0``: with the emitter unseen,
    nothing the camera sees has a moving silhouette."""
    global _REGISTERED
    if _REGISTERED:
        return
    from mitsuba.ad.integrators.direct_projective import DirectProjectiveIntegrator

    class HiddenEmitterDirectProjective(DirectProjectiveIntegrator):
        def sample(self, mode, scene, sampler, ray, depth, δL, state_in, active,
                   project=False, si_shade=None, **kwargs):
            if si_shade is None:  # a camera ray: its first hit that is not an area emitter
                with dr.suspend_grad():
                    si = scene.ray_intersect(ray, ray_flags=mi.RayFlags.All, coherent=True,
                                             active=active)
                    skip = active & si.is_valid() & si.shape.is_emitter()
                    ray_skip = si.spawn_ray(ray.d)
                    pi = self.skip_area_emitters(scene, ray_skip, True, skip)
                    si[skip] = pi.compute_surface_interaction(ray_skip, mi.RayFlags.All, skip)
                si_shade = si
            return super().sample(mode, scene, sampler, ray, depth, δL, state_in, active,
                                  project, si_shade, **kwargs)

        def sample_importance(self, scene, sensor, ss, max_depth, sampler, wavelengths,
                              active_):
            # the shading point behind the boundary sample, seen from the sensor
            active = mi.Mask(active_)
            back = mi.SilhouetteSample3f(ss)
            back.d = -back.d
            si = scene.ray_intersect(back.spawn_ray(wavelengths), ray_flags=mi.RayFlags.All,
                                     coherent=False, active=active)
            active &= si.is_valid()
            it = dr.zeros(mi.Interaction3f)
            it.p = si.p
            ds, weight = sensor.sample_direction(it, sampler.next_2d(active), active)
            active &= ds.pdf != 0
            # its line of sight, through an area emitter if one is in the way
            to_cam = si.spawn_ray_to(ds.p)
            pi = scene.ray_intersect_preliminary(to_cam, coherent=False, active=active)
            through = active & pi.is_valid() & pi.shape.is_emitter()
            si_em = pi.compute_surface_interaction(to_cam, mi.RayFlags.Minimal, through)
            blocked = (pi.is_valid() & ~through) | (
                through & scene.ray_test(si_em.spawn_ray_to(ds.p), through))
            active &= ~blocked
            ctx = mi.BSDFContext(mi.TransportMode.Importance)
            value = si.bsdf().eval(ctx, si, si.to_local(ds.d), active)
            active &= dr.max(value) != 0
            return value * weight, ds.uv, mi.UInt32(2), active

    mi.register_integrator("direct_projective_hidden",
                           lambda props: HiddenEmitterDirectProjective(props))
    _REGISTERED = True


def mitsuba_render(mi, msc, spp: int, seed: int = 0, chunk: int = 256) -> tuple:
    """π × the mean of ``spp`` samples per pixel, rendered in passes of ≤ ``chunk`` spp (one
    wavefront of 4096 spp would not fit in memory); and the per-pixel standard error of that
    mean from the passes' spread (None for one pass)."""
    passes, weights, done = [], [], 0
    while done < spp:
        s = min(chunk, spp - done)
        img = mi.render(msc, spp=s, seed=(seed * 1_000_003 + done) % 2**32)
        passes.append(np.pi * np.array(img, dtype=np.float64))
        weights.append(s)
        done += s
    w = np.array(weights, dtype=np.float64)[:, None, None, None]
    stack = np.stack(passes)
    mean = (stack * w).sum(axis=0) / spp
    if len(passes) < 2:
        return mean, None
    var_pass = ((stack - mean) ** 2 * w).sum(axis=0) / (len(passes) - 1)  # ≈ σ²/s · s
    return mean, np.sqrt(var_pass / spp)


def fully_lit_pixel(exact: np.ndarray, integrated: np.ndarray) -> tuple[int, int, float]:
    """A pixel fully on one lit surface, away from edges and penumbrae: among the pixels at
    least half as bright as the brightest, the one whose pixel-centre and pixel-integrated
    values differ least (relative); and that difference."""
    bright = exact.mean(axis=2)
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = np.where(exact > 0, np.abs(exact - integrated) / exact, np.inf).max(axis=2)
    rel[bright < 0.5 * bright.max()] = np.inf
    i, j = np.unravel_index(np.argmin(rel), rel.shape)
    return int(i), int(j), float(rel[i, j])


def pi_check(exact, integrated, mitsuba, stderr) -> dict:
    """jaxshade / (Mitsuba / π) on a fully lit pixel and summed over the image (both against
    the pixel-integrated image, so the image-model difference is out), with standard
    errors; each ratio should be π."""
    i, j, rel = fully_lit_pixel(exact, integrated)
    m, se = mitsuba[i, j].mean(), stderr[i, j].mean() if stderr is not None else np.nan
    whole, whole_se = mitsuba.sum(), np.sqrt(np.sum(stderr**2)) if stderr is not None else 0
    return dict(pixel=(i, j), rel=rel, jaxshade=float(integrated[i, j].mean()),
                mitsuba=float(m), ratio=float(np.pi * integrated[i, j].mean() / m),
                ratio_se=float(np.pi * integrated[i, j].mean() * se / m**2),
                whole=float(np.pi * integrated.sum() / whole),
                whole_se=float(np.pi * integrated.sum() * whole_se / whole**2))


def mitsuba_forward(mi, scene: Scene, spps, chunk: int, tmp: Path) -> dict:
    """Mitsuba's ``direct`` (hide_emitters) at each spp: images and seconds."""
    t = time.perf_counter()
    msc = mitsuba_scene(mi, scene, tmp, {"type": "direct", "hide_emitters": True})
    t_load = time.perf_counter() - t
    t = time.perf_counter()
    mitsuba_render(mi, msc, min(spps), seed=999, chunk=chunk)
    t_first = time.perf_counter() - t
    runs = []
    for i, spp in enumerate(spps):
        t = time.perf_counter()
        img, se = mitsuba_render(mi, msc, spp, seed=i + 1, chunk=chunk)
        runs.append(dict(spp=spp, seconds=time.perf_counter() - t, image=img, stderr=se))
    return dict(load=t_load, first=t_first, runs=runs, scene=msc)


def mitsuba_fit(mi, dr, scene: Scene, truth: np.ndarray, *, iters: int, spp: int,
                target_spp: int, lr: float, lr_final: float, guiding: str, tmp: Path) -> dict:
    """Adam on the emitter mesh's translation through ``direct_projective_hidden``, against
    a ``target_spp`` render of the moved scene by Mitsuba's ``direct``."""
    register_hidden_projective(mi, dr)
    t = time.perf_counter()
    m_truth = mitsuba_scene(mi, moved_emitter(scene, truth), tmp / "truth",
                            {"type": "direct", "hide_emitters": True})
    target = mi.TensorXf(np.array(mi.render(m_truth, spp=target_spp, seed=4242)))
    msc = mitsuba_scene(mi, scene, tmp / "fit", {
        "type": "direct_projective_hidden", "hide_emitters": True, "guiding": guiding,
        "sppp": 0})
    t_target = time.perf_counter() - t
    adam = adam_translation(mi, dr, msc, "emitter.vertex_positions", target, start=np.zeros(3),
                           truth=truth, diag=scene.diagonal, iters=iters, spp=spp, lr=lr,
                           lr_final=lr_final, report_every=20)  # fmt: skip
    errs = [r["error"] for r in adam["rows"]][-50:]
    return dict(adam, target_seconds=t_target,
                tail=(float(np.min(errs)), float(np.max(errs))) if errs else None)


def gradient_check(mi, dr, scene: Scene, spp: int, supersample: int, tmp: Path) -> dict:
    """Mitsuba's derivative image with respect to each component of the emitter's
    translation (forward mode through ``direct_projective_hidden``, two seeds) against
    jaxshade's exact Jacobian, and against the Jacobian of jaxshade's pixel-integrated image
    (at ``supersample`` × the size, box-averaged); and, primal, what Mitsuba's stock
    ``direct_projective`` renders (it stops camera rays at the emitter) against
    ``direct_projective_hidden``."""
    import equinox as eqx

    register_hidden_projective(mi, dr)

    def jacobian(sc):
        r = Renderer(sc, dtype=jnp.float64)

        def image_at(t):
            return r(eqx.tree_at(lambda p: p.lights[0].translation, r.params0, t))

        return r, np.asarray(jax.jacfwd(image_at)(jnp.zeros(3)), dtype=np.float64)

    t = time.perf_counter()
    r, jac = jacobian(scene)  # (H, W, 3, 3)
    t_jax = time.perf_counter() - t
    k, cam = supersample, scene.camera
    _, fine = jacobian(scene.with_size(cam.width * k, cam.height * k))
    jac_int = fine.reshape(cam.height, k, cam.width, k, 3, 3).mean(axis=(1, 3))
    integrators = {name: {"type": name, "hide_emitters": True, "guiding": "none", "sppp": 0}
                   for name in ("direct_projective_hidden", "direct_projective")}
    msc = mitsuba_scene(mi, scene, tmp / "grad", integrators["direct_projective_hidden"])
    params = mi.traverse(msc)
    key = "emitter.vertex_positions"
    v0 = dr.unravel(mi.Point3f, params[key])
    rows = []
    t = time.perf_counter()
    for axis in range(3):
        grads = []
        for seed in (11, 12):
            x = mi.Float(0.0)
            dr.enable_grad(x)
            tv = [mi.Float(0.0), mi.Float(0.0), mi.Float(0.0)]
            tv[axis] = x
            params[key] = dr.ravel(mi.Transform4f().translate(mi.Vector3f(*tv)) @ v0)
            params.update()
            img = mi.render(msc, params, spp=spp, seed=seed)
            dr.forward(x)
            grads.append(np.pi * np.array(dr.grad(img), dtype=np.float64))
        j, ji = jac[..., axis], jac_int[..., axis]
        mean = 0.5 * (grads[0] + grads[1])

        def rms(x):
            return float(np.sqrt(np.mean(x**2)))

        rows.append(dict(axis="xyz"[axis], jac_rms=rms(j), diff_rms=rms(mean - j),
                         diff_int_rms=rms(mean - ji), model_rms=rms(ji - j),
                         noise_rms=rms(grads[0] - grads[1]) / 2,
                         sum_ratio=float(mean.sum() / ji.sum())))
    params[key] = dr.ravel(v0)
    params.update()
    t_mitsuba = time.perf_counter() - t
    exact = np.asarray(r(r.params0), dtype=np.float64)
    primal = {}
    for name, integrator in integrators.items():
        m = mitsuba_scene(mi, scene, tmp / f"primal_{name}", integrator)
        primal[name] = errors(mitsuba_render(mi, m, 256, seed=21)[0], exact)
    return dict(rows=rows, spp=spp, k=k, t_jax=t_jax, t_mitsuba=t_mitsuba, primal=primal)


# ---- the figure ------------------------------------------------------------------------
def draw_figure(mi, size: int, spp: int, chunk: int, path: Path, tmp: Path) -> dict:
    """A crop of the slab's penumbra: jaxshade's exact image, Mitsuba's at ``spp``, and the
    difference (``docs/area-lights-penumbra.png``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scene = task_scene("slab", size)
    r = Renderer(scene)
    ours = np.asarray(r(r.params0), dtype=np.float64)
    msc = mitsuba_scene(mi, scene, tmp / "figure", {"type": "direct", "hide_emitters": True})
    t = time.perf_counter()
    theirs, _ = mitsuba_render(mi, msc, spp, seed=77, chunk=chunk)
    t_mitsuba = time.perf_counter() - t
    # the crop: around the floor's shadow of the slab (rows/columns as fractions of the size)
    r0, r1, c0, c1 = (int(round(f * size)) for f in (0.40, 0.72, 0.26, 0.74))
    a, b = ours[r0:r1, c0:c1], theirs[r0:r1, c0:c1]
    peak = float(ours.max())

    def show(img):
        return np.clip(img / peak, 0.0, 1.0) ** (1 / 2.2)

    diff = (b - a).mean(axis=2)
    lim = float(np.percentile(np.abs(diff), 99.5)) or 1e-3
    fig, ax = plt.subplots(1, 3, figsize=(10.5, 3.9))
    ax[0].imshow(show(a), interpolation="nearest")
    ax[0].set_title("jaxshade (exact)")
    ax[1].imshow(show(b), interpolation="nearest")
    ax[1].set_title(f"Mitsuba 3, direct, {spp} spp (× π)")
    im = ax[2].imshow(diff, cmap="RdBu_r", vmin=-lim, vmax=lim, interpolation="nearest")
    ax[2].set_title("Mitsuba − jaxshade (RGB mean)")
    fig.colorbar(im, ax=ax[2], fraction=0.046, pad=0.04)
    for x in ax:
        x.set_xticks([])
        x.set_yticks([])
    fig.suptitle(f"slab scene, {size}² (crop), linear values shown as (v / max)^(1/2.2)",
                 fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    e = errors(theirs, ours)
    print(f"figure: {path} ({size}², Mitsuba {spp} spp in {t_mitsuba:.1f} s, "
          f"RMSE {e['rmse']:.2e}, crop rows {r0}:{r1}, columns {c0}:{c1})", flush=True)
    return dict(seconds=t_mitsuba, **e)


# ---- the run --------------------------------------------------------------------------------
def jaxshade_provenance() -> str:
    """Which jaxshade ran: its folder, the repository's commit, uncommitted changes."""
    import subprocess

    import jaxshade

    src = Path(jaxshade.__file__).resolve().parent

    def git(*args):
        try:
            return subprocess.run(["git", "-C", str(ROOT), *args], capture_output=True,
                                  text=True, timeout=30).stdout.strip()
        except (OSError, subprocess.SubprocessError):
            return ""

    rev = git("rev-parse", "--short", "HEAD") or "unknown"
    if src != ROOT / "jaxshade":
        return f"jaxshade: imported from {src} (not this repository's, at {rev})"
    dirty = git("status", "--porcelain", "--", "jaxshade")
    return f"jaxshade: this repository at {rev}" + (
        " with uncommitted changes in jaxshade/" if dirty else "")


def parse(argv):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", nargs="+", default=["slab", "frame", "tilted"], choices=SCENES)
    ap.add_argument("--size", type=int, default=64)
    ap.add_argument("--spp", type=int, nargs="+", default=[16, 64, 256, 1024, 4096])
    ap.add_argument("--chunk", type=int, default=256, help="Mitsuba spp per render pass")
    ap.add_argument("--check-spp", type=int, default=65536,
                    help="the deep render that tests Mitsuba − pixel-integrated against "
                         "Mitsuba's own noise (0: none)")
    ap.add_argument("--supersample", type=int, default=8,
                    help="k: the pixel-integrated image is jaxshade's at k × the size, averaged")
    ap.add_argument("--grad-supersample", type=int, default=4,
                    help="k of the pixel-integrated Jacobian in the gradient check")
    ap.add_argument("--offset", type=float, default=0.3, help="the emitter's move (units)")
    ap.add_argument("--iters", type=int, default=200, help="Mitsuba Adam iterations")
    ap.add_argument("--fit-spp", type=int, nargs="+", default=[16, 64],
                    help="Mitsuba spp per gradient (one fit per value)")
    ap.add_argument("--target-spp", type=int, default=512, help="Mitsuba's own target")
    ap.add_argument("--cross-spp", type=int, default=1024,
                    help="the Mitsuba target that jaxshade fits")
    ap.add_argument("--lr", type=float, default=0.02, help="Mitsuba's first Adam step")
    ap.add_argument("--lr-final", type=float, default=0.002, help="Mitsuba's last Adam step")
    ap.add_argument("--guiding", default="none", choices=("octree", "grid", "none"),
                    help="direct_projective's guiding of the discontinuity sampling")
    ap.add_argument("--no-inverse", action="store_true", help="the forward part only")
    ap.add_argument("--figure", action="store_true",
                    help="also draw docs/area-lights-penumbra.png")
    ap.add_argument("--figure-size", type=int, default=160)
    ap.add_argument("--figure-spp", type=int, default=1024)
    ap.add_argument("--figure-out", default=str(ROOT / "docs" / "area-lights-penumbra.png"))
    ap.add_argument("--quick", action="store_true",
                    help="tiny: slab at 16², spp 16 64, 5 Adam steps (the smoke test)")
    ap.add_argument("--out", default=str(ROOT / "experiments" / "out"))
    a = ap.parse_args(argv)
    if a.quick:
        a.scenes, a.size, a.spp, a.supersample = ["slab"], 16, [16, 64], 2
        a.grad_supersample, a.check_spp = 2, 1024
        a.iters, a.fit_spp, a.target_spp, a.cross_spp = 5, [4], 64, 64
    return a


def main(argv=None) -> int:
    a = parse(argv)
    if "DRJIT_LIBLLVM_PATH" not in os.environ and Path(LIBLLVM).exists():
        os.environ["DRJIT_LIBLLVM_PATH"] = LIBLLVM
    import drjit as dr
    import mitsuba as mi

    mi.set_variant("llvm_ad_rgb")
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    header = machine_header()
    header.append(f"peer: mitsuba {mi.__version__}, drjit {dr.__version__}, llvm_ad_rgb")
    header.append(jaxshade_provenance())
    print("\n".join(header), flush=True)
    t_run = time.perf_counter()
    tmp_dir = tempfile.TemporaryDirectory()
    tmp = Path(tmp_dir.name)

    # ---- 1. forward -------------------------------------------------------------------------
    fwd_rows, fwd_md, plots, checks = [], [], {}, []
    for name in a.scenes:
        t_scene = time.perf_counter()
        scene = task_scene(name, a.size)
        ours = jaxshade_forward(scene, a.supersample)
        exact, integ = ours["f64"], ours["pixel_integrated"]
        model = errors(integ, exact)
        mf = mitsuba_forward(mi, scene, a.spp, a.chunk, tmp / name)
        rows = [
            dict(scene=name, renderer="jaxshade reference (numpy)", spp="", seconds=ours[
                "t_reference"], **errors(ours["reference"], exact), rmse_vs_integrated=""),
            dict(scene=name, renderer="jaxshade JAX float64, warm", spp="",
                 seconds=ours["t_f64"]["warm"], **errors(exact, ours["reference"]),
                 rmse_vs_integrated=""),
            dict(scene=name, renderer="jaxshade JAX float32, warm", spp="",
                 seconds=ours["t_f32"]["warm"], **errors(ours["f32"], exact),
                 rmse_vs_integrated=""),
            dict(scene=name, renderer=f"jaxshade pixel-integrated ({a.supersample}x)", spp="",
                 seconds=ours["t_pixel_integrated"], **model, rmse_vs_integrated=0.0),
        ]
        for run in mf["runs"]:
            rows.append(dict(scene=name, renderer="mitsuba direct", spp=run["spp"],
                             seconds=run["seconds"], **errors(run["image"], exact),
                             rmse_vs_integrated=errors(run["image"], integ)["rmse"]))
        fwd_rows += rows
        # is what is left after the model difference Mitsuba's noise? (a deep render, its
        # per-pixel standard error from 64 passes: z = (Mitsuba − pixel-integrated) / σ)
        best = mf["runs"][-1]
        if a.check_spp:
            t = time.perf_counter()
            img, se = mitsuba_render(mi, mf["scene"], a.check_spp, seed=8080,
                                     chunk=max(1, a.check_spp // 64))
            best = dict(spp=a.check_spp, seconds=time.perf_counter() - t, image=img, stderr=se)
            rows.append(dict(scene=name, renderer="mitsuba direct (check)", spp=a.check_spp,
                             seconds=best["seconds"], **errors(img, exact),
                             rmse_vs_integrated=errors(img, integ)["rmse"]))
            fwd_rows.append(rows[-1])
            noisy = se > 0
            z = (img - integ)[noisy] / se[noisy]
            # where every sample agreed (σ = 0: Mitsuba saw one constant value, e.g. no
            # light at all), any difference is not noise
            flat = ~noisy & (np.abs(img - integ) > 1e-9 * float(exact.max()))
            checks.append(
                f"{name}, {a.check_spp} spp ({best['seconds']:.1f} s): RMSE against the "
                f"pixel-integrated image {errors(img, integ)['rmse']:.2e}, Mitsuba's own "
                f"standard error (rms over pixels) {np.sqrt(np.mean(se**2)):.2e}; over the "
                f"{z.size} values with σ > 0, z = difference / σ: rms {np.sqrt(np.mean(z**2)):.3f}"
                f", max |z| {np.abs(z).max():.2f}, {int(np.sum(np.abs(z) > 4))} beyond 4; "
                f"values with σ = 0 but a difference: {int(flat.sum())}"
                + (f" (largest {np.abs(img - integ)[flat].max():.2e})" if flat.any() else ""))
            print(checks[-1], flush=True)
        # π on a fully lit pixel and on the whole image, at the most samples
        pc = pi_check(exact, integ, best["image"], best["stderr"])
        checks.append(
            f"{name}, {best['spp']} spp: fully lit pixel (row {pc['pixel'][0]}, column "
            f"{pc['pixel'][1]}; pixel-centre and pixel-integrated values {pc['rel']:.0e} "
            f"apart): jaxshade {pc['jaxshade']:.5f}, Mitsuba × π {pc['mitsuba']:.5f}: "
            f"jaxshade / Mitsuba = π × {pc['ratio'] / np.pi:.5f} ± {pc['ratio_se'] / np.pi:.5f}"
            f"; summed over the image: π × {pc['whole'] / np.pi:.5f} ± "
            f"{pc['whole_se'] / np.pi:.5f}")
        print(checks[-1], flush=True)
        t64 = ours["t_f64"]
        fwd_md += [
            f"**{name}** ({a.size}², peak {exact.max():.3f}; jaxshade JAX float64: set-up "
            f"{t64['setup']:.2f} s, first call {t64['first']:.2f} s, warm {t64['warm']:.4f} s; "
            f"float32 first call {ours['t_f32']['first']:.2f} s; Mitsuba scene load "
            f"{mf['load']:.2f} s, first render ({min(a.spp)} spp, JIT) {mf['first']:.2f} s; "
            f"this scene {time.perf_counter() - t_scene:.0f} s in all)", "",
            "| render | spp | seconds | RMSE vs exact | max error | PSNR dB | RMSE vs "
            "pixel-integrated |", "| --- | ---: | ---: | ---: | ---: | ---: | ---: |",
            *[f"| {r['renderer']} | {r['spp']} | {r['seconds']:.4g} | {r['rmse']:.2e} | "
              f"{r['max']:.2e} | {r['psnr']:.1f} | "
              + (f"{r['rmse_vs_integrated']:.2e}" if r["rmse_vs_integrated"] != "" else "")
              + " |" for r in rows], ""]
        plots[name] = dict(rows=rows, model=model["rmse"],
                           first=(t64["first"], ours["t_f32"]["first"]))
        print("\n".join(fwd_md[-len(rows) - 4:]), flush=True)

    with open(out / "peer_mitsuba_area.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=["scene", "renderer", "spp", "seconds", "rmse", "max",
                                          "psnr", "rmse_vs_integrated"])
        w.writeheader()
        w.writerows(fwd_rows)

    # ---- 2. inverse -------------------------------------------------------------------------
    inv_md, fits, mts = [], {}, {}
    if not a.no_inverse:
        scene = task_scene("slab", a.size)
        truth = offset_of(a.offset)
        moved = moved_emitter(scene, truth)
        diag = scene.diagonal
        print(f"inverse: slab, offset {truth} (|offset| {a.offset}, {a.offset / diag:.3f} x "
              f"diagonal {diag:.3f})", flush=True)
        rt = Renderer(moved)
        exact_t = np.asarray(rt(rt.params0), dtype=np.float64)
        fits["jaxshade"] = jaxshade_fit(scene, exact_t, truth)
        js_ = fits["jaxshade"]
        print(f"jaxshade: error {js_['error']:.2e} x diag, {js_['iterations']} iterations, "
              f"{js_['seconds']:.1f} s ({js_['compile_seconds']:.1f} s compiling)", flush=True)
        mts = {spp: mitsuba_fit(mi, dr, scene, truth, iters=a.iters, spp=spp,
                                target_spp=a.target_spp, lr=a.lr, lr_final=a.lr_final,
                                guiding=a.guiding, tmp=tmp / f"inverse{spp}")
               for spp in a.fit_spp}
        # across renderers: jaxshade fits Mitsuba's render of the moved scene ...
        msc_t = mitsuba_scene(mi, moved, tmp / "cross", {"type": "direct",
                                                         "hide_emitters": True})
        t = time.perf_counter()
        cross_target, cross_se = mitsuba_render(mi, msc_t, a.cross_spp, seed=31337,
                                                chunk=max(1, a.cross_spp // 16))
        t_cross = time.perf_counter() - t
        sig = float(np.sqrt(np.mean(cross_se**2)))
        fits["cross"] = jaxshade_fit(scene, cross_target, truth, noise_sigma=sig)
        # ... and, to split that error: the pixel-integrated image alone (the model
        # difference, no noise), and the exact image plus Gaussian noise of Mitsuba's
        # per-pixel standard error (the noise alone, no model difference)
        k = a.supersample
        rk = Renderer(moved.with_size(a.size * k))
        fine = np.asarray(rk(rk.params0), dtype=np.float64)
        integ_t = fine.reshape(a.size, k, a.size, k, 3).mean(axis=(1, 3))
        fits["model only"] = jaxshade_fit(scene, integ_t, truth)
        rng = np.random.default_rng(7)
        fits["noise only"] = jaxshade_fit(scene, exact_t + rng.normal(size=exact_t.shape)
                                          * cross_se, truth, noise_sigma=sig)
        expected = noise_level(moved, cross_se) / diag
        print(f"expected error from the noise of Mitsuba's {a.cross_spp}-spp target "
              f"(linearised): {expected:.2e} x diag", flush=True)
        for key in ("cross", "model only", "noise only"):
            print(f"jaxshade on {key}: error {fits[key]['error']:.2e} x diag "
                  f"({fits[key]['iterations']} iterations, {fits[key]['seconds']:.1f} s)",
                  flush=True)
        gc = gradient_check(mi, dr, scene, 256, a.grad_supersample, tmp)
        mt = mts[a.fit_spp[0]]
        sig_est = estimate_noise_sigma(cross_target)
        inv_md = [
            f"Task: slab, {a.size}², emitter moved by {a.offset} units "
            f"({np.round(truth, 4).tolist()}, {a.offset / diag:.3f} × the diagonal "
            f"{diag:.3f}), recovered from the start (the scene's emitter).", "",
            "| renderer | target | method | iterations | wall s | of it: compile (jaxshade) "
            "/ first iteration (Mitsuba) | final error / diag |",
            "| --- | --- | --- | ---: | ---: | ---: | ---: |",
            f"| jaxshade | its own, exact | LM, analytic Jacobian, {js_['refreshes']} topology "
            f"refreshes | {js_['iterations']} | {js_['seconds']:.1f} | "
            f"{js_['compile_seconds']:.1f} | {js_['error']:.1e} |",
            *[f"| Mitsuba 3 | its own, direct {a.target_spp} spp | direct_projective_hidden "
              f"(guiding {a.guiding}), {spp} spp/gradient, Adam {a.lr}→{a.lr_final} | "
              f"{a.iters} | {m['seconds']:.1f} | {m['first_seconds']:.1f} | "
              f"{m['error']:.1e} (last 50: {m['tail'][0]:.1e}–{m['tail'][1]:.1e}) |"
              for spp, m in mts.items() if m["tail"]],
            *[f"| jaxshade | {label} | LM (verdict: {fits[key]['verdict']}) | "
              f"{fits[key]['iterations']} | "
              f"{fits[key]['seconds']:.1f} | {fits[key]['compile_seconds']:.1f} | "
              f"{fits[key]['error']:.1e} |" for key, label in (
                  ("cross", f"Mitsuba direct {a.cross_spp} spp × π (rendered in "
                            f"{t_cross:.1f} s; per-pixel σ rms {sig:.1e})"),
                  ("model only", f"jaxshade pixel-integrated ({k}×): the model difference "
                                 "alone"),
                  ("noise only", "jaxshade exact + Gaussian noise of that σ per pixel: the "
                                 "noise alone"))],
            "", f"The verdicts of the two noisy fits are given the noise σ = {sig:.2e} (rms of "
            f"Mitsuba's per-pixel standard error); jaxshade's own estimate from the target "
            f"(Immerkær, median) is {sig_est:.2e}: most pixels (the black background, the "
            "flat floor) are almost noise-free, so the median sees little of the noise.",
            "", f"The noise level: a least-squares fit to an image with Mitsuba's per-pixel "
            f"noise at {a.cross_spp} spp errs by {expected:.1e} × the diagonal (rms, "
            "linearised at the truth with jaxshade's exact Jacobian).", "",
            f"Mitsuba's target and scene set-up took {mt['target_seconds']:.1f} s.", "",
            f"Gradient check at the start (derivative images of the slab with respect to the "
            f"emitter's translation: jaxshade's exact Jacobian by jax.jacfwd, Mitsuba "
            f"direct_projective_hidden forward mode, "
            f"{gc['spp']} spp, two seeds, {gc['t_mitsuba']:.1f} s for all six):", "",
            "| axis | rms of jaxshade's dI/dt | rms(Mitsuba − jaxshade) | rms(Mitsuba − "
            f"jaxshade pixel-integrated, {gc['k']}×) | rms(pixel-integrated − exact): the model "
            "difference | Mitsuba's noise (rms of seed difference / 2) | sum Mitsuba / sum "
            "pixel-integrated |", "| --- | ---: | ---: | ---: | ---: | ---: | ---: |",
            *[f"| {g['axis']} | {g['jac_rms']:.3e} | {g['diff_rms']:.3e} | "
              f"{g['diff_int_rms']:.3e} | {g['model_rms']:.3e} | {g['noise_rms']:.3e} | "
              f"{g['sum_ratio']:.4f} |" for g in gc["rows"]], "",
            "Primal at the start, 256 spp, RMSE against jaxshade's exact image: "
            + "; ".join(f"{k} {v['rmse']:.2e} (max {v['max']:.2e})"
                        for k, v in gc["primal"].items())
            + " (the stock integrator stops camera rays at the emitter)."]
        print("\n".join(inv_md), flush=True)
        with open(out / "peer_mitsuba_area_fit.csv", "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=["renderer", "iteration", "seconds", "error"])
            w.writeheader()
            w.writerows(fits["jaxshade"]["rows"])
            for m in mts.values():
                w.writerows(m["rows"])
            for key in ("cross", "model only", "noise only"):
                w.writerows([dict(r, renderer=f"jaxshade on {key}") for r in fits[key]["rows"]])

    # ---- 3. figure ----------------------------------------------------------------------------
    fig_line = []
    if a.figure:
        fig = draw_figure(mi, a.figure_size, a.figure_spp, a.chunk, Path(a.figure_out), tmp)
        fig_line = [f"Figure: `{Path(a.figure_out).name}`, slab at {a.figure_size}², Mitsuba "
                    f"{a.figure_spp} spp in {fig['seconds']:.1f} s (RMSE {fig['rmse']:.2e}, "
                    f"max {fig['max']:.2e} against jaxshade's exact image).", ""]

    md = ["# Peer comparison: area lights, jaxshade vs Mitsuba 3", "",
          *[f"- {h}" for h in header], "", "## Forward: error against time", "",
          "Mitsuba images × π; 'RMSE vs exact' is against jaxshade's exact JAX float64 image "
          "(the reference row: against it too; the JAX float64 row: against the reference); "
          "'pixel-integrated' is jaxshade's exact image at "
          f"{a.supersample}× the size, box-averaged: its RMSE against the exact image is the "
          "image-model difference (shading at the pixel centre against over the pixel), the "
          "floor of Mitsuba's error.", "", *fwd_md, *[f"- {c}" for c in checks], ""]
    if inv_md:
        md += ["## Inverse: the emitter's position", "", *inv_md, ""]
    md += fig_line + [f"Whole run: {time.perf_counter() - t_run:.0f} s."]
    (out / "peer_mitsuba_area.md").write_text("\n".join(md) + "\n")

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(plots) + (1 if fits else 0)
    fig, axes = plt.subplots(1, n, figsize=(4.6 * n, 4.0), squeeze=False)
    for ax, (name, p) in zip(axes[0], plots.items()):
        ms = [r for r in p["rows"] if r["renderer"].startswith("mitsuba direct")]
        ax.loglog([r["seconds"] for r in ms], [r["rmse"] for r in ms], "o-",
                  label="Mitsuba direct vs exact")
        ax.loglog([r["seconds"] for r in ms], [r["rmse_vs_integrated"] for r in ms], "s--",
                  label="Mitsuba vs pixel-integrated")
        for r, mk in zip(p["rows"][1:3], ("D", "^")):
            ax.loglog([r["seconds"]], [max(r["rmse"], 1e-17)], mk, ms=8,
                      label=r["renderer"].replace("jaxshade ", "jaxshade: ") + " (RMSE)")
        ax.axhline(p["model"], color="grey", ls=":", label="image-model difference")
        ax.set_title(f"{name}, {a.size}²")
        ax.set_xlabel("render seconds")
        ax.set_ylabel("RMSE")
        ax.legend(fontsize=7)
    if fits:
        ax = axes[0][-1]
        curves = [("jaxshade (LM, exact)", fits["jaxshade"]["rows"])] + [
            (f"Mitsuba (Adam, {spp} spp)", m["rows"]) for spp, m in mts.items()] + [
            ("jaxshade on Mitsuba's target", fits["cross"]["rows"])]
        for label, rs in curves:
            ax.loglog([r["seconds"] for r in rs], [max(r["error"], 1e-17) for r in rs],
                      "o-", ms=3, label=label)
        ax.set_title("inverse: slab emitter position")
        ax.set_xlabel("wall seconds since the fit started")
        ax.set_ylabel("position error / diagonal")
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "peer_mitsuba_area.png", dpi=110)
    plt.close(fig)
    tmp_dir.cleanup()
    print(f"wrote {out / 'peer_mitsuba_area.md'}, .csv, _fit.csv, .png "
          f"({time.perf_counter() - t_run:.0f} s)", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
