"""Malformed non-scene inputs of the command line, and bad scenes through every verb.

Contract (``docs/cli.md``): bad input exits with status 2 and one stderr line naming the
file (or option) and the problem, no traceback; outputs are written atomically, so a failed
run leaves no requested output behind and an existing output byte-identical.

* ``tests/bad_inputs/catalogue.json``: target images (``fit-light`` / ``fit-bump``) and bump
  tables referenced by scenes (every verb that loads a scene); regenerate with
  ``tests/bad_inputs/make_bad_inputs.py``. Big or weird inputs are built here at test time.
* ``tests/bad_scenes/catalogue.json`` (``jaxshade check``'s catalogue) through ``render`` and
  ``fit-light`` too.
* Argument errors: :data:`ARG_CASES`. argparse's own usage errors print a ``usage:`` block
  before the one error line; those lines are allowed, the error line must still be one.
* Bounded time and memory: a few runs of the console script in a subprocess with
  ``RLIMIT_AS`` = 4 GiB and a timeout. The timeout is a safety bound against a hang, not a
  timing assertion.
"""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
from pathlib import Path

import make_bad_inputs as mk  # tests/bad_inputs/ is on pytest's pythonpath (pyproject.toml)
import numpy as np
import pytest

from jaxshade import cli

HERE = Path(__file__).resolve().parent
BAD = HERE / "bad_inputs"
SCENE = str(BAD / "scene.json")

CATALOGUE = json.loads((BAD / "catalogue.json").read_text())
BAD_SCENES = json.loads((HERE / "bad_scenes" / "catalogue.json").read_text())
AS_LIMIT = 4 << 30


def _run(capsys, *argv):
    rc = cli.main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


def _error_line(err: str) -> str:
    """The one error line of stderr (argparse's ``usage:`` block before it is allowed)."""
    lines = err.splitlines()
    if lines and lines[0].startswith("usage:"):
        lines = [ln for ln in lines if ln.startswith("jaxshade")]
    assert len(lines) == 1 and err.endswith("\n"), f"expected one error line, got {err!r}"
    assert "Traceback" not in err
    return lines[0]


def _assert_bad(capsys, argv, *fragments):
    rc, out, err = _run(capsys, *argv)
    assert rc == 2, (rc, err)
    assert out == ""
    line = _error_line(err)
    for f in fragments:
        assert str(f) in line, f"{f!r} not in {line!r}"
    return line


@pytest.fixture(scope="module")
def target_npy(tmp_path_factory):
    """A valid target (zeros) of the base scene's camera size."""
    p = tmp_path_factory.mktemp("t") / "target.npy"
    np.save(p, np.zeros((mk.HEIGHT, mk.WIDTH, 3)))
    return str(p)


def test_catalogue_files_exist_and_regenerate_identically(tmp_path, monkeypatch):
    assert len([k for k, v in CATALOGUE.items() if v["kind"] == "target"]) >= 20
    for name in CATALOGUE:
        assert (BAD / name).exists(), name
    for name, (make, _) in mk.TARGETS.items():  # deterministic builders
        assert make() == (BAD / name).read_bytes(), name


# ------------------------------------------------------------------------------ targets

TARGET_NAMES = sorted(k for k, v in CATALOGUE.items() if v["kind"] == "target")


@pytest.mark.parametrize("name", TARGET_NAMES)
def test_bad_target_fit_light(name, capsys):
    path = str(BAD / name)
    _assert_bad(capsys, ["fit-light", SCENE, path], path, CATALOGUE[name]["fragment"])


@pytest.mark.parametrize("name", TARGET_NAMES)
def test_bad_target_fit_bump_writes_nothing(name, capsys, tmp_path):
    path = str(BAD / name)
    fresh, old = tmp_path / "fresh.npy", tmp_path / "old.npy"
    old.write_bytes(b"previous table")
    for out in (fresh, old):
        _assert_bad(capsys, ["fit-bump", SCENE, path, "--material", "bumpy", "-o", out],
                    path, CATALOGUE[name]["fragment"])
    assert not fresh.exists() and old.read_bytes() == b"previous table"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["old.npy"]  # no temporary left


def test_second_of_several_targets_is_named(capsys, target_npy):
    bad = str(BAD / "targets" / "alpha8.png")
    _assert_bad(capsys, ["fit-bump", SCENE, target_npy, bad, "--material", "bumpy"], bad, "alpha")


# ------------------------------------------------------------------------------ bump images

BUMP_NAMES = sorted(k for k, v in CATALOGUE.items() if v["kind"] == "bump")


def _verbs(scene: str, tmp: Path, target: str):
    return [
        ["check", scene],
        ["areas", scene, "--json"],
        ["render", scene, "-o", tmp / "out.png", "--path", "reference"],
        ["shadows", scene, "-o", tmp / "out.json"],
        ["fit-light", scene, target],
        ["fit-bump", scene, target, "--material", "bumpy", "-o", tmp / "out.npy"],
    ]


@pytest.mark.parametrize("name", BUMP_NAMES)
def test_bad_bump_image_every_verb(name, capsys, tmp_path, target_npy):
    scene = str(BAD / name)
    for argv in _verbs(scene, tmp_path, target_npy):
        _assert_bad(capsys, argv, scene, CATALOGUE[name]["fragment"])
    assert list(tmp_path.iterdir()) == []


def test_bump_rgba16_is_refused_not_read_as_zeros(capsys):
    scene = str(BAD / "bump-rgba16.json")
    _assert_bad(capsys, ["check", scene], scene, "alpha")


def test_bump_png16_rgb_gray_reads_exact_values(tmp_path):
    from jaxshade.scene.document import read_table

    vals = np.arange(64, dtype=np.uint16).reshape(8, 8) * 1000 + 7
    rgb = np.repeat(vals[:, :, None], 3, axis=2).reshape(8, 24)
    raw = b"".join(b"\x00" + rgb[i].astype(">u2").tobytes() for i in range(8))
    import zlib

    (tmp_path / "t.png").write_bytes(mk.png_bytes(8, 8, 16, 2, zlib.compress(raw)))
    table = read_table("t.png", base_dir=str(tmp_path))
    np.testing.assert_array_equal(table, vals / 65535.0)


# ------------------------------------------------------------------------------ bad scenes


@pytest.mark.parametrize("name", sorted(BAD_SCENES))
def test_bad_scene_render_and_fit_light(name, capsys, tmp_path, target_npy):
    path = str(HERE / "bad_scenes" / name)
    frag = BAD_SCENES[name]
    _assert_bad(capsys, ["render", path, "-o", tmp_path / "o.png", "--path", "reference"],
                path, frag)
    _assert_bad(capsys, ["fit-light", path, target_npy], path, frag)
    assert list(tmp_path.iterdir()) == []


def test_vertex_cap_through_every_verb(capsys, tmp_path, target_npy, monkeypatch):
    """The 10^6-vertex cap, exercised cheaply by lowering it (the real size: slow test)."""
    import jaxshade.scene.validate.limits as limits

    monkeypatch.setattr(limits, "MAX_VERTICES", 1000)
    for split in (False, True):
        scene = tmp_path / f"big{int(split)}.json"
        scene.write_text(mk.big_vertex_scene(1001, split=split))
        for argv in _verbs(str(scene), tmp_path / "o", target_npy):
            _assert_bad(capsys, argv, scene, "too many vertices: more than 1000")


# ------------------------------------------------------------------------------ arguments

# (argv after the verb, with {scene} {target} {tmp}; fragment of the error line)
ARG_CASES = (
    (["render", "{scene}", "--light-position", "0=1,2"], "--light-position '1,2'"),
    (["render", "{scene}", "--light-position", "0=a,b,c"], "expected three numbers"),
    (["render", "{scene}", "--light-position", "0=1,nan,2"], "three finite numbers"),
    (["render", "{scene}", "--light-position", "0=1,inf,2"], "three finite numbers"),
    (["render", "{scene}", "--light-position", "5=1,2,3"], "light 5 does not exist"),
    (["render", "{scene}", "--light-position=-1=1,2,3"], "light -1 does not exist"),
    (["render", "{scene}", "--light-position", "1=1,2,3"], "not a point light"),
    (["render", "{scene}", "--light-position", "1,2,3"], "expected K=x,y,z"),
    (["render", "{scene}", "--light-position", "a=1,2,3"], "must be an integer"),
    (["render", "{scene}", "--coverage", "bogus", "-o", "{tmp}/o.png"], "--coverage"),
    (["render", "{scene}", "--coverage", "ss2", "--path", "reference"], "--coverage"),
    (["render", "{scene}", "--path", "gpu"], "--path"),
    (["render", "{tmp}/missing.json"], "missing.json"),
    (["fit-light", "{scene}", "{target}", "--light", "2"], "--light 2"),
    (["fit-light", "{scene}", "{target}", "--light", "-1"], "--light -1"),
    (["fit-light", "{scene}", "{target}", "--light", "x"], "invalid int value: 'x'"),
    (["fit-light", "{scene}", "{target}", "--init", "1,2"], "--init"),
    (["fit-light", "{scene}", "{target}", "--init", "1,2,3,4"], "--init"),
    (["fit-light", "{scene}", "{target}", "--init", "nan,0,0"], "--init"),
    (["fit-light", "{scene}", "{target}", "--init", "one,two,three"], "--init"),
    (["fit-light", "{scene}", "{target}", "--light", "1", "--init", "0,0,0"], "non-zero"),
    (["fit-light", "{scene}", "{target}", "--noise-sigma", "-1"], "--noise-sigma -1"),
    (["fit-light", "{scene}", "{target}", "--noise-sigma", "0"], "--noise-sigma 0"),
    (["fit-light", "{scene}", "{target}", "--noise-sigma", "nan"], "--noise-sigma nan"),
    (["fit-light", "{scene}", "{target}", "--noise-sigma", "abc"], "invalid float value"),
    (["fit-light", "{scene}", "{tmp}/missing.npy"], "missing.npy"),
    (["fit-light", "{scene}", "{tmp}"], "cannot read the target image"),
    (["fit-bump", "{scene}", "{target}", "--material", "floor"], "--material 'floor'"),
    (["fit-bump", "{scene}", "{target}", "--material", "nope"], "--material 'nope'"),
    (["fit-bump", "{scene}", "{target}"], "--material"),
    (["fit-bump", "{scene}", "{target}", "{target}", "{target}", "--material", "bumpy"],
     "3 targets given"),
    (["fit-bump", "{scene}", "{target}", "--material", "bumpy", "--smoothness", "-1"],
     "--smoothness -1"),
    (["fit-bump", "{scene}", "{target}", "--material", "bumpy", "--smoothness", "inf"],
     "--smoothness inf"),
    (["fit-bump", "{scene}", "{target}", "--material", "bumpy", "--max-steps", "0"],
     "--max-steps 0"),
    (["fit-bump", "{scene}", "{tmp}/missing.png", "--material", "bumpy"], "missing.png"),
    (["shadows", "{scene}", "-o", ""], "must be a file name"),
    (["shadows", "{scene}"], "-o"),
    (["shadows", "{scene}", "-o", "{tmp}/no-such-dir/s.json"], "no-such-dir"),
    (["shadows", "{scene}", "-o", "{tmp}/a-file/s.json"], "a-file"),
    (["shadows", "{scene}", "-o", "{tmp}/a-dir"], "a-dir"),
    (["render", "{scene}", "--path", "reference", "-o", "{tmp}/no-such-dir/o.png"],
     "no-such-dir"),
    (["render", "{scene}", "--path", "reference", "-o", "{tmp}/a-file/o.npy"], "a-file"),
    (["render", "{scene}", "--path", "reference", "-o", "{tmp}/a-dir"], "a-dir"),
    (["areas", "{tmp}/a-dir"], "a-dir"),
    (["check", "{scene}", "--bogus"], "--bogus"),
)


@pytest.mark.parametrize(("argv", "fragment"), ARG_CASES,
                         ids=[f"{a[0]}-{i}" for i, (a, _) in enumerate(ARG_CASES)])
def test_argument_errors(argv, fragment, capsys, tmp_path, target_npy):
    (tmp_path / "a-file").write_bytes(b"a file, not a folder")
    (tmp_path / "a-dir").mkdir()
    before = sorted(p.name for p in tmp_path.iterdir())
    argv = [a.format(scene=SCENE, target=target_npy, tmp=tmp_path) for a in argv]
    _assert_bad(capsys, argv, fragment)
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # nothing written
    assert list((tmp_path / "a-dir").iterdir()) == []  # no temporary left behind either


def test_unwritable_output_names_the_requested_path(capsys, tmp_path):
    out = tmp_path / "no-such-dir" / "o.png"
    _assert_bad(capsys, ["render", SCENE, "--path", "reference", "-o", out], str(out))


# ------------------------------------------------------------------------------ no half outputs


def test_failed_runs_leave_existing_outputs_byte_identical(capsys, tmp_path):
    bad_scene = str(HERE / "bad_scenes" / "nan-vertex.json")
    outs = {n: tmp_path / n for n in ("o.png", "o.npy", "o.svg", "s.json")}
    for p in outs.values():
        p.write_bytes(b"old " + p.name.encode())
    _assert_bad(capsys, ["render", bad_scene, "-o", outs["o.png"], "--svg", outs["o.svg"]],
                "nan")
    _assert_bad(capsys, ["render", bad_scene, "-o", outs["o.npy"], "--path", "reference"], "nan")
    _assert_bad(capsys, ["shadows", bad_scene, "-o", outs["s.json"]], "nan")
    _assert_bad(capsys, ["render", SCENE, "--path", "reference", "--light-position", "7=0,0,1",
                         "-o", outs["o.png"]], "light 7")
    for p in outs.values():
        assert p.read_bytes() == b"old " + p.name.encode()
    assert sorted(q.name for q in tmp_path.iterdir()) == sorted(outs)


def test_render_failing_svg_writes_no_image(capsys, tmp_path):
    out = tmp_path / "o.png"
    _assert_bad(capsys, ["render", SCENE, "--path", "reference", "-o", out,
                         "--svg", tmp_path / "no-such-dir" / "o.svg"], "no-such-dir")
    assert not out.exists()


# ------------------------------------------------------------------------------ subprocesses


def _console(argv, timeout=180):
    """Run ``.venv/bin/jaxshade`` under RLIMIT_AS = 4 GiB; (rc, stdout, stderr, max RSS MiB)."""
    script = Path(sys.executable).parent / "jaxshade"
    if not script.exists():
        pytest.skip("the jaxshade console script is not installed next to this python")

    def limit():
        resource.setrlimit(resource.RLIMIT_AS, (AS_LIMIT, AS_LIMIT))

    env = {k: v for k, v in os.environ.items() if k != "JAXSHADE_DEBUG"}
    # the timeout is a safety bound against a hang or a runaway decoder, not a timing test
    r = subprocess.run([str(script), *map(str, argv)], capture_output=True, text=True,
                       env=env, timeout=timeout, preexec_fn=limit)
    return r.returncode, r.stdout, r.stderr


def _assert_console_bad(argv, *fragments):
    rc, out, err = _console(argv)
    assert rc == 2 and out == "", (rc, err)
    line = _error_line(err)
    for f in fragments:
        assert str(f) in line, f"{f!r} not in {line!r}"


def test_console_huge_header_target_bounded():
    """A PNG header claiming 10^10 pixels as a target: exit 2 under 4 GiB."""
    png = BAD / "targets" / "huge-header.png"
    _assert_console_bad(["fit-light", SCENE, png], png)


def test_console_huge_header_bump_bounded(tmp_path):
    """A bump table whose PNG header claims 10^10 pixels: exit 2 under 4 GiB, no output."""
    scene = BAD / "bump-huge-header.json"
    _assert_console_bad(["render", scene, "-o", tmp_path / "o.png"], scene, "huge-header.png")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.long
def test_console_more_bounded_inputs(tmp_path):
    npy = BAD / "targets" / "npy-huge-header.npy"
    _assert_console_bad(["fit-bump", SCENE, npy, "--material", "bumpy"], npy)
    trunc = HERE / "bad_scenes" / "truncated.json"
    _assert_console_bad(["fit-light", trunc, BAD / "targets" / "alpha8.png"], trunc,
                        "invalid JSON")


def test_console_png_bomb_target_is_refused_from_its_header(tmp_path):
    bomb = tmp_path / "bomb.png"
    bomb.write_bytes(mk.bomb_png(300_000_000, 1))
    _assert_console_bad(["fit-light", SCENE, bomb], bomb, "300000000x1")


@pytest.mark.long
@pytest.mark.parametrize("split", [False, True])
def test_console_million_vertices(split, tmp_path):
    """10^6 + 1 vertices (one ring, or 250,001 quads): exit 2 with the cap named."""
    scene = tmp_path / "big.json"
    scene.write_text(mk.big_vertex_scene(1_000_001, split=split))
    for verb in (["check", scene], ["render", scene, "-o", tmp_path / "o.png"],
                 ["fit-light", scene, BAD / "targets" / "npy-nan.npy"]):
        _assert_console_bad(verb, scene, "too many vertices: more than 1000000")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["big.json"]
