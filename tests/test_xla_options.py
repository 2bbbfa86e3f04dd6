"""Tests for ``jaxshade.compilation.options`` (issue 15: the programs are compiled with XLA options
that compile fast): the setting and its errors, that JAX accepts the options, that a program
wrapped with them may be called inside another trace (JAX allows ``compiler_options`` on a
top-level jit only), and that an image compiled with them equals XLA's defaults' to rounding.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxshade import Renderer
from jaxshade.compilation import options as xla_options
from jaxshade.scene.document import load_scene

jax.config.update("jax_enable_x64", True)


def test_setting_default_explicit_and_bad(monkeypatch):
    monkeypatch.delenv(xla_options.ENV_VAR, raising=False)
    assert xla_options.setting() == "fast-compile"
    monkeypatch.setenv(xla_options.ENV_VAR, "  ")
    assert xla_options.setting() == "fast-compile"
    monkeypatch.setenv(xla_options.ENV_VAR, "Default")
    assert xla_options.setting() == "default"
    assert xla_options.compiler_options() == {}
    monkeypatch.setenv(xla_options.ENV_VAR, "fastest-compile")
    assert xla_options.compiler_options() == {**xla_options.CPU_FAST_COMPILE,
                                              "xla_backend_optimization_level": 0}  # fmt: skip
    monkeypatch.setenv(xla_options.ENV_VAR, "O3")
    with pytest.raises(ValueError,
                       match="JAXSHADE_XLA='O3'.*'fast-compile', 'fastest-compile', 'default'"):
        xla_options.setting()


def test_cpu_gets_the_fast_compile_options(monkeypatch):
    # This jaxlib accepts them (were they refused, compiler_options() would be {}: a newer
    # XLA that dropped one must be noticed here, not as a silent slowdown).
    monkeypatch.delenv(xla_options.ENV_VAR, raising=False)
    assert jax.default_backend() == "cpu"
    assert xla_options.compiler_options() == xla_options.CPU_FAST_COMPILE


def test_wrapped_function_works_top_level_and_nested():
    calls = []

    def f(x):
        calls.append(1)  # trace-time side effect
        return jnp.sin(x) * 2.0

    g = xla_options.jit(f)
    x = jnp.linspace(0.0, 1.0, 5)
    top = g(x)  # top level: the jit with the options
    nested = jax.jit(lambda y: g(y) + 1.0)(x) - 1.0  # inside a trace: the plain jit
    vmapped = jax.vmap(g)(x)
    grad = jax.grad(lambda y: g(y).sum())(x)
    np.testing.assert_allclose(top, 2.0 * np.sin(np.asarray(x)), rtol=0, atol=1e-15)
    np.testing.assert_allclose(nested, top, rtol=0, atol=1e-15)
    np.testing.assert_allclose(vmapped, top, rtol=0, atol=1e-15)
    np.testing.assert_allclose(grad, 2.0 * np.cos(np.asarray(x)), rtol=0, atol=1e-15)
    # .lower (ahead-of-time use) goes to the top-level jit
    np.testing.assert_allclose(g.lower(x).compile()(x), top, rtol=0, atol=0)
    assert g.__name__ == "f" and g.__wrapped__ is f


def test_image_with_the_options_equals_xla_defaults(data_dir):
    # Same program, other LLVM optimisation: the images may differ by rounding only (float64;
    # 1e-13 is the JAX-vs-reference tolerance of tests/test_render.py, far above rounding).
    r = Renderer(load_scene(data_dir / "cube-on-floor.json").with_size(32), dtype=jnp.float64)
    p = r.params0
    fast = jax.jit(lambda q: r(q), compiler_options=xla_options.CPU_FAST_COMPILE)(p)
    plain = jax.jit(lambda q: r(q))(p)
    assert float(jnp.max(plain)) > 0.1  # something is lit
    np.testing.assert_allclose(fast, plain, rtol=0, atol=1e-13)


def test_cli_refuses_a_bad_setting_before_any_work(monkeypatch, capsys, data_dir, tmp_path):
    from jaxshade.cli import main

    monkeypatch.setenv(xla_options.ENV_VAR, "bogus")
    out = tmp_path / "x.npy"
    rc = main(["render", str(data_dir / "cube-on-floor.json"), "-o", str(out), "--path", "jax"])
    assert rc == 2
    assert "JAXSHADE_XLA='bogus'" in capsys.readouterr().err
    assert not out.exists()


def test_preferring_applies_when_unset_and_the_user_setting_wins(monkeypatch):
    monkeypatch.delenv(xla_options.ENV_VAR, raising=False)
    with xla_options.preferring("fastest-compile"):
        assert xla_options.setting() == "fastest-compile"
        with xla_options.preferring("default"):
            assert xla_options.compiler_options() == {}
        assert xla_options.compiler_options()["xla_backend_optimization_level"] == 0
    assert xla_options.setting() == "fast-compile"
    monkeypatch.setenv(xla_options.ENV_VAR, "default")
    with xla_options.preferring("fastest-compile"):
        assert xla_options.setting() == "default"
    with pytest.raises(ValueError, match="preferring\\('O0'\\)"):
        with xla_options.preferring("O0"):
            pass


def test_a_wrapped_function_compiles_once_per_setting(monkeypatch):
    monkeypatch.delenv(xla_options.ENV_VAR, raising=False)
    g = xla_options.jit(lambda x: x * 3.0)
    x = jnp.ones(3)
    g(x)
    with xla_options.preferring("fastest-compile"):
        g(x)
        g(x)
    g(x)
    # one top-level jit per setting, each compiled once (JAX's own count of its programs)
    jitted = list(g._tops.values())
    assert len(jitted) == 2 and [j._cache_size() for j in jitted] == [1, 1]


def test_local_search_fits_with_fastest_compile_and_global_with_the_default(monkeypatch):
    from jaxshade.fitting import search

    monkeypatch.delenv(xla_options.ENV_VAR, raising=False)
    seen = []

    class Problem:
        renderer, params0 = None, None

        def fit_from(self, renderer, params):
            seen.append(xla_options.setting())
            raise RuntimeError("stop")  # the setting is all this test needs

    with pytest.raises(RuntimeError, match="stop"):
        search.LocalSearch()(Problem())
    with pytest.raises(RuntimeError, match="stop"):
        search.LocalSearch(prefer=None)(Problem())  # a multi-start's fits: the process's own
    assert seen == ["fastest-compile", "fast-compile"]
    assert xla_options.setting() == "fast-compile"


def test_the_options_probe_is_noted_in_the_program_store(tmp_path, monkeypatch):
    """With the program store on, a jaxlib's acceptance of the options is noted there once:
    a later process (the in-process cache cleared) takes the options without probing (here:
    jax.jit fails if called), while without the store the probe runs and a refusal means
    XLA's defaults."""
    from jaxshade.compilation import store as program_store

    expected = tuple(xla_options.CPU_FAST_COMPILE.items())
    try:
        program_store.use_folder(tmp_path / "programs")
        xla_options._for.cache_clear()
        assert xla_options._for("fast-compile", "cpu") == expected
        (note,) = (tmp_path / "programs").glob("xla-options-*.note")

        def refuse(*a, **k):
            raise RuntimeError("probed")

        monkeypatch.setattr(jax, "jit", refuse)
        xla_options._for.cache_clear()
        assert xla_options._for("fast-compile", "cpu") == expected  # from the note
        note.unlink()
        xla_options._for.cache_clear()
        assert xla_options._for("fast-compile", "cpu") == ()  # probed, refused: defaults
        assert not note.exists()
        program_store.use_folder(None)
        xla_options._for.cache_clear()
        assert xla_options._for("fast-compile", "cpu") == ()  # no store: probed
    finally:
        monkeypatch.undo()
        program_store.use_folder(None)
        xla_options._for.cache_clear()
