"""The command line: the verb registry, exit codes and messages, and ``jaxshade check``."""

from __future__ import annotations

import importlib
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from jaxshade import cli


def _run(capsys, *argv):
    rc = cli.main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


def _catalogue_names():
    here = Path(__file__).resolve().parent / "bad_scenes"
    return sorted(json.loads((here / "catalogue.json").read_text()))


def test_registry_lists_importable_verbs():
    assert "check" in cli.COMMANDS
    assert len(set(cli.COMMANDS)) == len(cli.COMMANDS)
    for name in cli.COMMANDS:
        mod = importlib.import_module(f"jaxshade.cli.{name}")
        assert callable(mod.add_parser) and callable(mod.run)


def test_help_everywhere(capsys):
    rc, out, _ = _run(capsys, "--help")
    assert rc == 0 and "check" in out
    for verb in cli.build_parser()._subparsers._group_actions[0].choices:
        rc, out, _ = _run(capsys, verb, "--help")
        assert rc == 0 and "usage: jaxshade" in out, verb


def test_usage_errors_exit_2(capsys):
    rc, out, err = _run(capsys)
    assert rc == 2 and out == "" and "COMMAND is required" in err
    rc, out, err = _run(capsys, "no-such-verb")
    assert rc == 2 and "invalid choice" in err
    rc, out, err = _run(capsys, "check")
    assert rc == 2 and "SCENE" in err
    rc, out, err = _run(capsys, "check", "x.json", "--bogus")
    assert rc == 2 and "--bogus" in err


def test_check_summary(capsys, data_dir):
    path = str(data_dir / "cube-on-floor.json")
    rc, out, err = _run(capsys, "check", path)
    assert rc == 0 and err == ""
    assert "valid" in out and "polygons:  7" in out and "vertices:  28" in out


def test_check_json(capsys, data_dir):
    path = str(data_dir / "cube-on-floor.json")
    rc, out, err = _run(capsys, "check", path, "--json")
    assert rc == 0 and err == ""
    assert out.count("\n") == 1
    s = json.loads(out)
    # by hand: a 6 x 6 floor quad and a closed unit cube (6 quads) resting on it
    assert s["file"] == path and s["valid"] is True
    assert (s["objects"], s["polygons"], s["vertices"], s["lights"]) == (2, 7, 28, 1)
    assert s["point_lights"] == 1 and s["directional_lights"] == 0
    assert s["materials"] == 2 and s["holes"] == 0
    assert s["bounding_box"] == {"min": [-3.0, -3.0, 0.0], "max": [3.0, 3.0, 1.0]}


@pytest.mark.parametrize("name", _catalogue_names())
def test_check_bad_scene_exits_2_with_one_line(name, capsys, bad_scenes_dir):
    fragment = json.loads((bad_scenes_dir / "catalogue.json").read_text())[name]
    path = str(bad_scenes_dir / name)
    for extra in ((), ("--json",)):
        rc, out, err = _run(capsys, "check", path, *extra)
        assert rc == 2
        assert out == ""
        assert err.count("\n") == 1 and err.endswith("\n"), err
        assert path in err and fragment in err
        assert "Traceback" not in err


def test_check_missing_file(capsys, tmp_path):
    path = str(tmp_path / "missing.json")
    rc, out, err = _run(capsys, "check", path)
    assert rc == 2 and out == "" and err.count("\n") == 1
    assert path in err and "cannot read" in err


def test_internal_error_exit_1_with_hint(capsys, monkeypatch, data_dir):
    import jaxshade.cli.check as check

    def boom(*a, **k):
        raise RuntimeError("simulated bug")

    monkeypatch.setattr(check, "load_scene", boom)
    monkeypatch.delenv("JAXSHADE_DEBUG", raising=False)
    rc, out, err = _run(capsys, "check", str(data_dir / "cube-on-floor.json"))
    assert rc == 1 and out == ""
    assert err.count("\n") == 1
    assert "internal error: RuntimeError: simulated bug" in err and "JAXSHADE_DEBUG=1" in err
    assert "Traceback" not in err
    monkeypatch.setenv("JAXSHADE_DEBUG", "1")
    rc, out, err = _run(capsys, "check", str(data_dir / "cube-on-floor.json"))
    assert rc == 1 and "Traceback" in err and "simulated bug" in err


def _console_script() -> Path:
    script = Path(sys.executable).parent / "jaxshade"
    if not script.exists():
        pytest.skip("the jaxshade console script is not installed next to this python")
    return script


def test_console_script(data_dir, bad_scenes_dir):
    script = _console_script()
    env = {k: v for k, v in os.environ.items() if k != "JAXSHADE_DEBUG"}
    ok = subprocess.run(
        [str(script), "check", str(data_dir / "holes.json"), "--json"],
        capture_output=True, text=True, env=env, timeout=120,
    )  # fmt: skip
    assert ok.returncode == 0, ok.stderr
    assert json.loads(ok.stdout)["holes"] == 2
    bad = subprocess.run(
        [str(script), "check", str(bad_scenes_dir / "bowtie.json")],
        capture_output=True, text=True, env=env, timeout=120,
    )  # fmt: skip
    assert bad.returncode == 2 and bad.stdout == ""
    assert bad.stderr.count("\n") == 1 and "self-intersecting ring" in bad.stderr
    assert "Traceback" not in bad.stderr


def test_console_script_entry_is_console_main():
    # The installed script calls console_main (the heap frozen before the interpreter's exit),
    # not main: a stale install (`make venv` re-installs when pyproject.toml changes) or an
    # entry point edited back would silently lose it.
    text = _console_script().read_text()
    assert "console_main" in text


def test_console_main_freezes_the_heap_after_the_verb(monkeypatch):
    calls = []
    monkeypatch.setattr(cli, "main", lambda: calls.append("main") or 7)
    monkeypatch.setattr(cli.gc, "freeze", lambda: calls.append("freeze"))
    assert cli.console_main() == 7
    assert calls == ["main", "freeze"]  # after the verb, never before: it still allocates


def test_verb_runs_with_fewer_collections_and_restores_them(monkeypatch, capsys):
    # Inside a verb the first-generation threshold is 10,000 (JAX's tracing allocates millions
    # of objects); main also runs in-process, so the caller's thresholds come back, on an
    # error exit too.
    import jaxshade.cli.check as check

    seen = []

    def boom(*a, **k):
        seen.append(cli.gc.get_threshold())
        raise RuntimeError("simulated bug")

    monkeypatch.setattr(check, "load_scene", boom)
    before = cli.gc.get_threshold()
    cli.gc.set_threshold(700, 10, 10)
    try:
        rc, _, _ = _run(capsys, "check", "anything.json")
        assert rc == 1 and seen == [cli._GC_THRESHOLD]
        assert cli.gc.get_threshold() == (700, 10, 10)
    finally:
        cli.gc.set_threshold(*before)


# -- what the command line imports, and the compilation cache -------------------------------

ROOT = Path(__file__).resolve().parent.parent

# Runs each verb through jaxshade.cli.main in one fresh process and reports, after each, the
# exit status and which of JAX / optimistix / jaxtyping (0.1 s, only needed for annotations,
# which stay strings) / numpy.ma (15 ms, imported by numpy 2's first plain np.unique) /
# jaxshade.scene.patterns (importlib.resources: only scenes with a pattern table need it) are
# imported by then (stdout of the verbs is swallowed; the report is the last line).
_IMPORT_PROBE = """
import contextlib, io, json, sys
from jaxshade.cli import main
report = []
for argv in json.loads(sys.argv[1]):
    with contextlib.redirect_stdout(io.StringIO()):
        rc = main(argv)
    report.append([argv[0], rc, [m for m in ("jax", "optimistix", "jaxtyping", "numpy.ma",
                                             "jaxshade.scene.patterns") if m in sys.modules]])
print(json.dumps(report))
"""


def _child_env(**extra: str) -> dict[str, str]:
    """The environment of a child python: this checkout first on the path, no debug
    tracebacks, and the persistent compilation cache off unless ``extra`` says otherwise
    (so the suite never writes into the user's cache folder)."""
    env = {k: v for k, v in os.environ.items() if k != "JAXSHADE_DEBUG"}
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    env["JAXSHADE_CACHE_DIR"] = "off"
    env.update(extra)
    return env


def test_verbs_without_jax_do_not_import_it(tmp_path, data_dir):
    from jaxshade import load_scene, save_scene

    scene = str(tmp_path / "small.json")  # 16² so the reference render takes no time
    save_scene(load_scene(data_dir / "cube-on-floor.json").with_size(16), scene)
    verbs = [
        ["--help"],
        ["check", scene],
        ["areas", scene, "--json"],
        ["shadows", scene, "-o", str(tmp_path / "shadowed.json")],
        ["render", scene, "--path", "reference", "-o", str(tmp_path / "ref.npy")],
    ]
    done = subprocess.run(
        [sys.executable, "-c", _IMPORT_PROBE, json.dumps(verbs)],
        capture_output=True, text=True, env=_child_env(), timeout=300,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout.strip().splitlines()[-1])
    assert [r[0] for r in report] == [v[0] for v in verbs]
    for verb, rc, heavy in report:
        assert rc == 0, (verb, done.stderr)
        allowed = {"numpy.ma"} if verb == "render" else set()  # its coverage uses np.unique
        assert set(heavy) <= allowed, f"jaxshade {verb} imported {heavy}"
    assert np.load(tmp_path / "ref.npy").shape == (16, 16, 3)  # the render did run


def test_compilation_cache_folder(monkeypatch, tmp_path):
    from jaxshade.compilation.cache import cache_dir

    monkeypatch.setenv("JAXSHADE_CACHE_DIR", "off")
    assert cache_dir() is None
    monkeypatch.setenv("JAXSHADE_CACHE_DIR", " OFF ")
    assert cache_dir() is None
    monkeypatch.setenv("JAXSHADE_CACHE_DIR", str(tmp_path / "c"))
    assert cache_dir() == tmp_path / "c"
    assert cache_dir(tmp_path / "given") == tmp_path / "given"  # an explicit path wins
    assert cache_dir("off") is None
    monkeypatch.setenv("JAXSHADE_CACHE_DIR", "")  # empty: the user's cache folder
    default = cache_dir()
    assert default is not None and default.name == "jaxshade" and default.is_absolute()


def test_compilation_cache_off_changes_nothing(monkeypatch):
    import jax

    import jaxshade

    monkeypatch.setenv("JAXSHADE_CACHE_DIR", "off")
    before = jax.config.jax_compilation_cache_dir
    assert jaxshade.enable_compilation_cache() is None
    assert jax.config.jax_compilation_cache_dir == before


_CACHE_PROBE = """
import sys
import jax, jax.numpy as jnp
import jaxshade
where = jaxshade.enable_compilation_cache()
jax.block_until_ready(jax.jit(lambda x: jnp.sin(x) * 2.0 + 1.0)(jnp.arange(3.0)))
print(where, jax.config.jax_compilation_cache_dir)
"""


@pytest.mark.parametrize("how", ["env", "off"])
def test_compilation_cache_writes_where_told(tmp_path, how):
    folder = tmp_path / "cache"
    env = _child_env(JAXSHADE_CACHE_DIR=str(folder) if how == "env" else "off")
    done = subprocess.run([sys.executable, "-c", _CACHE_PROBE], capture_output=True,
                          text=True, env=env, timeout=300)
    assert done.returncode == 0, done.stderr
    where, jax_dir = done.stdout.split()
    if how == "off":
        assert where == jax_dir == "None" and not folder.exists()
        return
    assert Path(where) == Path(jax_dir) == folder
    written = [p for p in folder.rglob("*") if p.is_file()]
    assert written, "a tiny jitted run wrote nothing into the cache folder"
