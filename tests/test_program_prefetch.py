"""Tests for ``jaxshade.compilation.prefetch``: a command run again reads its stored executables
ahead, in a thread, and the store uses them only when its own key asks for that file.

In-process tests switch the store on in ``tmp_path`` and stand in for "a later process" by
forgetting the loaded programs (``program_store.clear_memo``) and the read-ahead
(``program_prefetch.reset``). Images from a prefetched executable are the same program's, so
they are compared for equality."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import jax
import numpy as np
import pytest

from jaxshade import Renderer
from jaxshade.compilation import prefetch as pf
from jaxshade.compilation import store as program_store
from jaxshade.scene.document import load_scene

jax.config.update("jax_enable_x64", True)


@pytest.fixture
def store(tmp_path):
    folder = program_store.use_folder(tmp_path / "programs")
    program_store.clear_memo()
    pf.reset()
    before = dict(program_store.STATS)
    yield folder, lambda k: program_store.STATS[k] - before.get(k, 0)
    pf.reset()
    program_store.use_folder(None)
    program_store.clear_memo()


def _image(scene) -> np.ndarray:
    r = Renderer(scene)
    return np.asarray(r(r.params0))


def _as_new_process() -> None:
    pf._finish()  # what the exit of the process before does: the hint is written
    pf.reset()
    program_store.clear_memo()


def test_a_command_run_again_reads_its_executable_ahead(store, data_dir):
    folder, delta = store
    scene = load_scene(data_dir / "two-lights.json").with_size(14)
    assert program_store.prefetch("render two-lights") == 0  # no hint yet
    first = _image(scene)
    assert delta("executable_saved") == 1
    _as_new_process()
    (hint,) = folder.glob("hint-*" + pf.SUFFIX_HINT)
    (binary,) = folder.glob("render-*" + program_store.SUFFIX_EXECUTABLE)
    assert hint.read_text().split() == [binary.name]

    assert program_store.prefetch("render two-lights") == 1
    second = _image(scene)
    assert delta("executable_prefetched") == 1 and delta("executable_loaded") == 1
    np.testing.assert_array_equal(second, first)
    mtime = hint.stat().st_mtime_ns
    _as_new_process()
    assert hint.stat().st_mtime_ns == mtime  # the same executables: the hint is not rewritten

    # another command line has a hint of its own (none yet): nothing read ahead, the store
    # reads the file itself
    assert program_store.prefetch("render two-lights, another -o") == 0
    np.testing.assert_array_equal(_image(scene), first)
    assert delta("executable_prefetched") == 1 and delta("executable_loaded") == 2


def test_a_wrong_hint_costs_nothing_but_the_read(store, data_dir):
    """A hint naming files outside the folder, missing files or a damaged executable: none
    is trusted; the render reads (or compiles) what its key names and gives the same image."""
    folder, delta = store
    scene = load_scene(data_dir / "two-lights.json").with_size(14)
    first = _image(scene)
    _as_new_process()
    (binary,) = folder.glob("render-*" + program_store.SUFFIX_EXECUTABLE)
    hint = program_store.hint_path("render")
    hint.write_text(f"../../etc/passwd\nnot-there.xlaexec\n{binary.name}\n")
    binary.write_bytes(b"not an executable")
    assert program_store.prefetch("render") == 1  # only the one file of the folder that exists
    second = _image(scene)
    assert delta("executable_prefetched") == 0 and delta("executable_failed") == 1
    np.testing.assert_array_equal(second, first)
    _as_new_process()
    assert hint.read_text().split() == [binary.name]  # rewritten with what was used


def test_the_store_off_reads_nothing_ahead(tmp_path):
    program_store.use_folder(None)
    pf.reset()
    try:
        assert program_store.prefetch("render") == 0
        assert pf.take(tmp_path / "x.xlaexec") is None
    finally:
        pf.reset()


_CHILD = """
import json, sys
from jaxshade.cli import main
from jaxshade.compilation import store as program_store
rc = main(sys.argv[1:])
print(json.dumps({"rc": rc, **program_store.STATS}))
"""


def _cli_child(tmp_path, args):
    env = {**os.environ, "JAXSHADE_CACHE_DIR": str(tmp_path / "cache")}
    p = subprocess.run([sys.executable, "-c", _CHILD, *args], capture_output=True, text=True,
                       env=env, cwd=tmp_path, timeout=600)  # fmt: skip
    assert p.returncode == 0, p.stderr[-3000:]
    return json.loads(p.stdout.strip().splitlines()[-1])


def test_render_from_the_command_line_reads_ahead_the_second_time(tmp_path, data_dir):
    scene = load_scene(data_dir / "two-lights.json").with_size(14)
    path = tmp_path / "s.json"
    from jaxshade.scene.document import save_scene

    save_scene(scene, path)
    args = ["render", str(path), "-o", "a.npy", "--path", "jax"]
    first = _cli_child(tmp_path, args)
    assert first["rc"] == 0 and first.get("executable_saved") == 1
    a = np.load(tmp_path / "a.npy")
    second = _cli_child(tmp_path, args)
    assert second.get("executable_prefetched") == 1 and not second.get("executable_saved")
    np.testing.assert_array_equal(np.load(tmp_path / "a.npy"), a)
