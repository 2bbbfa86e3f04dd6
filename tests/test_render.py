"""The JAX renderer against the independent reference path: values, gradients, precision.

Organised like Mitsuba 3's gradient tests: every data scene for values; for gradients a
*continuous* list (the parameter changes only shading: no edge moves) and a *discontinuous* list
(the parameter moves shadow or silhouette edges, where point-sampled renderers go wrong), each
with its own tolerance and finite-difference step.

Tolerances and why:
* values, float64: max |JAX − reference| ≤ 1e-9 per pixel (issue 5). Both paths are exact;
  they differ only by roundoff in independent formulations (measured ~1e-13).
* values, float32: ≤ 1e-4 per pixel (issue 5): float32 roundoff of coordinates in pixel units
  (~1e-5) times edge lengths, accumulated over one row.
* gradients: central differences of the *reference* (float64) with a step small enough that
  the topology is the same at both ends (asserted), so the FD error is O(h²) curvature only;
  agreement ≤ 1e-5 relative to the largest gradient component (issue 5).
"""

from __future__ import annotations

import dataclasses
import os

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import assert_allclose_with_report, central_fd

from jaxshade import Renderer, TopologyError
from jaxshade.reference import render_reference
from jaxshade.rendering.params import scene_with_params
from jaxshade.scene.document import load_scene
from jaxshade.topology import compute_topology

SMALL = 40  # image size for value tests: exactness does not depend on resolution

DATA_SCENES = (
    "cube-on-floor",
    "two-lights",
    "three-lights",
    "four-lights",
    "cyclic",
    "interpenetrating",
    "holes",
    "bump-plane",
    "bump-sphere",
    "demo",
    "site",
)


@pytest.fixture(scope="module")
def scenes(data_dir):
    return {name: load_scene(data_dir / f"{name}.json").with_size(SMALL) for name in DATA_SCENES}


@pytest.mark.parametrize("name", DATA_SCENES)
def test_values_match_reference_float64(scenes, name):
    scene = scenes[name]
    topo = compute_topology(scene)
    r = Renderer(scene, topo)
    img = np.asarray(r(r.params0))
    ref = render_reference(scene, topo)
    assert img.shape == (SMALL, SMALL, 3)
    assert_allclose_with_report(img, ref, rtol=0.0, atol=1e-9, what=f"{name}: JAX vs reference")
    # not a vacuous comparison: the scene shows lit and shadowed surfaces
    assert ref.max() > 0.1


@pytest.mark.parametrize("name", ("cube-on-floor", "four-lights", "bump-sphere"))
def test_values_match_reference_float32(scenes, name):
    scene = scenes[name]
    topo = compute_topology(scene)
    ref = render_reference(scene, topo)
    r = Renderer(scene, topo, dtype=jnp.float32)
    img = r(r.params0)
    assert img.dtype == jnp.float32
    img = np.asarray(img, dtype=np.float64)
    assert np.all(np.isfinite(img))
    assert_allclose_with_report(img, ref, rtol=0.0, atol=1e-4, what=f"{name}: float32 vs ref")


def _loss_pair(scene, topo, select_jax, select_ref, seed=0):
    """Sum-of-squares loss against a fixed random target, in JAX and in the reference."""
    r = Renderer(scene, topo)
    rng = np.random.default_rng(seed)
    target = np.asarray(r(r.params0)) + 0.05 * rng.standard_normal(
        (scene.camera.height, scene.camera.width, 3)
    )

    def loss_jax(x):
        return jnp.sum((r(select_jax(r.params0, x)) - target) ** 2)

    def loss_ref(x):
        return np.sum((render_reference(scene, topo, **select_ref(x)) - target) ** 2)

    return r, loss_jax, loss_ref


def _same_topology(scene, topo, make_scene, x, h):
    for s in (-h, h):
        for i in range(np.size(x)):
            e = np.zeros(np.size(x))
            e[i] = s
            other = compute_topology(make_scene(np.asarray(x, float) + e))
            if other.signature() != topo.signature():
                return False
    return True


def _light_case(scene, k, field):
    """Light k's ``field`` ("position" of a point light, "direction" of a directional one)."""

    def sel_jax(p, x):
        return eqx.tree_at(lambda p: getattr(p.lights[k], field), p, x)

    def sel_ref(x):
        return {"lights": {k: x}}

    def make_scene(x):
        return scene.with_light(k, **{field: x})

    return sel_jax, sel_ref, make_scene, np.asarray(getattr(scene.lights[k], field))


def _eye_case(scene):
    def sel_jax(p, x):
        return eqx.tree_at(lambda p: p.camera.eye, p, x)

    def sel_ref(x):
        return {"eye": x}

    def make_scene(x):
        return scene.with_eye(x)

    return sel_jax, sel_ref, make_scene, np.asarray(scene.camera.eye)


# (scene, parameter, FD step in scene units). Discontinuous: the parameter moves shadow or
# silhouette edges across pixels; these are the cases where the coverage term matters.
DISCONTINUOUS = (
    ("cube-on-floor", "light0.position", 1e-5),
    ("two-lights", "light1.direction", 1e-6),
    # the default run keeps one point and one directional light (~45 s each); the rest are slow
    pytest.param("holes", "light0.position", 1e-5, marks=pytest.mark.long),
    pytest.param("interpenetrating", "light0.position", 1e-5, marks=pytest.mark.long),
    pytest.param("cube-on-floor", "eye", 1e-5, marks=pytest.mark.long),
)


def _case(scene, what):
    if what == "eye":
        return _eye_case(scene)
    light, field = what.split(".")
    k = int(light[len("light") :])
    return _light_case(scene, k, field)


@pytest.mark.parametrize(("name", "what", "h"), DISCONTINUOUS)
def test_gradient_matches_reference_fd_discontinuous(scenes, name, what, h):
    scene = scenes[name].with_size(32)
    topo = compute_topology(scene)
    sel_jax, sel_ref, make_scene, x0 = _case(scene, what)
    assert _same_topology(scene, topo, make_scene, x0, h), "FD step crosses a topology event"
    _, loss_jax, loss_ref = _loss_pair(scene, topo, sel_jax, sel_ref)
    g = np.asarray(jax.grad(loss_jax)(jnp.asarray(x0)))
    fd = central_fd(loss_ref, x0, h)
    assert np.all(np.isfinite(g))
    assert np.abs(g).max() > 0
    assert_allclose_with_report(
        g, fd, rtol=0.0, atol=1e-5 * np.abs(fd).max(), what=f"{name} d loss / d {what}"
    )


def test_gradient_continuous_intensity_and_ambient(scenes):
    """Intensity and ambient enter linearly: no edge moves; FD is exact up to roundoff."""
    scene = scenes["two-lights"].with_size(32)
    topo = compute_topology(scene)
    r = Renderer(scene, topo)
    k = next(i for i, lt in enumerate(scene.lights) if hasattr(lt, "intensity"))

    def img_of(x):
        p = eqx.tree_at(lambda p: p.lights[k].intensity, r.params0, x[0])
        p = eqx.tree_at(lambda p: p.ambient, p, x[1])
        return r(p)

    x0 = np.array([scene.lights[k].intensity, scene.ambient])
    jac = np.asarray(jax.jacfwd(img_of)(jnp.asarray(x0)))

    def ref_of(x):
        s = dataclasses.replace(scene.with_light(k, intensity=x[0]), ambient=float(x[1]))
        return render_reference(s, topo)

    fd = central_fd(ref_of, x0, 1e-4)
    assert_allclose_with_report(jac, fd, rtol=0, atol=1e-7, what="d image / d (I, ambient)")


def test_jit_compiles_once_per_bucket(scenes):
    """Moving the light re-uses the compiled function; so does a new topology of equal sizes."""
    import jaxshade.rendering as render_mod

    scene = scenes["cube-on-floor"]
    r = Renderer(scene)
    r(r.params0)
    before = render_mod.TRACE_COUNT[0]
    p = eqx.tree_at(lambda p: p.lights[0].position, r.params0, r.params0.lights[0].position + 0.01)
    r(p)
    assert render_mod.TRACE_COUNT[0] == before
    # the same scene with the box shifted a little: a new Topology object, same padded sizes
    moved = dataclasses.replace(
        scene,
        objects=tuple(
            dataclasses.replace(
                o,
                polygons=tuple(
                    dataclasses.replace(q, vertices=q.vertices + np.array([0.05, 0.0, 0.0]))
                    for q in o.polygons
                ),
            )
            if o.name != scene.objects[0].name
            else o
            for o in scene.objects
        ),
    )
    r2 = Renderer(moved)
    assert r2.topology is not r.topology
    if r2._spec == r._spec:
        r2(r2.params0)
        assert render_mod.TRACE_COUNT[0] == before
    else:  # pragma: no cover - the shift is chosen small enough to keep the buckets
        pytest.fail(f"buckets differ: {r._spec} vs {r2._spec}")


def test_min_sizes_let_different_scenes_share_one_compilation(scenes):
    """Two different scenes (different polygon counts and topologies) padded to common
    ``min_sizes`` trace ``_render`` once between them, and both still equal the reference."""
    import jaxshade.rendering as render_mod
    holes, cube = scenes["holes"].with_size(16), scenes["cube-on-floor"].with_size(16)
    assert len(holes.flat_polygons()) != len(cube.flat_polygons())
    sizes = dict(polygons=32, planes=128, vertices=256, edges=256, fragments=64, slots=1024)
    before = render_mod.TRACE_COUNT[0]
    for scene in (holes, cube):
        r = Renderer(scene, min_sizes=sizes)
        assert_allclose_with_report(
            np.asarray(r(r.params0)), render_reference(scene, r.topology),
            rtol=0, atol=1e-9, what=f"{scene.name} padded to min_sizes vs reference",
        )
    assert render_mod.TRACE_COUNT[0] - before <= 1
    with pytest.raises(ValueError, match="unknown key 'poly'"):
        Renderer(cube, min_sizes={"poly": 8})
    with pytest.raises(ValueError, match="slots must be an int >= 0"):
        Renderer(cube, min_sizes={"slots": -1})


def test_vmap_over_light_positions(scenes):
    scene = scenes["cube-on-floor"]
    r = Renderer(scene)
    base = r.params0.lights[0].position
    batch = jnp.stack([base, base + jnp.array([0.02, 0.0, 0.0]), base + jnp.array([0, 0.02, 0])])

    def one(pos):
        return r(eqx.tree_at(lambda p: p.lights[0].position, r.params0, pos))

    imgs = jax.vmap(one)(batch)
    assert imgs.shape == (3, SMALL, SMALL, 3)
    for i in range(3):
        assert_allclose_with_report(imgs[i], one(batch[i]), rtol=0, atol=1e-12, what=f"vmap {i}")
    assert float(jnp.abs(imgs[1] - imgs[0]).max()) > 0


def test_refresh_and_check(scenes):
    scene = scenes["cube-on-floor"]
    r = Renderer(scene)
    r.check(r.params0)
    assert r.refresh(r.params0) is r
    # a large light move changes the topology: refresh gives a renderer that checks out there
    shift = jnp.array([1.5, 0.5, 0.0])
    p = eqx.tree_at(lambda p: p.lights[0].position, r.params0, r.params0.lights[0].position + shift)
    moved = scene_with_params(scene, p)
    r2 = r.refresh(p)
    r2.check(p)
    assert_allclose_with_report(
        r2(p), render_reference(moved, r2.topology), rtol=0, atol=1e-9, what="after refresh"
    )


def test_shading_supersampling_is_a_bounded_approximation(scenes):
    """shading_samples=m averages the shading over m×m points of each pixel: 1 is the image
    model itself; on a smooth (unbumped) scene m=3 differs from it only by the shading's
    variation inside a pixel; on a bump map finer than a pixel it smooths the aliasing."""
    scene = scenes["cube-on-floor"]
    topo = compute_topology(scene)
    exact = np.asarray(Renderer(scene, topo)(Renderer(scene, topo).params0))
    one = Renderer(scene, topo, shading_samples=1)
    assert_allclose_with_report(one(one.params0), exact, rtol=0, atol=0, what="m=1 is exact")
    three = Renderer(scene, topo, shading_samples=3)
    diff = np.abs(np.asarray(three(three.params0)) - exact)
    assert 0 < diff.max() < 0.02  # shading varies slowly across one pixel of a flat floor
    with pytest.raises(ValueError, match="shading_samples"):
        Renderer(scene, topo, shading_samples=0)


# ---------------------------------------------------------------------------------------------
# one program per render (issue 15), stale topologies and slot overflow (issue 14)


def test_first_render_is_one_compiled_program(scenes):
    """A first render compiles exactly one XLA program: the whole image (not op by op, as an
    eager one-off render did: ~35 compilations). The image size is one no other test uses, so
    the bucket is cold."""
    import jaxshade.rendering as render_mod

    scene = scenes["two-lights"].with_size(18)
    compiles = []

    def on(name, secs, **kwargs):
        if name == "/jax/core/compile/backend_compile_duration":
            compiles.append(secs)

    jax.monitoring.register_event_duration_secs_listener(on)
    try:
        before = render_mod.TRACE_COUNT[0]
        r = Renderer(scene)
        img = np.asarray(r(r.params0))
    finally:
        jax.monitoring.unregister_event_duration_listener(on)
    assert render_mod.TRACE_COUNT[0] - before == 1
    assert len(compiles) == 1
    assert_allclose_with_report(img, render_reference(scene, r.topology), rtol=0, atol=1e-9,
                                what="the one-program render")  # fmt: skip


def _moved_light(r, delta):
    return eqx.tree_at(lambda p: p.lights[0].position, r.params0,
                       r.params0.lights[0].position + jnp.asarray(delta))  # fmt: skip


def test_stale_topology_raises_in_eager_calls_only(scenes):
    """issue 14: a light moved by 1.1 units changes the topology; an eager call says so
    (TopologyError) instead of returning a wrong image; traced calls are not checked."""
    scene = scenes["cube-on-floor"].with_size(20)
    r = Renderer(scene)
    far = _moved_light(r, [1.1, 1.1, 1.1])
    assert not r.holds(far)
    with pytest.raises(TopologyError, match="refresh"):
        r(far)
    with pytest.raises(TopologyError, match="differs"):
        r.check(far)
    extension = np.asarray(jax.jit(r)(far))  # traced: the smooth extension, no check
    truth = render_reference(scene_with_params(scene, far), compute_topology(
        scene_with_params(scene, far)))  # fmt: skip
    # what the check protects against: the old topology's smooth extension is a wrong image
    # (measured here: 4.7e-3 at worst at 20², 2.1e-2 at 48²; far above rounding)
    assert np.abs(extension - truth).max() > 1e-3
    unchecked = Renderer(scene, r.topology, stale_check=False)
    assert_allclose_with_report(unchecked(far), extension, rtol=0, atol=1e-12, what="unchecked")
    # a small move keeps the topology: the eager call renders (and equals the traced one)
    near = _moved_light(r, [0.01, 0.0, 0.0])
    assert r.holds(near)
    assert_allclose_with_report(r(near), jax.jit(r)(near), rtol=0, atol=1e-12, what="near")
    fresh = r.refresh(far)
    assert fresh.holds(far)
    assert_allclose_with_report(fresh(far), truth, rtol=0, atol=1e-9, what="refreshed")


@pytest.mark.long  # 62 s; the default run has test_fit_rebucket.py and raster's overflow tests
def test_slot_overflow_is_a_value_and_rebucketing_fixes_it(scenes):
    """issue 14: zooming in (the topology holds) lengthens every edge in pixels past its slot
    bucket. validity() reports it as a traced value; rebucketed() gives a renderer whose
    slots suffice; an eager call re-buckets by itself and stays exact."""
    from jaxshade.rendering.raster import ExactCoverage

    scene = scenes["cube-on-floor"].with_size(20)
    r = Renderer(scene, coverage=ExactCoverage(throw=False), slot_margin=1.0)
    assert bool(r.validity(r.params0).ok)
    assert r.rebucketed(r.params0) is r
    zoom = eqx.tree_at(lambda p: p.camera.fov_y_deg, r.params0, r.params0.camera.fov_y_deg / 2)
    assert r.holds(zoom)
    v = r.validity(zoom)
    assert not bool(jnp.all(v.slots_ok)) and np.all(np.asarray(v.orientation_ok))
    assert not bool(jax.jit(lambda p: r.validity(p).ok)(zoom))  # usable in traced code
    truth = render_reference(scene_with_params(scene, zoom), r.topology)
    dropped = np.asarray(jax.jit(r)(zoom))  # throw=False: coverage dropped, as reported
    assert np.abs(dropped - truth).max() > 0.1
    r2 = r.rebucketed(zoom)
    assert r2 is not r and r2.signature == r.signature and bool(r2.validity(zoom).ok)
    assert r2.split()[0] != r.split()[0]  # a new size bucket: its own compiled program
    assert_allclose_with_report(jax.jit(r2)(zoom), truth, rtol=0, atol=1e-9, what="rebucketed")
    assert_allclose_with_report(r(zoom), truth, rtol=0, atol=1e-9, what="eager re-bucket")
    assert r.refresh(zoom).split()[0] == r2.split()[0]  # refresh re-buckets too


_CACHED_RENDER = """
import sys, jax
import jaxshade as js
js.enable_compilation_cache(sys.argv[1])
jax.config.update("jax_enable_x64", True)
events = []
jax.monitoring.register_event_listener(lambda name, **kwargs: events.append(name))
jax.monitoring.register_event_duration_secs_listener(lambda name, s, **kw: events.append(name))
r = js.Renderer(js.load_scene(sys.argv[2]).with_size(14))
r(r.params0).block_until_ready()
from jaxshade.rendering.image import TRACE_COUNT
from jaxshade.compilation.store import STATS
print(events.count("/jax/compilation_cache/cache_misses"),
      events.count("/jax/compilation_cache/cache_hits"),
      events.count("/jax/core/compile/jaxpr_to_mlir_module_duration"),
      STATS["executable_loaded"], TRACE_COUNT[0])
"""


def test_eager_render_is_kept_in_the_persistent_cache(tmp_path, data_dir):
    """An eager render's program holds no host callback, so JAX writes it to the persistent
    compilation cache (issue 15: "a second run of the same kind of work compiles nothing");
    its lowered program and its compiled executable are in the program store, so a second
    process neither traces nor lowers the render, and compiles nothing."""
    import subprocess
    import sys

    run = [sys.executable, "-c", _CACHED_RENDER, str(tmp_path), str(data_dir / "two-lights.json")]
    env = {**os.environ, "JAXSHADE_CACHE_DIR": str(tmp_path)}
    first = subprocess.run(run, capture_output=True, text=True, env=env, timeout=600)
    assert first.returncode == 0, first.stderr
    misses, hits, lowered, loaded, traces = map(int, first.stdout.split()[-5:])
    assert misses >= 1 and hits == 0 and lowered >= 1 and loaded == 0 and traces >= 1
    assert any(p.name.startswith("jit_") for p in tmp_path.iterdir())
    # the lowered program and its executable are kept too (jaxshade.compilation.store)
    assert list((tmp_path / "programs").glob("render-*.jaxexport"))
    assert list((tmp_path / "programs").glob("render-*.xlaexec"))
    second = subprocess.run(run, capture_output=True, text=True, env=env, timeout=600)
    assert second.returncode == 0, second.stderr
    misses, hits, lowered_again, loaded, traces = map(int, second.stdout.split()[-5:])
    assert misses == 0 and traces == 0 and loaded == 1
    # the render is not lowered again: what lowering is left (a scalar conversion or two) is
    # fewer programs than the first process lowered, each a persistent-cache hit
    assert lowered_again < lowered and hits == lowered_again
