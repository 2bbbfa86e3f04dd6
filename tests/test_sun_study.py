"""``jaxshade sun-study`` and the :mod:`jaxshade.sun` engine (issue 17).

Fractions are checked against ``jaxshade areas``'s logic under suns computed here from pvlib
(not through :mod:`jaxshade.sun`); Dask runs (a local cluster from ``--workers``, a shared
local cluster, a real ``dask scheduler`` with two ``dask worker`` processes) must give the
serial output byte for byte; a worker killed mid-study and a study interrupted and resumed
must too.
"""

from __future__ import annotations

import csv
import io
import json
import os
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from helpers import dask_processes

from jaxshade.cli import main
from jaxshade.errors import InputError
from jaxshade.scene.document import load_scene
from jaxshade.scene.model import DirectionalLight
from jaxshade.sun import DaskCluster, chunk_fractions, parse_time, plan_study, run_study, study_csv
from jaxshade.topology import compute_shadows
from jaxshade.topology.measure import areas_document

ROOT = Path(__file__).resolve().parent.parent
# a day's morning in Paris in June, hourly and with a step that is not a divisor of the hour
SITE = dict(lat=48.8566, lon=2.3522)
ARGS = ["--lat", "48.8566", "--lon", "2.3522", "--start", "2025-06-21T03:00",
        "--end", "2025-06-21T11:00", "--step", "90"]


def _cli(*argv: str) -> int:
    return main(["sun-study", *(str(a) for a in argv)])


def _plan(scene_file: str = "cube-on-floor.json", start="2025-06-21T03:00",
          end="2025-06-21T11:00", step=90.0, chunk_size=2):
    return plan_study(load_scene(ROOT / "data" / scene_file), start=parse_time(start, "s"),
                      end=parse_time(end, "e"), step_min=step, chunk_size=chunk_size, **SITE)


@pytest.fixture(scope="module")
def serial_csv(tmp_path_factory) -> bytes:
    out = tmp_path_factory.mktemp("serial") / "serial.csv"
    assert _cli(ROOT / "data" / "demo.json", *ARGS, "--workers", "0", "-o", out) == 0
    return out.read_bytes()


@pytest.fixture(scope="module")
def cluster():
    """One 2-worker local cluster (processes, loopback) shared by the Dask tests here."""
    from distributed import LocalCluster

    c = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                     dashboard_address=None)
    yield c
    c.close()


# -- the numbers --------------------------------------------------------------------------
@pytest.mark.parametrize("scene_file", ["demo.json", "holes.json", "cube-on-floor.json"])
def test_fractions_are_lit_over_area_under_pvlibs_sun(scene_file):
    import pvlib

    scene = load_scene(ROOT / "data" / scene_file)
    plan = _plan(scene_file)
    study = run_study(plan)
    times = pd.date_range("2025-06-21T03:00Z", "2025-06-21T11:00Z", freq="90min",
                          inclusive="left")
    pos = pvlib.solarposition.get_solarposition(times, SITE["lat"], SITE["lon"])
    up = pos["apparent_zenith"] < 90
    assert list(study.times) == list(times[up.to_numpy()])
    assert 0 < up.sum() < len(times)  # the window holds a sunrise
    for t, row in zip(times[up.to_numpy()], study.fractions, strict=True):
        zen, az = np.radians(pos.loc[t, "apparent_zenith"]), np.radians(pos.loc[t, "azimuth"])
        toward_sun = [np.sin(zen) * np.sin(az), np.sin(zen) * np.cos(az), np.cos(zen)]
        lit = replace(scene, lights=(DirectionalLight(-np.asarray(toward_sun), 1.0),))
        doc = areas_document(lit, compute_shadows(lit))["polygons"]
        want = np.array([p["lit"][0] / p["area"] for p in doc])
        assert np.max(np.abs(row - want)) <= 1e-9
    assert study.names == tuple(f"{p['object']}:{p['index']}" for p in doc)


def test_output_does_not_depend_on_chunk_size():
    a, b = run_study(_plan(chunk_size=1)), run_study(_plan(chunk_size=5))
    assert study_csv(a) == study_csv(b)


def test_receiver_tiles_give_the_whole_scenes_fractions(tmp_path):
    from jaxshade.sun import receiver_tiles

    scene = load_scene(ROOT / "data" / "demo.json")
    tiles = receiver_tiles(scene, 5)
    assert len(tiles) == 4 and sorted(np.concatenate(tiles).tolist()) == list(range(19))
    whole = run_study(_plan("demo.json"))
    plan = plan_study(scene, start=parse_time("2025-06-21T03:00", "s"),
                      end=parse_time("2025-06-21T11:00", "e"), step_min=90.0, chunk_size=2,
                      max_per_tile=5, **SITE)
    tiled = run_study(plan, resume=tmp_path / "r")
    assert np.max(np.abs(tiled.fractions - whole.fractions)) <= 1e-12
    assert len(list((tmp_path / "r").glob("chunk-*-tile-*.npy"))) == 4 * len(plan.chunks)


def test_csv_layout(serial_csv):
    rows = list(csv.reader(io.StringIO(serial_csv.decode())))
    scene = load_scene(ROOT / "data" / "demo.json")
    names = [f"{scene.objects[oi].name}:{pi}" for oi, pi, _, _ in scene.flat_polygons()]
    assert rows[0] == ["time", *names]
    assert rows[1][0] == "2025-06-21T04:30:00+00:00"  # 03:00 UTC is before sunrise in Paris
    assert all(len(r) == len(names) + 1 for r in rows)
    v = np.array([[float(x) for x in r[1:]] for r in rows[1:]])
    assert np.all((v >= 0) & (v <= 1)) and np.any((v > 0) & (v < 1))


def test_times_keep_their_offset(tmp_path):
    out = tmp_path / "o.csv"
    assert _cli(ROOT / "data" / "cube-on-floor.json", "--lat", "48.8566", "--lon", "2.3522",
                "--start", "2025-06-21T08:00+02:00", "--end", "2025-06-21T10:00+02:00",
                "--step", "60", "--workers", "0", "-o", out) == 0
    rows = out.read_text().splitlines()
    assert [r.split(",")[0] for r in rows[1:]] == ["2025-06-21T08:00:00+02:00",
                                                    "2025-06-21T09:00:00+02:00"]


# -- Dask: the same bytes wherever it runs --------------------------------------------------
def test_local_cluster_from_workers_matches_serial_on_loopback(serial_csv, tmp_path,
                                                              monkeypatch):
    import distributed

    made = []

    class Recording(distributed.LocalCluster):
        def __init__(self, *a, **k):
            super().__init__(*a, **k)
            made.append((self.scheduler_address,
                         [w.address for w in self.workers.values()], k))

    monkeypatch.setattr(distributed, "LocalCluster", Recording)
    out = tmp_path / "dask.csv"
    assert _cli(ROOT / "data" / "demo.json", *ARGS, "--workers", "2", "-o", out) == 0
    assert out.read_bytes() == serial_csv
    [(sched, workers, kw)] = made
    assert sched.startswith("tcp://127.0.0.1:") and kw["processes"] is True
    assert len(workers) == 2 and all(w.startswith("tcp://127.0.0.1:") for w in workers)


class DieOnce:
    """A chunk function whose first call anywhere kills its worker process (``os._exit``);
    the marker file says it happened."""

    def __init__(self, marker: Path) -> None:
        self.marker = str(marker)

    def __call__(self, payload, directions, tile):
        try:
            fd = os.open(self.marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        except FileExistsError:
            return chunk_fractions(payload, directions, tile)
        os.close(fd)
        os._exit(1)


def test_a_worker_that_dies_mid_study_loses_nothing(cluster, tmp_path):
    import cloudpickle

    cloudpickle.register_pickle_by_value(sys.modules[__name__])
    plan = _plan("demo.json")
    want = study_csv(run_study(plan))
    marker = tmp_path / "died"
    got = run_study(plan, engine=DaskCluster(address=cluster.scheduler_address),
                    chunk_fn=DieOnce(marker))
    assert marker.exists()
    assert study_csv(got) == want


def test_the_scene_survives_the_death_of_the_only_worker_holding_it(tmp_path):
    """One worker: when it dies, no other holds the scene. Scattered data would be lost for
    good and every chunk cancelled (the flaky failure this replaced: a broadcast that reached
    one worker, then that worker died); as a task, the scene is computed again on the
    worker the nanny starts in its place."""
    import cloudpickle
    from distributed import LocalCluster

    cloudpickle.register_pickle_by_value(sys.modules[__name__])
    plan = _plan("demo.json")
    want = study_csv(run_study(plan))
    marker = tmp_path / "died"
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None) as one:
        got = run_study(plan, engine=DaskCluster(address=one.scheduler_address),
                        chunk_fn=DieOnce(marker))
    assert marker.exists()
    assert study_csv(got) == want


class StopAfter:
    """Computes ``n`` chunks, then raises as a killed study would stop."""

    def __init__(self, n: int) -> None:
        self.n, self.calls = n, 0

    def __call__(self, payload, directions, tile):
        if self.calls >= self.n:
            raise KeyboardInterrupt
        self.calls += 1
        return chunk_fractions(payload, directions, tile)


def test_resume_continues_where_it_stopped(tmp_path, cluster):
    plan = _plan("demo.json", chunk_size=1)
    want = study_csv(run_study(plan))
    n = len(plan.chunks)
    assert n >= 4
    with pytest.raises(KeyboardInterrupt):
        run_study(plan, resume=tmp_path / "r", chunk_fn=StopAfter(2))
    assert len(list((tmp_path / "r").glob("chunk-*.npy"))) == 2
    rest = StopAfter(n)
    got = run_study(plan, resume=tmp_path / "r", chunk_fn=rest)
    assert rest.calls == n - 2 and study_csv(got) == want
    # all stored: nothing is computed again, on any engine
    again = run_study(plan, resume=tmp_path / "r", chunk_fn=StopAfter(0),
                      engine=DaskCluster(address=cluster.scheduler_address))
    assert study_csv(again) == want


def test_resume_refuses_another_study(tmp_path):
    run_study(_plan(), resume=tmp_path / "r")
    with pytest.raises(InputError, match="different study"):
        run_study(_plan(step=60.0), resume=tmp_path / "r")


def test_a_bad_result_is_never_written(tmp_path):
    plan = _plan(chunk_size=1)

    def bad(payload, d, tile):
        f = chunk_fractions(payload, d, tile)
        f[0, 0] = np.nan
        return f

    with pytest.raises(RuntimeError, match="non-finite"):
        run_study(plan, resume=tmp_path / "r", chunk_fn=bad)
    assert list((tmp_path / "r").glob("chunk-*.npy")) == []
    with pytest.raises(RuntimeError, match="outside"):
        run_study(plan, chunk_fn=lambda p, d, t: chunk_fractions(p, d, t) + 0.5)
    with pytest.raises(RuntimeError, match="expected"):
        run_study(plan, chunk_fn=lambda p, d, t: chunk_fractions(p, d, t)[:-1])


@pytest.mark.long  # 116 s under load 22 on 2 cores (process start-ups); ~10 s quiet
def test_real_scheduler_and_two_workers_match_serial(serial_csv, tmp_path):
    with dask_processes(tmp_path, 2) as address:
        out = tmp_path / "remote.csv"
        assert _cli(ROOT / "data" / "demo.json", *ARGS, "--scheduler", address, "-o", out) == 0
        assert out.read_bytes() == serial_csv


# -- EnergyPlus ---------------------------------------------------------------------------
def test_energyplus_file_layout(tmp_path):
    # a sub-hourly study at EnergyPlus's shading instants, the ends of its timesteps
    out, ref = tmp_path / "eplus.csv", tmp_path / "study.csv"
    common = [ROOT / "data" / "cube-on-floor.json", "--lat", "48.8566", "--lon", "2.3522",
              "--start", "2025-06-21T00:30+01:00", "--end", "2025-06-22T00:30+01:00",
              "--step", "30", "--workers", "0"]
    assert _cli(*common, "-o", ref) == 0
    assert _cli(*common, "--format", "energyplus", "-o", out) == 0
    study = list(csv.reader(io.StringIO(ref.read_text())))
    lines = out.read_text().splitlines()
    rows = [ln.split(",") for ln in lines]
    # the floor is its object's only polygon: named as the object, like an EnergyPlus surface
    assert rows[0] == ["Surface Name", "floor", *study[0][2:]]
    assert len(rows) == 1 + 365 * 24 * 2  # 2025: not a leap year; 2 timesteps per hour
    assert [r[0] for r in rows[1:4]] == ["01/01 00:30", "01/01 01:00", "01/01 01:30"]
    assert rows[48][0] == "01/01 24:00" and rows[49][0] == "01/02 00:30"
    assert rows[-1][0] == "12/31 24:00"
    assert all(len(r) == len(rows[0]) for r in rows)
    # June 21 (day 172) at +01:00: a study step at t fills the timestep ending at t
    day = {r[0]: r[1:] for r in rows[1 + 171 * 48: 1 + 172 * 48]}
    assert len(day) == 48 and "06/21 24:00" in day and "06/21 00:30" in day
    for t, *vals in study[1:]:
        ts = pd.Timestamp(t)
        label = f"06/21 {ts.hour:02d}:{ts.minute:02d}" if ts.day == 21 else "06/21 24:00"
        assert day.pop(label) == vals
    assert all(set(v) == {"0.0"} for v in day.values())  # the night: sun down, no light
    assert set(rows[1][1:]) == {"1.0"}  # outside [start, end): EnergyPlus's "no shading"
    idf = out.with_suffix(".idf").read_text()  # the hand-over beside it
    assert "Scheduled," in idf and idf.count("Schedule:File,") == 7


def test_energyplus_rows_are_its_shading_instants(tmp_path):
    """Hourly: EnergyPlus shades each hour at its middle, so the step at hh:30 fills the row
    labelled (hh+1):00; sub-hourly it shades at the timestep's end, and a step at Jan 1 00:00
    belongs to the year before: refused, naming the step."""
    out = tmp_path / "h.csv"
    argv = [ROOT / "data" / "cube-on-floor.json", "--lat", "48.8566", "--lon", "2.3522",
            "--workers", "0", "--format", "energyplus", "-o", out]
    assert _cli(*argv, "--start", "2025-06-21T11:30+01:00", "--end",
                "2025-06-21T12:30+01:00", "--step", "60") == 0
    rows = {ln.split(",")[0]: ln.split(",")[1:] for ln in out.read_text().splitlines()}
    assert set(rows["06/21 12:00"]) != {"1.0"} and set(rows["06/21 13:00"]) == {"1.0"}
    assert set(rows["06/21 11:00"]) == {"1.0"}
    assert _cli(*argv, "--start", "2025-01-01T00:00+01:00", "--end",
                "2025-01-01T01:00+01:00", "--step", "10") == 2
    assert _cli(*argv, "--start", "2025-12-31T23:50+01:00", "--end",
                "2026-01-01T00:10+01:00", "--step", "10") == 0  # 00:00 is 12/31 24:00


@pytest.mark.parametrize("argv, says", [
    (["--lat", "95"], "--lat"),
    (["--lon", "-181"], "--lon"),
    (["--end", "2025-06-21T02:00"], "not after"),
    (["--step", "0"], "--step"),
    (["--step", "-15"], "--step"),
    (["--start", "21/06/2025 3am"], "ISO 8601"),
    (["--format", "energyplus", "--step", "7"], "timestep"),
    (["--workers", "-1"], "--workers"),
])
def test_bad_arguments_exit_2_with_one_line(argv, says, capsys):
    base = dict(zip(ARGS[::2], ARGS[1::2], strict=True)) | {"--workers": "0"}
    for k, v in zip(argv[::2], argv[1::2], strict=True):
        base[k] = v
    flat = [x for kv in base.items() for x in kv]
    rc = _cli(ROOT / "data" / "cube-on-floor.json", *flat)
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and says in err[0], err


def test_a_scene_without_receivers_exits_2(tmp_path, capsys):
    d = json.loads((ROOT / "data" / "cube-on-floor.json").read_text())
    d["objects"] = []
    p = tmp_path / "empty.json"
    p.write_text(json.dumps(d))
    rc = _cli(p, *ARGS, "--workers", "0")
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "empty.json" in err[0], err



def test_the_sun_study_code_imports_no_jax():
    """The verb stays JAX-free: no module of jaxshade.sun nor the command imports jax,
    equinox, optimistix or lineax, nor a jaxshade module that does (the renderer, fits)."""
    import ast

    heavy = {"jax", "jaxlib", "equinox", "optimistix", "lineax"}
    jaxy = {"rendering", "fitting", "compilation"}
    files = [*(ROOT / "jaxshade" / "sun").glob("*.py"),
             ROOT / "jaxshade" / "cli" / "sun_study.py"]
    assert len(files) >= 8
    for f in files:
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                names = [(node.module or "")] + [a.name for a in node.names]
            else:
                continue
            for n in names:
                parts = set(n.split("."))
                assert not parts & heavy and not parts & jaxy, f"{f.name} imports {n}"
