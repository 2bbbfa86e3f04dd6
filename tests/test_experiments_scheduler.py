"""``--scheduler ADDRESS`` of the research scripts (issue 17, deliverable 3).

``experiments/global_search.py`` (its starts), ``experiments/recover_light.py`` (its basin
starts) and ``experiments/fuzz_campaign.py`` (its chunks of cases) run their independent
units on a running ``dask.distributed`` scheduler with ``--scheduler`` (the engine of
``sun-study``, :class:`jaxshade.sun.DaskCluster`) and in this process without. The output
must be the same either way: each unit's inputs (seeds included) do not depend on where or
after what it runs, and results are put in unit order.

Default suite: an in-process Dask cluster (``processes=False``: no worker processes) and
units that compile nothing (fuzz cases without the JAX stage; the start draws; the
scripts' plumbing with a stand-in unit). ``long``: the real units (light fits) on that
cluster, and a real ``dask scheduler`` with a ``dask worker`` process started separately.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from helpers import dask_processes

ROOT = Path(__file__).resolve().parent.parent
TIME_KEYS = ("seconds", "cpu_seconds", "seconds_per_case")


@pytest.fixture(scope="module")
def address():
    """The address of an in-process Dask cluster (one worker thread, no processes)."""
    from distributed import LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                      dashboard_address=None) as c:
        yield c.scheduler_address


def _campaign(tmp_path, name, *extra):
    import fuzz_campaign  # experiments/ is on pytest's pythonpath (pyproject.toml)

    out = tmp_path / f"{name}.json"
    rc = fuzz_campaign.main(["--cases", "8", "--chunk", "3", "--jax-buckets", "0",
                             "--oracle-every", "4", "--out", str(out), *extra])
    doc = json.loads(out.read_text())
    return rc, {k: v for k, v in doc.items() if k not in TIME_KEYS}


def test_fuzz_campaign_on_a_scheduler_gives_the_in_process_table(tmp_path, address):
    rc_here, here = _campaign(tmp_path, "here")
    rc_dask, there = _campaign(tmp_path, "dask", "--scheduler", address)
    assert rc_here == rc_dask == 0
    assert here == there
    assert here["cases_run"] == 8 and here["failures_total"] == 0
    assert here["valid_ok"] + here["scene_errors"] == 8 and here["oracle_cases"] > 0


def test_fuzz_chunks_are_cut_at_multiples_of_the_chunk_and_checked():
    import fuzz_campaign

    assert fuzz_campaign.chunks_of(5, 14, 4) == [(5, 8), (8, 12), (12, 14)]
    assert fuzz_campaign.chunks_of(3, 3, 4) == []
    good = {"first": 0, "stop": 2, "records": [{"case": 0, "outcome": "ok"},
                                                {"case": 1, "failure": "x"}]}
    assert fuzz_campaign.check_chunk(good, 0, 2) is good
    for bad in ({**good, "stop": 3}, {**good, "records": good["records"][:1]},
                {**good, "records": [{"case": 0}, {"case": 1, "failure": "x"}]}, None):
        with pytest.raises(ValueError, match="malformed"):
            fuzz_campaign.check_chunk(bad, 0, 2)


def test_global_search_starts_depend_only_on_their_seed(address):
    import global_search
    from distributed import Client

    study = global_search.Study(size=16, modes=("local",), global_starts=8, seed=3)
    a = [global_search.start_of("fence", study, i) for i in (0, 1, 2)]
    b = [global_search.start_of("fence", study, i) for i in (2, 1, 0)][::-1]
    with Client(address) as c:
        d = c.gather([c.submit(global_search.start_of, "fence", study, i, pure=False)
                      for i in (0, 1, 2)])
    for x, y, z in zip(a, b, d, strict=True):
        np.testing.assert_array_equal(x, y)
        np.testing.assert_array_equal(x, z)
    assert not np.array_equal(a[0], a[1])
    other = global_search.start_of("fence", global_search.Study(16, ("local",), 8, 4), 0)
    assert not np.array_equal(a[0], other)


def _fake_rows(study, name, i):
    """A stand-in unit: well-formed rows from the start's own draw (no fit)."""
    import global_search

    s = global_search.start_of(name, study, i)
    return [dict({k: 0.0 for k in global_search.FIELDS}, case=name, mode=m, start=i,
                 error=float(s[0]), success=False, verdict="local_minimum")
            for m in study.modes]


def test_global_search_study_on_a_scheduler_matches_in_process(monkeypatch, address):
    import global_search

    monkeypatch.setattr(global_search, "run_start", _fake_rows)
    study = global_search.Study(size=16, modes=("local", "global"), global_starts=8, seed=0)
    here = global_search.run_study(study, ["pergola", "fence"], 3, first=2)
    there = global_search.run_study(study, ["pergola", "fence"], 3, first=2,
                                    scheduler=address)
    assert here == there
    assert [(r["case"], r["start"], r["mode"]) for r in here[:4]] == [
        ("pergola", 2, "local"), ("pergola", 2, "global"), ("pergola", 3, "local"),
        ("pergola", 3, "global")]
    assert len(here) == 12


def test_global_search_refuses_a_malformed_unit_result():
    import global_search

    study = global_search.Study(size=16, modes=("local",), global_starts=8, seed=0)
    rows = _fake_rows(study, "louvres", 0)
    assert global_search.check_rows(rows, "louvres", 0, ("local",)) is rows
    for bad in ([], [dict(rows[0], mode="auto")], [dict(rows[0], error=float("nan"))],
                [{k: v for k, v in rows[0].items() if k != "verdict"}]):
        with pytest.raises(ValueError, match="malformed"):
            global_search.check_rows(bad, "louvres", 0, ("local",))


def test_recover_light_basin_on_a_scheduler_matches_in_process(monkeypatch, address):
    import recover_light

    def fake(case, n, s):
        return {"scene": case.name, "light": case.k, "start": n, "success": True,
                "final_error": float(np.linalg.norm(np.asarray(s) - case.truth))}

    monkeypatch.setattr(recover_light, "basin_fit", fake)
    rng = np.random.default_rng(0)
    truth = np.array([1.0, 2.0, 3.0])
    starts = [recover_light.basin_start_value(truth, False, 5.0, np.zeros(3), rng)
              for _ in range(5)]
    case = recover_light.BasinCase("demo", 0, 16, truth, np.zeros((2, 2, 3)))
    here = recover_light.run_basin(case, starts, basin_seconds=1e9)
    there = recover_light.run_basin(case, starts, basin_seconds=1e9, scheduler=address)
    assert here == there and [e["start"] for e in here] == list(range(5))


# -- long: the real units ---------------------------------------------------------------------

def _without_times(rows, keys):
    return [{k: v for k, v in r.items() if k not in keys} for r in rows]


@pytest.mark.long
def test_global_search_real_starts_on_a_scheduler_match_in_process(address):
    import global_search

    study = global_search.Study(size=16, modes=("local",), global_starts=8, seed=0, probes=4)
    here = global_search.run_study(study, ["fence"], 2)
    there = global_search.run_study(study, ["fence"], 2, scheduler=address)
    keys = global_search.TIME_FIELDS
    assert _without_times(here, keys) == _without_times(there, keys)
    assert all(r["verdict"] in ("converged", "local_minimum", "not_converged") for r in here)
    assert all(r["success"] == (r["error"] <= 1e-6) for r in here)


@pytest.mark.long
def test_recover_light_real_basin_on_a_scheduler_matches_in_process(address):
    import jax.numpy as jnp
    import recover_light

    from jaxshade import Renderer
    from jaxshade.scene.document import load_scene

    scene = load_scene(ROOT / "data" / "cube-on-floor.json").with_size(16)
    truth = np.asarray(scene.lights[0].position) + [0.3, -0.2, 0.1]
    rt = Renderer(scene.with_light(0, position=truth), dtype=jnp.float64)
    case = recover_light.BasinCase("cube-on-floor", 0, 16, truth, np.asarray(rt(rt.params0)))
    rng = np.random.default_rng(1)
    starts = [recover_light.basin_start_value(truth, False, scene.diagonal,
                                              scene.bounding_box()[1], rng) for _ in range(2)]
    here = recover_light.run_basin(case, starts, basin_seconds=1e9)
    there = recover_light.run_basin(case, starts, basin_seconds=1e9, scheduler=address)
    keys = ("seconds", "compile_seconds")
    assert _without_times(here, keys) == _without_times(there, keys)
    assert all("final_error" in e for e in here)


@pytest.mark.long
def test_fuzz_campaign_on_a_real_scheduler_and_worker(tmp_path):
    env = {**os.environ, "PYTHONPATH": f"{ROOT}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
    with dask_processes(tmp_path, 1) as address:
        script = str(ROOT / "experiments" / "fuzz_campaign.py")
        args = ["--cases", "20", "--chunk", "5", "--jax-every", "7", "--jax-buckets", "2"]
        docs = []
        for name, extra in (("here", []), ("there", ["--scheduler", address])):
            out = tmp_path / f"{name}.json"
            r = subprocess.run([sys.executable, script, *args, "--out", str(out), *extra],
                               env=env, capture_output=True, text=True, timeout=900)
            assert r.returncode == 0, r.stderr
            docs.append({k: v for k, v in json.loads(out.read_text()).items()
                         if k not in TIME_KEYS})
        assert docs[0] == docs[1] and docs[0]["jax_ok"] > 0
