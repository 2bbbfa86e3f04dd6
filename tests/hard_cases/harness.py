"""``check_case``: run one hard-case scene through every stage of the pipeline and check it.

A :class:`Case` is a named scene builder plus what the scene is expected to do. ``check_case``
checks, in order (``README.md`` in this folder has the why of every tolerance):

(a) **topology**: the exact clipper's fragments agree with an independent ray-casting oracle
    at random points (``jaxshade.testing.visibility_oracle.oracle_check``), lit areas lie in
    [0, polygon area], the vertices recomputed from their plane labels agree with the clipper's
    snapped ones, and the
    case's own closed-form invariants hold (``Case.invariants``);
(b) **values**: the float64 JAX image equals ``render_reference`` to ``VALUE_ATOL`` per pixel;
(c) **float32**: the float32 JAX image is finite and within ``Case.f32_atol`` of float64 —
    or, for a case whose coordinates float32 cannot resolve (``f32="spacing-bound"``), within
    the bound :func:`f32_spacing_bound` derives from the float32 spacing at the scene's
    coordinates and the pixel footprint (the documented limitation, see ``README.md``);
(d) **gradients**: one ``jax.grad`` per dtype of ``0.5 Σ image²`` with respect to a pytree of
    the light (position or direction), the eye and the bump tables: every entry finite;
(e) **finite differences** (float64): where the topology is the same at every point of the
    central-difference stencil (:func:`topology_key`), the JAX gradient matches the central
    difference of the *reference* loss to ``Case.fd_rtol`` (relative to the largest entry of
    each leaf), and the one-sided differences agree with each other (the loss is smooth at
    the point; a kink, e.g. an image edge exactly on a pixel boundary, is reported as such
    instead of as a gradient mismatch). A leaf named in ``Case.nonsmooth`` sits on a kink
    instead: there the harness asserts that the one-sided differences do differ and that
    each JAX gradient entry lies between them. A case marked ``fd="event"`` sits on a
    topology event: the harness asserts that the topologies on the two sides differ, that
    the image is continuous across the event (its change from the event shrinks linearly
    with the distance from it, on each side), and runs the smooth checks (b), (d), (e) at a
    probe point on each side, with that side's topology (a side's topology is not valid
    *at* the event, where its vanishing pieces collapse).

A newcomer adds a case by writing one builder function returning a ``Scene`` and one ``Case``
entry in ``catalogue.CASES``; everything else is generic.

Compilation: every renderer is built with ``MIN_SIZES`` (padded sizes big enough for every
catalogue scene), so all cases with the same light types and bump set share one static key
(``Renderer.split``); the loss-and-gradient is compiled once per (key, params tree, dtype)
in ``_JIT`` (:func:`compile_for`: the dtypes of a case in parallel threads) and takes the
topology arrays as an argument: the shipped catalogue compiles 3 times per dtype
(:func:`compile_count`). The default run compiles with ``FAST_COMPILE`` (XLA backend
optimisation level 0: about 3x quicker to compile on CPU, same operations); the slow run
repeats everything with XLA's default optimisation (``compiler_options=None``).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any, Literal

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from helpers import assert_allclose_with_report

from jaxshade import Renderer
from jaxshade.reference import render_reference
from jaxshade.rendering.params import RenderParams
from jaxshade.scene.model import PointLight, Scene
from jaxshade.testing.visibility_oracle import oracle_check
from jaxshade.topology import Topology, compute_topology, lit_areas, polygon_areas
from jaxshade.topology.types import VISIBLE

SIZE = 16  # one image size for every case: one size bucket, one compilation per dtype
VALUE_ATOL = 1e-9  # (b): both paths are exact; 1e-9 leaves room for 3x3 solves at 1e6 offsets
FAST_COMPILE = {"xla_backend_optimization_level": 0}
# Compiling a case's float64 and float32 versions in two threads measured no gain on the shared
# machine (16.6 s vs 16.3 s), and a full-suite run aborted inside XLA's compiler (SIGABRT, no
# message) in a later test after threaded compiles: off, until that is understood.
PARALLEL_COMPILE = False
# Padded sizes covering every catalogue scene (the largest, occluder-64, needs 1024 vertices,
# 512 edges, 128 fragments and 4096 slots per layer at 16²; the others fit in 256/64/8/1024).
# Compile time hardly depends on these sizes (~9 s either way) and a render at these sizes
# takes ~20 ms at 16², so one size for all is far cheaper than one compilation per bucket.
# A hidden case larger than this simply gets its own bucket (one more compilation).
MIN_SIZES = {
    "polygons": 128,
    "planes": 64,
    "vertices": 1024,
    "edges": 512,
    "fragments": 128,
    "slots": 4096,
}
Leaf = Literal["light", "eye"]


@dataclass(frozen=True)
class Case:
    """One hard case: a scene builder and the behaviour the scene is expected to have.

    Attributes:
        name: unique, used as the pytest id.
        build: returns the scene (its camera is resized to ``SIZE``² by the harness).
        stresses: one line, what numerical weakness the case probes.
        light: which light's parameters are differentiated (position or direction).
        oracle_points: random sample points for the ray-cast oracle (a).
        camera_oracle: also check the VISIBLE fragments against the oracle.
        invariants: extra closed-form checks ``f(scene, topo)`` (assertions), written from
            geometry, never from the code under test.
        f32: ``"close"``: |f32 − f64| ≤ ``f32_atol``; ``"spacing-bound"``: float32 cannot
            resolve the scene's coordinates; |f32 − f64| ≤ :func:`f32_spacing_bound` (the
            documented limitation).
        f32_atol: the float32 bound, per pixel (image values are O(1)).
        fd: ``"smooth"``: (e) must find a constant topology over the stencil;
            ``"event"``: the case sits on a topology event (see the module docstring).
        nonsmooth: leaves ("light", "eye") at which the loss has a kink at the scene's own
            parameters although the topology is constant (one-sided checks for those).
        event_direction: for ``fd="event"``, the direction (in the light's parameter space)
            that crosses the event; ``event_delta``: how far each side is probed (× scene
            diagonal for a point light, × 1 for a direction). ``event_kink``: whether the
            loss's derivative along that direction jumps at the event (asserted either way).
        fd_step: FD step relative to the scene diagonal (positions) or |d| (directions).
        fd_rtol: (e) tolerance, relative to the largest |FD| entry of each leaf.
        fd_directions: how many directions light and eye are differenced along (3: the
            axes; fewer: the gradient's direction and random orthogonal ones, for cases
            whose clipper runs are expensive — each direction costs 2 per leaf).
        exceptional: empty, or the name of what is expected to be exceptional and why.
    """

    name: str
    build: Callable[[], Scene]
    stresses: str
    light: int = 0
    oracle_points: int = 300
    camera_oracle: bool = True
    invariants: tuple[Callable[[Scene, Topology], None], ...] = ()
    f32: Literal["close", "spacing-bound"] = "close"
    f32_atol: float = 1e-3
    fd: Literal["smooth", "event"] = "smooth"
    nonsmooth: tuple[Leaf, ...] = ()
    event_direction: tuple[float, float, float] | None = None
    event_delta: float = 1e-4
    event_kink: bool = False
    fd_step: float = 1e-7
    fd_rtol: float = 1e-5
    fd_directions: int = 3
    exceptional: str = ""
    tags: tuple[str, ...] = field(default=())


# ----------------------------------------------------------------------------- small utilities


def light_value(scene: Scene, k: int) -> np.ndarray:
    """The differentiated parameter of light k: a point light's position, else its direction."""
    lt = scene.lights[k]
    return np.array(lt.position if isinstance(lt, PointLight) else lt.direction, dtype=float)


def with_light(scene: Scene, k: int, x) -> Scene:
    """The scene with light k's position (point) or travel direction (directional) set to x."""
    field = "position" if isinstance(scene.lights[k], PointLight) else "direction"
    return scene.with_light(k, **{field: x})


def with_tables(scene: Scene, tables) -> Scene:
    """The scene with the bump tables of its bump materials (in ``bump_tables`` order) replaced."""
    mats = dict(scene.materials)
    for name, t in zip(scene.bump_material_names(), tables, strict=True):
        b = dataclasses.replace(mats[name].bump, table=np.asarray(t, dtype=np.float64))
        mats[name] = dataclasses.replace(mats[name], bump=b)
    return dataclasses.replace(scene, materials=mats)


def topology_key(topo: Topology) -> tuple:
    """``topo.signature()``: equal keys mean the same discrete structure.

    (The clipper once stored the eye-dependent view direction in a NEAR plane's
    ``fixed[:, :3]``, so any eye move "changed" the signature of a scene cut by the near plane;
    it stores zeros there now, and ``light-inside-box`` checks it: its eye FD needs an
    unchanged key.)
    """
    return topo.signature()


def topology_key_at(scene: Scene, k: int, light=None, eye=None) -> tuple:
    """:func:`topology_key` of the clipper's topology with light k and/or the eye moved."""
    s = scene if light is None else with_light(scene, k, light)
    s = s if eye is None else s.with_eye(eye)
    return topology_key(compute_topology(s))


def reference_loss(scene, topo, k, light, eye, tables=None) -> float:
    """0.5 Σ image² of the reference image at fixed topology (light k and eye moved)."""
    s = scene if tables is None else with_tables(scene, tables)
    img = render_reference(s, topo, lights={k: np.asarray(light)}, eye=np.asarray(eye))
    return 0.5 * float(np.sum(img**2))


# ----------------------------------------------------------------------------- the JAX step


def make_renderer(scene: Scene, topo: Topology, dtype) -> Renderer:
    """The catalogue's renderer: padded to ``MIN_SIZES`` so that scenes share compilations."""
    return Renderer(scene, topo, dtype=jnp.dtype(dtype), min_sizes=MIN_SIZES)


# (static key, params tree, dtype, light, XLA options) -> compiled value-and-grad: its size
# is the number of compilations of the loss; _TRACES counts actual traces (they must be equal:
# every argument shape is fixed by the key, so a cached function never re-traces)
_JIT: dict[tuple, Callable] = {}
_TRACES = [0]


def compile_count() -> int:
    """How many loss-and-gradient functions have been compiled so far in this process."""
    return len(_JIT)


def trace_count() -> int:
    """How many times those functions were traced (equals :func:`compile_count` if the
    cache works)."""
    return _TRACES[0]


def compiled_keys() -> list[tuple]:
    """The cache keys: (renderer static key, params tree, dtype name, light, XLA options)."""
    return list(_JIT)


def _with_diff(params: RenderParams, k: int, diff) -> RenderParams:
    light, eye, tables = diff
    lt = params.lights[k]
    name = "position" if hasattr(lt, "position") else "direction"
    p = eqx.tree_at(lambda p: getattr(p.lights[k], name), params, light)
    p = eqx.tree_at(lambda p: p.camera.eye, p, eye)
    if tables:
        p = eqx.tree_at(lambda p: p.bump_tables, p, tuple(tables))
    return p


def _cache_key(renderer: Renderer, k: int, compiler_options) -> tuple:
    key = renderer.split()[0]
    options = None if compiler_options is None else tuple(sorted(compiler_options.items()))
    # the static key does not name the light types: they are in the parameters' tree
    # structure, which the compiled function is specialised on as well
    tree = jax.tree.structure(renderer.params0)
    return (key, tree, jnp.dtype(renderer.dtype).name, k, options)


def compile_for(renderers, k: int, *, compiler_options=FAST_COMPILE) -> None:
    """Compile the loss-and-gradient for every renderer whose key is not cached yet.

    Tracing and lowering run here one after the other (Python); the XLA compilations, which
    release the GIL, run in parallel threads: the float64 and float32 versions of a case
    compile at the same time on two cores.
    """
    todo = {}
    for r in renderers:
        ck = _cache_key(r, k, compiler_options)
        if ck in _JIT or ck in todo:
            continue
        _, dynamic, apply = r.split()

        def loss(diff, params, dyn, apply=apply):
            _TRACES[0] += 1  # trace-time side effect
            img = apply(dyn, _with_diff(params, k, diff))
            return 0.5 * jnp.sum(img**2), img

        vg = jax.value_and_grad(loss, has_aux=True)
        todo[ck] = jax.jit(vg).trace(_diff0(r.params0, k), r.params0, dynamic).lower()
    if not todo:
        return
    opts = None if compiler_options is None else dict(compiler_options)
    with ThreadPoolExecutor(max_workers=len(todo) if PARALLEL_COMPILE else 1) as pool:
        done = dict(zip(todo, pool.map(lambda low: low.compile(opts), todo.values()), strict=True))
    _JIT.update(done)


def jax_loss_and_grad(renderer: Renderer, k: int, diff=None, *, compiler_options=FAST_COMPILE):
    """(loss, image, gradient pytree) of 0.5 Σ image² at ``diff = (light, eye, tables)``.

    ``diff`` defaults to the renderer's own parameters. The image is (H, W, 3) float64; the
    gradient has the structure of ``diff`` (light: (3,), eye: (3,), tables: tuple of (h, w)).
    """
    diff = _diff0(renderer.params0, k) if diff is None else diff
    compile_for([renderer], k, compiler_options=compiler_options)
    _, dynamic, _ = renderer.split()
    (val, img), grad = _JIT[_cache_key(renderer, k, compiler_options)](
        diff, renderer.params0, dynamic
    )
    return float(val), np.asarray(img, dtype=np.float64), jax.tree.map(np.asarray, grad)


def _diff0(params: RenderParams, k: int):
    lt = params.lights[k]
    leaf = lt.position if hasattr(lt, "position") else lt.direction
    return (leaf, params.camera.eye, tuple(params.bump_tables))


# ----------------------------------------------------------------------------- the stages


def check_topology(case: Case, scene: Scene, topo: Topology) -> dict:
    """Stage (a). Returns measured numbers."""
    checked, skipped = oracle_check(scene, topo, case.oracle_points, camera=case.camera_oracle)
    assert checked > 0, f"{case.name}: the oracle checked no point"
    la, pa = lit_areas(scene, topo), polygon_areas(scene)
    assert np.all(la <= pa[:, None] * (1 + 1e-12)), f"{case.name}: a lit area exceeds its polygon"
    assert np.all(la >= -1e-12 * pa[:, None]), f"{case.name}: a negative lit area"
    err = np.linalg.norm(topo.vertex_xyz - topo.vertex_snapped, axis=1)
    bound = 1e-9 * scene.diagonal + 64 * topo.vertex_grid
    assert np.all(err <= bound), (
        f"{case.name}: exact vs snapped vertex differ by {err.max():.3e} "
        f"(bound {bound[np.argmax(err)]:.3e})"
    )
    for inv in case.invariants:
        inv(scene, topo)
    return {"oracle_checked": checked, "oracle_skipped": skipped, "snap_err": float(err.max())}


def f32_spacing_bound(scene: Scene, topo: Topology, img64: np.ndarray) -> float:
    """Per-pixel bound on |f32 − f64| for a scene whose coordinates float32 cannot resolve.

    Model (``README.md``, "float32 at large offsets"): the renderer carries world
    coordinates (eye, light, the origin of its relative frame, the solved vertices) in the
    computation dtype, so each coordinate is rounded by up to s/2, s = the float32 spacing at
    the scene's largest coordinate; a vertex relative to the eye is off by up to s per axis.
    An image edge then moves by up to s / p pixels, p = the pixel footprint at the nearest
    visible vertex (2 d tan(fov/2) / H at depth d); a pixel crossed by one edge changes its
    coverage by at most (edge length in the pixel, ~1) × that shift, and its value by at most
    the shift × the largest image value (the contrast across the edge). Hence
    ``s / p_min × max|img|``. Shading (1/r² at float32-rounded points) adds ~s / r ≪ that.
    """
    cam = scene.camera
    lo, hi = scene.bounding_box()
    pts = [lo, hi, cam.eye, cam.target]
    pts += [light_value(scene, k) for k, lt in enumerate(scene.lights) if isinstance(lt,
            PointLight)]  # fmt: skip
    s = float(np.spacing(np.float32(np.max(np.abs(np.concatenate(pts))))))
    fwd = np.asarray(cam.target, float) - cam.eye
    fwd /= np.linalg.norm(fwd)
    verts = [v for f in topo.select(VISIBLE) for r in topo.rings_of(int(f)) for v in r]
    depth = float(np.min((topo.vertex_xyz[verts] - cam.eye) @ fwd))
    p_min = 2 * depth * np.tan(np.radians(cam.fov_y_deg) / 2) / cam.height
    return s / p_min * float(np.max(np.abs(img64)))


def _rel_err(g, fd) -> float:
    g, fd = np.asarray(g, float), np.asarray(fd, float)
    return float(np.max(np.abs(g - fd)) / max(np.max(np.abs(fd)), 1e-300))


def _differences(f, x, h, f0, idx=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(central, forward, backward) differences of f at x (step h, f0 = f(x)) along the
    entries ``idx`` (all entries by default; the others are left 0)."""
    x = np.asarray(x, dtype=np.float64)
    c, fw, bw = (np.zeros(x.shape) for _ in range(3))
    for i in np.ndindex(x.shape) if idx is None else idx:
        e = np.zeros(x.shape)
        e[i] = h
        fp, fm = f(x + e), f(x - e)
        c[i], fw[i], bw[i] = (fp - fm) / (2 * h), (fp - f0) / h, (f0 - fm) / h
    return c, fw, bw


def _steps(case: Case, scene: Scene) -> tuple[float, float]:
    lt = scene.lights[case.light]
    h_light = case.fd_step * (
        scene.diagonal if isinstance(lt, PointLight) else float(np.linalg.norm(lt.direction))
    )
    return h_light, case.fd_step * scene.diagonal


def _compare_leaf(case: Case, leaf: str, g, f, x, h, f0, out: dict) -> None:
    """Stage (e) for one leaf (``f``: reference loss of that leaf's value ``x``, step ``h``):
    smooth (central FD) or, if ``leaf in case.nonsmooth``, a kink."""
    g = np.asarray(g, dtype=np.float64)
    c, fw, bw = _differences(f, x, h, f0)
    scale = max(float(np.max(np.abs(c))), 1e-300)
    assert np.max(np.abs(c)) > 0, f"{case.name}: FD w.r.t. the {leaf} is vacuous"
    tol = case.fd_rtol * scale
    # fw − bw = h f'' + O(h³) where the loss is smooth and → the jump of f' at a kink: where it
    # is not far below tol, quarter the step — curvature shrinks 4x, a kink stays. An entry is
    # a kink if its gap exceeds tol at h/4 and shrank by less than half
    gap = np.abs(fw - bw)
    big = [i for i in np.ndindex(c.shape) if gap[i] > tol / 4]
    jump = np.zeros(c.shape)
    if big:
        _, fw4, bw4 = _differences(f, x, h / 4, f0, big)
        for i in big:
            gap4 = abs(fw4[i] - bw4[i])
            jump[i] = gap4 if gap4 > 0.5 * gap[i] else 0.0
            fw[i], bw[i] = fw4[i], bw4[i]
    kink = float(np.max(jump))
    out[f"fd_{leaf}"], out[f"kink_{leaf}"] = _rel_err(g, c), kink / scale
    if leaf not in case.nonsmooth:
        assert kink <= tol, (
            f"{case.name}: the loss has a kink w.r.t. the {leaf} at the case's parameters "
            f"(topology constant; one-sided FDs differ by {kink:.3e} > {tol:.3e}): not "
            f"differentiable there (an image edge exactly on a pixel boundary, a pixel centre "
            f"on a bump-table grid line, ...): move the case off it or list '{leaf}' in "
            f"Case.nonsmooth"
        )
        assert out[f"fd_{leaf}"] <= case.fd_rtol, (
            f"{case.name}: d loss / d {leaf}: JAX {g.tolist()} vs reference FD {c.tolist()}: "
            f"relative error {out[f'fd_{leaf}']:.2e} > {case.fd_rtol:g}"
        )
        return
    # a kink: claiming it must stay true (like a strict xfail), and AD returns a one-sided
    # derivative per pixel, so each entry lies between the one-sided FDs of the loss
    assert kink > tol, (
        f"{case.name}: '{leaf}' is listed in Case.nonsmooth but the one-sided FDs agree "
        f"({fw.tolist()} vs {bw.tolist()}): remove it"
    )
    lo, hi = np.minimum(fw, bw) - tol, np.maximum(fw, bw) + tol
    assert np.all((lo <= g) & (g <= hi)), (
        f"{case.name}: d loss / d {leaf} at a kink: JAX {g.tolist()} is not between the "
        f"one-sided reference FDs {fw.tolist()} and {bw.tolist()}"
    )


def fd_directions(g, n: int, seed: int = 0) -> np.ndarray:
    """(n, size) orthonormal directions for a projected FD of a leaf whose gradient is g.

    n = g.size: the coordinate axes. Otherwise the gradient's own direction first (the FD
    along it checks the gradient's length) and then seeded random directions orthogonal to
    it (their FD checks that the gradient has no component the loss does not).
    """
    g = np.asarray(g, dtype=np.float64).ravel()
    if n >= g.size:
        return np.eye(g.size)
    rng = np.random.default_rng(seed)
    first = g if np.any(g) else rng.standard_normal(g.size)
    m = np.concatenate([first[:, None], rng.standard_normal((g.size, n - 1))], axis=1)
    q, _ = np.linalg.qr(m)
    return q.T * np.sign(q[:, :1].T @ first)[0]  # first row along +g


def _projected(f, x, dirs):
    """f restricted to x + dirsᵀ α, as a function of α (n,)."""
    x = np.asarray(x, dtype=np.float64)
    return lambda a: f(x + (dirs.T @ a).reshape(x.shape))


def check_fd(case: Case, scene, topo, grad64, *, tables=None) -> dict:
    """Stage (e) at the scene's parameters: topology constant over the stencil, then grad vs FD.

    ``grad64`` = (d/d light, d/d eye, d/d tables) of the float64 JAX loss. Light and eye are
    differenced along ``case.fd_directions`` directions (:func:`fd_directions`; 3 = the axes),
    each bump table along 3 directions (its gradient's and 2 random ones: a full FD of a
    table costs 2 reference renders per entry).
    """
    k = case.light
    x0, e0 = light_value(scene, k), np.array(scene.camera.eye)
    h_l, h_e = _steps(case, scene)
    key0 = topology_key(topo)
    dl = fd_directions(grad64[0], case.fd_directions)
    de = fd_directions(grad64[1], case.fd_directions)
    for i in range(len(dl)):
        for s in (-1.0, 1.0):
            assert topology_key_at(scene, k, light=x0 + s * h_l * dl[i]) == key0, (
                f"{case.name}: the topology changes within the light FD stencil (direction "
                f"{dl[i].tolist()}); mark the case fd='event' or move it off the event"
            )
            assert topology_key_at(scene, k, eye=e0 + s * h_e * de[i]) == key0, (
                f"{case.name}: the topology changes within the eye FD stencil (direction "
                f"{de[i].tolist()})"
            )
    f0 = reference_loss(scene, topo, k, x0, e0)
    out: dict[str, float] = {}
    zero = np.zeros(len(dl))
    fl = _projected(lambda x: reference_loss(scene, topo, k, x, e0), x0, dl)
    _compare_leaf(case, "light", dl @ grad64[0], fl, zero, h_l, f0, out)
    fe = _projected(lambda e: reference_loss(scene, topo, k, x0, e), e0, de)
    _compare_leaf(case, "eye", de @ grad64[1], fe, zero, h_e, f0, out)
    for m, t in enumerate(tables or ()):
        t = np.asarray(t, dtype=np.float64)

        def f(tm, m=m):
            ts = [np.asarray(x, np.float64) for x in tables]
            ts[m] = tm
            return reference_loss(scene, topo, k, x0, e0, ts)

        # F, Fu, Fv are linear in the table: the loss is smooth in it whatever the uv
        dt = fd_directions(grad64[2][m], 3, seed=m)
        h = 1e-6 * max(1.0, float(np.max(np.abs(t))))
        g = dt @ np.asarray(grad64[2][m]).ravel()
        _compare_leaf(case, f"table{m}", g, _projected(f, t, dt), np.zeros(3), h, f0, out)
    return out


def check_event(case: Case, scene, topo, *, compiler_options=FAST_COMPILE) -> dict:
    """Stage (e) for a case on a topology event (see the module docstring)."""
    k = case.light
    x0 = light_value(scene, k)
    d = np.asarray(case.event_direction, dtype=np.float64)
    d /= np.linalg.norm(d)
    delta = case.event_delta * (scene.diagonal if isinstance(scene.lights[k], PointLight) else 1)
    ref0 = render_reference(scene, topo)
    loss0 = 0.5 * float(np.sum(ref0**2))
    out: dict[str, float] = {}
    keys, secant = {}, {}
    for s in (-1.0, 1.0):
        probe = {}
        for frac in (1.0, 0.5):
            sc = with_light(scene, k, x0 + s * frac * delta * d)
            t = compute_topology(sc)
            probe[frac] = (sc, t, render_reference(sc, t))
        keys[s] = topology_key(probe[1.0][1])
        assert topology_key(probe[0.5][1]) == keys[s], (
            f"{case.name}: side {s:+.0f}: the topology differs at delta and delta/2 "
            f"(delta {delta:g}): another event is within delta; reduce event_delta"
        )
        # continuity: for a continuous image |img(x0 + t d) − img(x0)| = O(t), so halving t
        # roughly halves it; a jump would leave it unchanged
        far = float(np.max(np.abs(probe[1.0][2] - ref0)))
        near = float(np.max(np.abs(probe[0.5][2] - ref0)))
        out[f"jump_side{s:+.0f}"], out[f"jump_half_side{s:+.0f}"] = far, near
        secant[s] = {
            frac: (0.5 * float(np.sum(probe[frac][2] ** 2)) - loss0) / (s * frac * delta)
            for frac in (1.0, 0.5)
        }
        assert near <= 0.75 * far + VALUE_ATOL, (
            f"{case.name}: side {s:+.0f}: the image is not continuous at the event: change "
            f"{far:.3e} at delta, {near:.3e} at delta/2"
        )
        # the smooth stages at the probe point, with that side's own topology
        sc, t, ref = probe[1.0]
        r = make_renderer(sc, t, jnp.float64)
        _, img, g = jax_loss_and_grad(r, k, compiler_options=compiler_options)
        assert all(np.all(np.isfinite(x)) for x in jax.tree.leaves(g)), case.name
        assert_allclose_with_report(
            img, ref, rtol=0, atol=VALUE_ATOL, what=f"{case.name}: side {s:+.0f} JAX vs ref"
        )
        side = check_fd(case, sc, t, g)
        out.update({f"{name}_side{s:+.0f}": v for name, v in side.items()})
        out[f"dloss_dcross_side{s:+.0f}"] = float(np.asarray(g[0]) @ d)
    assert keys[-1.0] != keys[1.0], (
        f"{case.name}: no topology event between the two sides (delta {delta:g})"
    )
    # one-sided secant slopes of the loss from the event: their difference is O(delta) (halves
    # with delta) where the loss is C¹ across the event, and tends to the jump of the
    # derivative (stays) at a kink
    gap = {frac: secant[1.0][frac] - secant[-1.0][frac] for frac in (1.0, 0.5)}
    out["secant_gap"], out["secant_gap_half"] = gap[1.0], gap[0.5]
    shrinks = abs(gap[0.5]) <= 0.75 * abs(gap[1.0])
    assert shrinks != case.event_kink, (
        f"{case.name}: one-sided slopes of the loss along the event direction differ by "
        f"{gap[1.0]:.4e} at delta and {gap[0.5]:.4e} at delta/2: the case says "
        f"event_kink={case.event_kink}"
    )
    return out


def check_case(
    case: Case,
    *,
    dtypes: tuple[str, ...] = ("float64", "float32"),
    fd: bool = True,
    size: int = SIZE,
    compiler_options: dict[str, Any] | None = FAST_COMPILE,
) -> dict:
    """Run ``case`` through stages (a)-(e); raise AssertionError naming the case on failure.

    Args:
        case: the case.
        dtypes: which JAX precisions to check ((b) and (e) need "float64").
        fd: run stage (e).
        size: image size in pixels (square).
        compiler_options: XLA options of the jitted loss-and-gradient function
            (``None``: XLA's defaults).

    Returns:
        A dict of measured numbers (errors, timings, the padded sizes) for reports.
    """
    t0 = time.perf_counter()
    scene = case.build().with_size(size)
    topo = compute_topology(scene)
    report: dict[str, Any] = {"name": case.name}
    report.update(check_topology(case, scene, topo))
    ref = render_reference(scene, topo)
    assert np.all(np.isfinite(ref)), f"{case.name}: non-finite reference image"
    k = case.light
    images, grads = {}, {}
    renderers = {dt: make_renderer(scene, topo, dt) for dt in dtypes}
    compile_for(renderers.values(), k, compiler_options=compiler_options)
    for dt, r in renderers.items():
        spec = r.split()[0]
        report.setdefault("spec", (spec.n_planes, spec.n_vertices, spec.layers))
        _, img, g = jax_loss_and_grad(r, k, compiler_options=compiler_options)
        assert np.all(np.isfinite(img)), f"{case.name} {dt}: non-finite image"
        for leaf, x in zip(("light", "eye", "tables"), g, strict=True):
            for a in jax.tree.leaves(x):
                assert np.all(np.isfinite(a)), f"{case.name} {dt}: non-finite d loss / d {leaf}"
        images[dt], grads[dt] = img, g
    if "float64" in images:  # (b)
        assert_allclose_with_report(
            images["float64"], ref, rtol=0, atol=VALUE_ATOL, what=f"{case.name}: JAX f64 vs ref"
        )
        report["value_err"] = float(np.max(np.abs(images["float64"] - ref)))
    if "float32" in images and "float64" in images:  # (c)
        err = float(np.max(np.abs(images["float32"] - images["float64"])))
        report["f32_err"] = err
        if case.f32 == "close":
            bound = case.f32_atol
        else:
            bound = f32_spacing_bound(scene, topo, images["float64"])
            report["f32_bound"] = bound
        assert err <= bound, (
            f"{case.name}: JAX f32 vs f64 ({case.f32}): max |difference| {err:.3e} > {bound:.3e}"
        )
    if fd and "float64" in grads:  # (e)
        if case.fd == "smooth":
            tables = [m.bump.table for m in scene.materials.values() if m.bump is not None]
            report.update(check_fd(case, scene, topo, grads["float64"], tables=tables))
        else:
            report.update(check_event(case, scene, topo, compiler_options=compiler_options))
    report["seconds"] = time.perf_counter() - t0
    return report
