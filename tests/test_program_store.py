"""Tests for ``jaxshade.compilation.store`` (issue 15: a second process traces and lowers nothing)
and for the fit's bucket floor (a refreshed renderer keeps its padded sizes).

The store is switched on per test (``use_folder(tmp_path)``) and off again; the suite's
compilation cache stays off (conftest). "Traced" is observed with
``jaxshade.rendering.image.TRACE_COUNT``, which the render body increments at trace time only.
The stored programs are the same StableHLO as the traced ones, so results are compared for
equality (any difference would be a different program, not rounding).
"""

from __future__ import annotations

import json
import time

import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx
import pytest

from jaxshade import Renderer
from jaxshade.cli import main
from jaxshade.compilation import store as program_store
from jaxshade.fitting.parameterisations import Identity
from jaxshade.fitting.select import Selection, select_ambient
from jaxshade.fitting.solvers import clear_caches, run_solve
from jaxshade.rendering.image import TRACE_COUNT
from jaxshade.scene.document import load_scene, save_scene

jax.config.update("jax_enable_x64", True)


@pytest.fixture
def store(tmp_path):
    """The program store on in ``tmp_path / "programs"`` for one test, off afterwards."""
    folder = program_store.use_folder(tmp_path / "programs")
    program_store.clear_memo()
    before = dict(program_store.STATS)
    yield folder, lambda k: program_store.STATS[k] - before.get(k, 0)
    program_store.use_folder(None)
    program_store.clear_memo()


def test_a_stored_render_is_the_traced_one_and_a_later_load_traces_nothing(store, data_dir):
    folder, delta = store
    scene = load_scene(data_dir / "two-lights.json").with_size(14)
    program_store.use_folder(None)
    plain = np.asarray(Renderer(scene)(Renderer(scene).params0))  # traced, no store
    program_store.use_folder(folder)

    r = Renderer(scene)
    first = np.asarray(r(r.params0))
    assert delta("exported") == 1 and delta("loaded") == 0
    assert delta("executable_saved") == 1 and delta("executable_loaded") == 0
    assert len(list(folder.glob("render-*" + program_store.SUFFIX))) == 1
    assert len(list(folder.glob("render-*" + program_store.SUFFIX_EXECUTABLE))) == 1
    np.testing.assert_array_equal(first, plain)

    program_store.clear_memo()  # as a new process: the files are all there is
    traces = TRACE_COUNT[0]
    r2 = Renderer(scene)
    second = np.asarray(r2(r2.params0))
    assert delta("executable_loaded") == 1 and delta("loaded") == 0  # the executable itself
    assert delta("exported") == 1 and delta("executable_saved") == 1
    assert TRACE_COUNT[0] == traces  # read, not traced
    np.testing.assert_array_equal(second, plain)

    # without the executable (another machine's CPU, another XLA setting) the lowered
    # program is read and compiled, and its executable stored again
    for p in folder.glob("render-*" + program_store.SUFFIX_EXECUTABLE):
        p.unlink()
    program_store.clear_memo()
    r3 = Renderer(scene)
    third = np.asarray(r3(r3.params0))
    assert delta("loaded") == 1 and delta("executable_saved") == 2
    assert TRACE_COUNT[0] == traces
    np.testing.assert_array_equal(third, plain)


def _scale(s, a):
    return (s * a,)


def _qr_r(a):
    return (jnp.linalg.qr(a)[1],)


def test_an_executable_is_keyed_by_this_machine_and_falls_back_on_other_types(store,
                                                                              monkeypatch):
    """An executable's key adds the compile options and the host to its program's; a call
    with argument types the executable was not compiled for goes to the lowered program."""
    folder, delta = store
    k = program_store.program_key("double", "double-v2", (jnp.ones(3),))
    e = program_store.executable_key(k)
    assert e != k and e == program_store.executable_key(k)
    monkeypatch.setenv("XLA_FLAGS", "--xla_cpu_enable_fast_math=false")
    assert program_store.executable_key(k) != e
    monkeypatch.delenv("XLA_FLAGS")
    monkeypatch.setenv("JAXSHADE_XLA", "default")
    assert program_store.executable_key(k) != e
    monkeypatch.delenv("JAXSHADE_XLA")

    x = jnp.arange(4.0)
    program_store.stored("scale", _scale, "scale-v1", (jnp.asarray(3.0), x))
    program_store.clear_memo()
    call = program_store.stored("scale", _scale, "scale-v1", (jnp.asarray(3.0), x))
    assert delta("executable_loaded") == 1 and delta("loaded") == 0
    np.testing.assert_array_equal(call(jnp.asarray(3.0), x)[0], 3.0 * np.arange(4.0))
    np.testing.assert_array_equal(call(2.0, x)[0], 2.0 * np.arange(4.0))  # a Python float
    assert delta("loaded") == 0
    # float32 where the program takes float64: the executable refuses the types, the lowered
    # program is read and names the mismatch (as a program without an executable would)
    with pytest.raises(ValueError, match="float64 and called with float32"):
        call(jnp.asarray(3.0), x.astype(jnp.float32))
    assert delta("loaded") == 1
    np.testing.assert_array_equal(call(jnp.asarray(5.0), x)[0], 5.0 * np.arange(4.0))


def test_a_program_with_lapack_calls_keeps_only_its_lowered_form(store):
    """LAPACK (QR here, as in a Levenberg–Marquardt step) is set up while lowering: an
    executable of such a program loaded without lowering would run an uninitialised LAPACK
    (a segmentation fault). So none is stored, and a later load reads the lowered program."""
    folder, delta = store
    a = jnp.asarray([[2.0, 1.0], [1.0, 3.0], [0.5, -1.0]])
    want = np.linalg.qr(np.asarray(a))[1]
    r = program_store.stored("qr", _qr_r, "qr-v1", (a,))(a)[0]
    assert delta("executable_refused") == 1 and delta("executable_saved") == 0
    assert not list(folder.glob("qr-*" + program_store.SUFFIX_EXECUTABLE))
    np.testing.assert_allclose(np.abs(np.asarray(r)), np.abs(want), rtol=0, atol=1e-12)
    program_store.clear_memo()
    again = program_store.stored("qr", _qr_r, "qr-v1", (a,))(a)[0]
    assert delta("loaded") == 1 and delta("executable_loaded") == 0
    np.testing.assert_array_equal(np.asarray(again), np.asarray(r))


def test_keys_separate_what_differs_and_refuse_addresses(store):
    folder, delta = store
    x = jnp.ones(3)
    k = program_store.program_key("f", "spec-a", (x,))
    assert k == program_store.program_key("f", "spec-a", (jnp.zeros(3),))  # values: no part
    assert k != program_store.program_key("f", "spec-b", (x,))
    assert k != program_store.program_key("g", "spec-a", (x,))
    assert k != program_store.program_key("f", "spec-a", (jnp.ones(4),))
    assert k != program_store.program_key("f", "spec-a", (jnp.ones(3, jnp.float32),))
    assert k != program_store.program_key("f", "spec-a", ((x,),))  # another tree
    fn = lambda a: (a + 1,)
    assert program_store.program_key("f", repr(fn), (x,)) is None  # "<function ... at 0x...>"
    # equinox's repr names functions without their address: the key must still refuse those
    # it cannot pin (a lambda; a function of this test module, whose code is not hashed)
    lm = optx.LevenbergMarquardt(rtol=1e-8, atol=1e-8)
    assert program_store.program_key("f", ("spec", lm), (x,)) is not None
    for norm in (lambda v: jnp.max(jnp.abs(v)), _user_norm):
        mine = optx.LevenbergMarquardt(rtol=1e-8, atol=1e-8, norm=norm)
        assert " at 0x" not in repr(mine)
        assert program_store.program_key("f", ("spec", mine), (x,)) is None
    # a selection is keyed by its name only when a helper made it (the name says it all)
    assert program_store.program_key("f", select_ambient(), (x,)) is not None
    by_hand = Selection("select_ambient()", lambda p: 2.0 * p.ambient, Identity())
    assert program_store.program_key("f", by_hand, (x,)) is None
    assert program_store.stored("f", fn, repr(fn), (x,)) is None
    assert delta("unstable") == 1 and not folder.exists()


def _user_norm(x):
    return jnp.max(jnp.abs(x))


def test_a_damaged_file_is_exported_again(store):
    folder, delta = store
    x = jnp.arange(4.0)
    fn = lambda a: (2.0 * a, jnp.sum(a))
    call = program_store.stored("double", fn, "double-v1", (x,))
    np.testing.assert_array_equal(call(x)[0], 2.0 * np.arange(4.0))
    (path,) = folder.glob("double-*" + program_store.SUFFIX)
    (binary,) = folder.glob("double-*" + program_store.SUFFIX_EXECUTABLE)
    path.write_bytes(b"not a program")
    binary.write_bytes(b"not an executable")
    program_store.clear_memo()
    again = program_store.stored("double", fn, "double-v1", (x,))
    assert delta("failed") == 1 and delta("exported") == 2
    assert delta("executable_failed") == 1 and delta("executable_saved") == 2
    out = again(x + 1)
    np.testing.assert_array_equal(out[0], 2.0 * np.arange(1.0, 5.0))
    assert float(out[1]) == 10.0
    # a function that does not return a tuple cannot be stored: no program, nothing written
    assert program_store.stored("bad", lambda a: a, "bad-v1", (x,)) is None
    assert delta("failed") == 2 and not list(folder.glob("bad-*"))


def _moved_light(scene):
    return scene.with_light(0, position=scene.lights[0].position + np.array([0.6, -0.5, 0.77]))


def test_refresh_keeps_the_padded_sizes_of_the_renderer_before(data_dir):
    """A fit's new topology must not shrink its size bucket (that would compile the solver
    step again); the padding changes no pixel."""
    scene = load_scene(data_dir / "cube-on-floor.json").with_size(24)
    moved = _moved_light(scene)
    r = Renderer(scene)
    fresh = Renderer(moved)
    assert fresh.signature != r.signature  # the light's move changes the topology
    s_old, s_fresh = r.split()[0], fresh.split()[0]
    assert (s_fresh.n_vertices, s_fresh.layers) != (s_old.n_vertices, s_old.layers)  # sizes too
    r2 = r.refresh(fresh.params0)
    s2 = r2.split()[0]
    assert r2.signature == fresh.signature
    for a, b in ((s2.n_planes, s_old.n_planes), (s2.n_vertices, s_old.n_vertices)):
        assert a >= b
    for new, old in zip(s2.layers, s_old.layers, strict=True):
        assert all(n >= o for n, o in zip(new, old, strict=True))
    np.testing.assert_allclose(np.asarray(r2(fresh.params0)), np.asarray(fresh(fresh.params0)),
                               rtol=0, atol=1e-13)  # fmt: skip
    # with_topology alone keeps its own sizes unless asked
    plain = r.with_topology(fresh.topology, fresh.params0).split()[0]
    assert plain == fresh.split()[0]


TRACES = [0]


def _residual(y, a):
    TRACES[0] += 1  # at trace time only
    target, scale = a
    return scale * jnp.stack([y[0] ** 2 + y[1] - target[0], y[0] - y[1] ** 3 - target[1],
                              jnp.sin(y[0]) - target[2]])  # fmt: skip


@pytest.mark.parametrize("solver", [optx.LevenbergMarquardt(rtol=1e-10, atol=1e-12),
                                    optx.BFGS(rtol=1e-10, atol=1e-12)], ids=["lm", "bfgs"])
def test_a_solve_reads_its_stored_steps_and_traces_nothing(store, solver):
    """run_solve with the store on: init, step and postprocess are exported by the first
    solve; a second (in-process caches dropped, as in a new process) loads all three, traces
    no residual and takes the same steps to the same answer."""
    folder, delta = store
    truth = np.array([0.7, -0.4])
    target = jnp.asarray([truth[0] ** 2 + truth[1], truth[0] - truth[1] ** 3, np.sin(truth[0])])
    args = (target, jnp.asarray(1.0))
    outs = []
    for _ in range(2):
        clear_caches()
        program_store.clear_memo()
        traces = TRACES[0]
        out = run_solve(_residual, solver, jnp.asarray([0.5, -0.2]), args, max_steps=200,
                        cache_key=("test_program_store._residual", 1))  # fmt: skip
        outs.append((out, TRACES[0] - traces))
    (first, first_traces), (second, second_traces) = outs
    assert first_traces >= 1 and second_traces == 0
    assert delta("exported") == 3
    assert delta("loaded") + delta("executable_loaded") == 3  # each read, lowered or compiled
    names = sorted(p.name.split("-")[1] for p in folder.glob("fit-*" + program_store.SUFFIX))
    assert names == ["init", "post", "step"]
    assert first.steps == second.steps and first.losses == second.losses
    np.testing.assert_array_equal(np.asarray(first.y), np.asarray(second.y))
    np.testing.assert_allclose(np.asarray(second.y), truth, rtol=0, atol=1e-6)


@pytest.mark.long
def test_a_second_fit_reads_its_programs_and_traces_no_render(store, data_dir, tmp_path,
                                                               capsys, monkeypatch):  # fmt: skip
    """fit-light with the store on (slow: two full compiles of a fit step, ~100 s; the
    default suite tests the store with the solve above): the first fit exports its solver's
    init, step and postprocess; after the in-process caches are dropped (as in a new
    process) the same fit loads all three, traces no render, and ends at the same estimate."""
    folder, delta = store
    monkeypatch.setenv("JAXSHADE_CACHE_DIR", "off")  # the verb must not move the store
    scene = load_scene(data_dir / "cube-on-floor.json").with_size(12)
    save_scene(scene, tmp_path / "scene.json")
    truth = scene.lights[0].position + np.array([0.3, -0.2, 0.25])
    target = Renderer(scene.with_light(0, position=truth))
    np.save(tmp_path / "target.npy", np.asarray(target(target.params0)))
    argv = ["fit-light", str(tmp_path / "scene.json"), str(tmp_path / "target.npy"), "--json"]

    results = []
    for _ in range(2):
        clear_caches()
        program_store.clear_memo()
        traces = TRACE_COUNT[0]
        assert main(argv) == 0
        results.append((json.loads(capsys.readouterr().out), TRACE_COUNT[0] - traces))
    (first, _), (second, second_traces) = results
    names = sorted(p.name.split("-")[1] for p in folder.glob("fit-*" + program_store.SUFFIX))
    assert names == ["init", "post", "step"]
    assert delta("loaded") + delta("executable_loaded") >= 3
    assert second_traces == 0
    assert first["verdict"] == second["verdict"] == "converged"
    assert second["position"] == first["position"]
    assert np.max(np.abs(np.asarray(second["position"]) - truth)) <= 1e-6 * scene.diagonal


def test_a_stored_solve_counts_reading_its_step_and_postprocess_as_compile_time(store,
                                                                               monkeypatch):
    """A stored step and postprocess are read and compiled on first use, inside the solve:
    that time is in the solve's ``compile_seconds`` (it once was not: a cold fit reported
    4 s of compiling out of 28), and a later solve of the same problem counts none."""
    spent = [0.0]
    real = program_store.stored

    def timed(*a, **k):
        t = time.perf_counter()
        try:
            return real(*a, **k)
        finally:
            spent[0] += time.perf_counter() - t

    monkeypatch.setattr(program_store, "stored", timed)
    target = jnp.asarray([0.7**2 - 0.4, 0.7 + 0.4**3, np.sin(0.7)])
    args = (target, jnp.asarray(1.0))
    clear_caches()
    program_store.clear_memo()

    def solve():
        return run_solve(_residual, optx.LevenbergMarquardt(rtol=1e-10, atol=1e-12),
                         jnp.asarray([0.5, -0.2]), args, max_steps=200,
                         cache_key=("test_program_store._residual", 2))  # fmt: skip

    first = solve()
    assert first.steps > 0 and spent[0] > 0
    assert first.compile_seconds >= spent[0]  # init, step and postprocess all counted
    assert solve().compile_seconds == 0.0  # the same compiled solve, reused in-process


_STORED_RENDER = """
import sys, jax
import jaxshade as js
import jaxshade.compilation.store as ps
from jaxshade.compilation.store import STATS
if sys.argv[3] == "old":  # as before the rule: store what the persistent cache gave
    ps._cache_hits = lambda: 0
js.enable_compilation_cache(sys.argv[1])
jax.config.update("jax_enable_x64", True)
r = js.Renderer(js.load_scene(sys.argv[2]).with_size(14))
print(float(r(r.params0).sum()))
print(*(STATS[k] for k in ("executable_saved", "executable_loaded",
                           "executable_not_compiled_here", "executable_broken")))
"""


def _render_child(cache, data_dir, mode="new"):
    """A fresh process rendering two-lights at 14² with the program store in ``cache``
    (``mode`` "old": without the rule against storing a persistent-cache read): (the image's
    sum, (executables saved, loaded, not compiled here, broken))."""
    import os
    import subprocess
    import sys

    run = [sys.executable, "-c", _STORED_RENDER, str(cache), str(data_dir / "two-lights.json"),
           mode]  # fmt: skip
    env = {**os.environ, "JAXSHADE_CACHE_DIR": str(cache)}
    p = subprocess.run(run, capture_output=True, text=True, env=env, timeout=600)
    assert p.returncode == 0, p.stderr[-3000:]
    total, counts = p.stdout.strip().splitlines()[-2:]
    return float(total), tuple(map(int, counts.split()))


def test_an_executable_read_from_the_persistent_cache_is_not_stored(tmp_path, data_dir):
    """XLA:CPU serialises an executable it read from the persistent cache without the kernels
    it was loaded with (a later process fails: "Function ..._fusion not found"). So when a
    process finds no stored executable but the program in JAX's cache (here: the executable
    file deleted), it runs the program and stores nothing; the next process still renders,
    from the lowered program, the same image."""
    first, counts = _render_child(tmp_path, data_dir)
    assert counts == (1, 0, 0, 0)  # compiled here: stored
    (binary,) = (tmp_path / "programs").glob("render-*" + program_store.SUFFIX_EXECUTABLE)
    binary.unlink()
    second, counts = _render_child(tmp_path, data_dir)
    assert counts == (0, 0, 1, 0)  # a persistent-cache hit: not stored
    assert not list((tmp_path / "programs").glob("render-*" + program_store.SUFFIX_EXECUTABLE))
    third, counts = _render_child(tmp_path, data_dir)
    assert counts == (0, 0, 1, 0) and first == second == third


def test_a_broken_executable_falls_back_to_the_lowered_program(tmp_path, data_dir):
    """An executable re-serialised after a persistent-cache read (what the rule above
    prevents; made here by switching the rule off in the second process) lacks kernels. A
    process that loads one runs the lowered program instead, gives the same image, and
    deletes the broken file."""
    first, counts = _render_child(tmp_path, data_dir)
    assert counts == (1, 0, 0, 0)
    (binary,) = (tmp_path / "programs").glob("render-*" + program_store.SUFFIX_EXECUTABLE)
    binary.unlink()
    second, counts = _render_child(tmp_path, data_dir, "old")
    assert counts == (1, 0, 0, 0) and binary.exists()  # stored from the cache's executable
    third, (saved, loaded, _, broken) = _render_child(tmp_path, data_dir)
    assert third == first == second and saved == 0 and loaded == 1
    if broken:  # (this XLA: always) the broken file is gone; the lowered program ran
        assert not binary.exists()


def test_programs_of_different_keys_are_made_concurrently_and_one_key_once(store):
    """A fit makes the eye layer's program in a thread while it makes its solver's: a thread
    making one program must not hold up another thread's different one (each key has its
    own lock), and two threads asking for one program make it once."""
    import threading

    folder, delta = store
    tracing = threading.Event()
    release = threading.Event()

    def slow(s, a):
        tracing.set()
        assert release.wait(60), "the other program was held up behind this one"
        return (s * a,)

    x = jnp.arange(3.0)
    out = {}
    t = threading.Thread(target=lambda: out.setdefault(
        "slow", program_store.stored("slow", slow, "slow-v1", (jnp.asarray(2.0), x))))
    t.start()
    assert tracing.wait(60)
    fast = program_store.stored("scale", _scale, "scale-v1", (jnp.asarray(3.0), x))
    np.testing.assert_array_equal(fast(jnp.asarray(3.0), x)[0], 3.0 * np.arange(3.0))
    release.set()
    t.join(60)
    np.testing.assert_array_equal(out["slow"](jnp.asarray(2.0), x)[0], 2.0 * np.arange(3.0))
    assert delta("exported") == 2

    # one key from two threads at once: one export, one callable
    program_store.clear_memo()
    for f in folder.glob("*"):
        f.unlink()
    calls = []
    both = [threading.Thread(target=lambda: calls.append(program_store.stored(
        "scale", _scale, "scale-v1", (jnp.asarray(3.0), x)))) for _ in range(2)]
    for b in both:
        b.start()
    for b in both:
        b.join(60)
    assert len(calls) == 2 and calls[0] is calls[1]
    assert delta("exported") == 3
