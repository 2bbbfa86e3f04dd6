"""How often does a light fit find the true light on periodic occluders, local vs auto vs global?

Question: on scenes whose shadows repeat (a pergola of slats under a sun, a picket fence under
a point light, louvres in front of a wall under a sun; ``jaxshade.scene.periodic``), from
random starts over the feasible set (directions: the hemisphere that lights the receivers;
positions: the scene box grown by its diagonal), what fraction of fits recover the light to
≤ 1e-6 rad (directions) or ≤ 1e-6 × the scene diagonal (positions), with

* ``local``: :func:`jaxshade.fit` from the start (``LocalSearch``);
* ``auto``: local, then the global search when the verdict is not ``converged``;
* ``global``: the global search alone (it ignores the start; each run gets its own Sobol
  seed, so the rate is over seeds);

and how long does a fit take (wall time, compile time separately)? Also: how often does a
wrong answer say ``converged`` (it must never)?

Command::

    .venv/bin/python experiments/global_search.py                  # 3 cases, 100 starts, 32²
    .venv/bin/python experiments/global_search.py --starts 20 --size 24 --cases pergola
    .venv/bin/python experiments/global_search.py --quick          # smoke test: tiny
    .venv/bin/python experiments/global_search.py --scheduler tcp://host:8786   # on Dask
    .venv/bin/python experiments/global_search.py --summarise out/global_search_*.csv

Units: one start of one case, fitted in every mode (``run_start``). Start ``i`` of a case is
drawn from its own seed ``[seed, case id, 1, i]`` and its global search gets the Sobol seed
``seed + i``, so a unit's result does not depend on where or after what it runs: in this
process one after another (default), or, with ``--scheduler ADDRESS``, as tasks on a running
``dask.distributed`` scheduler (``jaxshade.sun.DaskCluster``, the engine of ``sun-study``);
each unit's rows are checked (``check_rows``) before they are written, and the CSV is
rewritten in (case, start, mode) order at the end: the same file either way, but for the
time columns. ``auto`` reuses the unit's ``local`` fit as its local stage (see
``run_start``). Compiles: every renderer of a case gets the same padded sizes
(``prepare_case``: the largest over the truth and 32 probe starts), so its solver step, the
screening program and the refinement compile once per process (a start that outgrows them
compiles once more); ``compile_seconds`` counts the fits' solver compiles, and the first
screening in a process includes the screening program's compile (``screen_seconds``).

Writes ``experiments/out/<stem>.csv`` (one row per case, mode and start; default stem
``global_search``) and ``<stem>.png`` (success rate and median seconds per fit).

Last result: see ``experiments/README.md`` ("Global light search") — the numbers there are
the ones this script printed, with the command and the machine's load.
"""

from __future__ import annotations

import argparse
import csv
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from jaxshade import Renderer, enable_compilation_cache  # noqa: E402
from jaxshade.fitting.feasible import default_bounds, receiver_normal  # noqa: E402
from jaxshade.fitting.parameterisations import default_parameterisation  # noqa: E402
from jaxshade.fitting.search import GlobalSearch, LocalSearch, Problem  # noqa: E402
from jaxshade.fitting.search_stages import _sizes  # noqa: E402
from jaxshade.fitting.select_joint import select_lights  # noqa: E402
from jaxshade.scene.model import DirectionalLight  # noqa: E402
from jaxshade.scene.periodic import louvre_scene, pergola_scene, picket_fence_scene  # noqa: E402
from jaxshade.sun import DaskCluster, InProcess  # noqa: E402

OUT = Path(__file__).resolve().parent / "out"
CASES = {"pergola": pergola_scene, "fence": picket_fence_scene, "louvres": louvre_scene}
CASE_IDS = {name: k for k, name in enumerate(CASES)}  # part of every start's seed
MODES = ("local", "auto", "global")
TOL = 1e-6
TIME_FIELDS = ("seconds", "compile_seconds", "screen_seconds", "refine_seconds")


def random_start(scene, rng) -> np.ndarray:
    """A start drawn from the feasible set, as the global search draws its candidates."""
    if isinstance(scene.lights[0], DirectionalLight):
        axis = -receiver_normal(scene)
        while True:
            d = rng.normal(size=3)
            d /= np.linalg.norm(d)
            if d @ axis > np.cos(np.radians(88.0)):
                return d
    lo, hi = default_bounds(scene)
    return lo + rng.random(3) * (hi - lo)


def error(scene, value, truth) -> float:
    """Radians for a direction, scene diagonals for a position."""
    v, t = np.asarray(value, dtype=np.float64), np.asarray(truth, dtype=np.float64)
    if isinstance(scene.lights[0], DirectionalLight):
        return float(np.arccos(np.clip(v @ t / np.linalg.norm(v) / np.linalg.norm(t), -1, 1)))
    return float(np.linalg.norm(v - t) / scene.diagonal)


FIELDS = ("case", "mode", "start", "error", "success", "verdict", "residual_rms", "seconds",
          "compile_seconds", "screen_seconds", "refine_seconds", "starts", "start_error",
          "iterations")


@dataclass(frozen=True)
class Study:
    """What every unit of the study needs (sent once to every worker): image ``size`` (width
    = height, pixels), the ``modes``, the global search's ``global_starts``, the ``seed`` and
    the number of clipper ``probes`` that fix each case's padded sizes."""

    size: int
    modes: tuple[str, ...]
    global_starts: int
    seed: int
    probes: int = 32


@dataclass(frozen=True)
class Case:
    """One case, prepared once per process: the true scene, its target image, the selection
    (light 0's position or direction), the true value and the padded sizes every renderer
    of the case uses (``min_sizes``: one size bucket, so one compiled solver step)."""

    truth: Any
    target: np.ndarray
    select: Any
    true_value: np.ndarray
    key: str
    min_sizes: dict


_PREPARED: dict = {}  # per process: (case, study) -> Case


def _sizes_max(a: dict, b: dict) -> dict:
    return {k: max(a[k], b[k]) for k in a}


def prepare_case(name: str, study: Study) -> Case:
    """The case ``name`` at ``study``'s size (cached per process). ``min_sizes``: the largest
    padded sizes over the truth and ``study.probes`` feasible starts drawn from their own
    seed, ``[seed, case id, 0]`` (so a worker anywhere finds the same ones): nearly every
    start, and the fits' refreshes, then share one size bucket and one compilation."""
    k = (name, study)
    if k not in _PREPARED:
        truth = CASES[name](width=study.size)
        rt = Renderer(truth, dtype=jnp.float64)
        target = np.asarray(rt(rt.params0))
        sel = select_lights(truth, 0, ("geometry",))
        key = "direction" if isinstance(truth.lights[0], DirectionalLight) else "position"
        sizes = _sizes(rt)
        rng = np.random.default_rng([study.seed, CASE_IDS[name], 0])
        for _ in range(study.probes):
            probe = truth.with_light(0, **{key: random_start(truth, rng)})
            sizes = _sizes_max(sizes, _sizes(Renderer(probe, dtype=jnp.float64)))
        _PREPARED[k] = Case(truth, target, sel, np.asarray(sel(rt.params0)), key, sizes)
    return _PREPARED[k]


def start_of(name: str, study: Study, i: int) -> np.ndarray:
    """Start ``i`` of case ``name``: from its own seed ``[seed, case id, 1, i]``, so it does
    not depend on which process runs it or in what order."""
    truth = CASES[name](width=study.size)
    return random_start(truth, np.random.default_rng([study.seed, CASE_IDS[name], 1, i]))


def _row(case: Case, name: str, mode: str, i: int, start_error: float, out, seconds: float,
         compile_s: float) -> dict:
    """The CSV row of one search result ``out`` (a ``SearchResult``)."""
    err = error(case.truth, out.best.value, case.true_value)
    return dict(case=name, mode=mode, start=i, start_error=start_error, error=err,
                success=err <= TOL, verdict=out.verdict.verdict,
                residual_rms=float(out.verdict.residual_rms), seconds=seconds,
                compile_seconds=compile_s, screen_seconds=out.screen_seconds,
                refine_seconds=out.refine_seconds, starts=out.starts,
                iterations=int(out.best.iterations))


def _compiles(out) -> float:
    return sum(m.fit.compile_seconds for m in out.minima if m.fit is not None)


def _crash_row(name: str, mode: str, i: int, start_error: float, e: Exception, t0: float):
    # a crash is a result here: it is counted, not hidden
    return dict(case=name, mode=mode, start=i, start_error=start_error, error=float("nan"),
                success=False, verdict=f"error: {type(e).__name__}", residual_rms=float("nan"),
                seconds=time.perf_counter() - t0, compile_seconds=float("nan"),
                screen_seconds=float("nan"), refine_seconds=float("nan"), starts=0,
                iterations=0)


def run_start(study: Study, name: str, i: int) -> list[dict]:
    """The unit of the study: start ``i`` of case ``name`` fitted in every mode of ``study``;
    one row per mode. Deterministic given its arguments (only the time columns depend on
    where it runs), so it can run in this process or on any Dask worker.

    ``auto`` is :class:`AutoSearch` taken apart so that its local stage is the ``local``
    row's fit, not a second identical one: its row is that fit when it says ``converged``,
    else the global stage from the local minima (``GlobalSearch(problem, local.minima)``, as
    ``AutoSearch`` does); its seconds and compiles are the local fit's plus its global
    stage's — what ``--search auto`` costs."""
    jax.config.update("jax_enable_x64", True)  # a fresh worker process has not set it
    enable_compilation_cache()  # a worker's first unit: programs on disk (no-op afterwards)
    case = prepare_case(name, study)
    start = start_of(name, study, i)
    start_error = error(case.truth, start, case.true_value)
    r = Renderer(case.truth.with_light(0, **{case.key: start}), dtype=jnp.float64,
                 min_sizes=case.min_sizes)
    problem = Problem(r, r.params0, case.target, case.select,
                      default_parameterisation(case.select), None, {})
    g = GlobalSearch(starts=study.global_starts, seed=study.seed + i)
    rows, local = {}, None
    if "local" in study.modes or "auto" in study.modes:
        t0 = time.perf_counter()
        try:
            local = LocalSearch()(problem)
            rows["local"] = _row(case, name, "local", i, start_error, local, local.seconds,
                                 _compiles(local))
        except Exception as e:  # noqa: BLE001
            rows["local"] = rows["auto"] = _crash_row(name, "local", i, start_error, e, t0)
            rows["auto"] = dict(rows["auto"], mode="auto")
    if "auto" in study.modes and local is not None:
        if local.verdict.verdict == "converged":
            rows["auto"] = dict(rows["local"], mode="auto")
        else:
            t0 = time.perf_counter()
            try:
                out = g(problem, local.minima)
                fresh = [m for m in out.minima if m.fit is not None
                         and all(m.fit is not k.fit for k in local.minima)]
                rows["auto"] = _row(case, name, "auto", i, start_error, out,
                                    local.seconds + out.seconds, _compiles(local)
                                    + sum(m.fit.compile_seconds for m in fresh))
            except Exception as e:  # noqa: BLE001
                rows["auto"] = _crash_row(name, "auto", i, start_error, e, t0)
    if "global" in study.modes:
        t0 = time.perf_counter()
        try:
            out = g(problem)
            rows["global"] = _row(case, name, "global", i, start_error, out, out.seconds,
                                  _compiles(out))
        except Exception as e:  # noqa: BLE001
            rows["global"] = _crash_row(name, "global", i, start_error, e, t0)
    return [rows[m] for m in study.modes]


def check_rows(rows, name: str, i: int, modes) -> list[dict]:
    """A unit's result as it must be before it is written: one complete row per mode, for
    this case and start, with a finite error unless the fit raised. ``ValueError`` if not."""
    ok = (isinstance(rows, list) and len(rows) == len(modes)
          and all(isinstance(r, dict) and set(r) == set(FIELDS) for r in rows))
    ok = ok and all(r["case"] == name and r["start"] == i and r["mode"] == m
                    and (np.isfinite(r["error"]) or str(r["verdict"]).startswith("error"))
                    for r, m in zip(rows, modes, strict=True))
    if not ok:
        raise ValueError(f"global_search: a malformed result for {name} start {i}: {rows!r}")
    return rows


def run_study(study: Study, cases, n_starts: int, *, first: int = 0, scheduler=None,
              write=lambda row: None) -> list[dict]:
    """Every (case, start) unit, in this process or (``scheduler``: an address) on a running
    ``dask.distributed`` scheduler; rows are checked, passed to ``write`` as units finish and
    returned in (case, start, mode) order."""
    engine = DaskCluster(address=scheduler, label="global-search") if scheduler else InProcess()
    units = [(name, i) for name in cases for i in range(first, first + n_starts)]
    tasks = [(f"{name}-{i}", (name, i)) for name, i in units]
    done = {}
    for tid, rows in engine.map(run_start, study, tasks):
        name, i = units[[t for t, _ in tasks].index(tid)]
        done[name, i] = check_rows(rows, name, i, study.modes)
        for row in rows:
            write(row)
            print(f"{name} {row['mode']:6s} start {i:3d}: error {row['error']:.2e} "
                  f"{row['verdict']:13s} {row['seconds']:.1f} s "
                  f"({row['compile_seconds']:.1f} s compiling)", flush=True)
    return [row for u in units for row in done[u]]


def summarise(rows) -> list[dict]:
    """Per (case, mode): successes, wrong answers that say ``converged``, median seconds per
    fit with and without the fits' solver compiles, the total of those compiles and how many
    fits compiled at all, and the slowest screening (the first one in a process compiles the
    screening program: its excess over the median screening is that compile)."""
    out = []
    for case in dict.fromkeys(r["case"] for r in rows):
        for mode in dict.fromkeys(r["mode"] for r in rows):
            sel = [r for r in rows if r["case"] == case and r["mode"] == mode]
            if not sel:
                continue
            comp = [float(r["compile_seconds"]) for r in sel
                    if np.isfinite(float(r["compile_seconds"]))]
            warm = [float(r["seconds"]) - float(r["compile_seconds"]) for r in sel
                    if np.isfinite(float(r["compile_seconds"]))]
            scr = [float(r["screen_seconds"]) for r in sel if float(r["screen_seconds"]) > 0]
            out.append(dict(
                case=case, mode=mode, n=len(sel),
                success=sum(_true(r["success"]) for r in sel),
                wrong_but_converged=sum((not _true(r["success"])) and r["verdict"] == "converged"
                                        for r in sel),
                crashed=sum(str(r["verdict"]).startswith("error") for r in sel),
                median_seconds=float(np.median([float(r["seconds"]) for r in sel])),
                median_seconds_without_compile=float(np.median(warm)) if warm else float("nan"),
                compile_seconds_total=float(np.sum(comp)),
                fits_that_compiled=sum(c > 0 for c in comp),
                ran_global=len(scr),
                median_screen_seconds=float(np.median(scr)) if scr else float("nan"),
                max_screen_seconds=float(np.max(scr)) if scr else float("nan"),
            ))
    return out


def _true(x) -> bool:
    return x is True or str(x) == "True"


def markdown(summary) -> str:
    """The summary as the table of ``experiments/README.md`` ("Global light search")."""
    lines = ["| case | mode | fits | recovered (≤ 1e-6) | wrong but `converged` | crashed | "
             "median s per fit | median s without fit compiles | fit compiles (fits, s) | "
             "global stage ran | screening median / max s |",
             "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for r in summary:
        lines.append(
            f"| {r['case']} | {r['mode']} | {r['n']} | {r['success']} | "
            f"{r['wrong_but_converged']} | {r['crashed']} | {r['median_seconds']:.1f} | "
            f"{r['median_seconds_without_compile']:.1f} | {r['fits_that_compiled']}, "
            f"{r['compile_seconds_total']:.0f} | {r['ran_global']} | "
            f"{r['median_screen_seconds']:.1f} / {r['max_screen_seconds']:.1f} |")
    return "\n".join(lines)


def read_rows(paths) -> list[dict]:
    """Rows of earlier runs' CSV files (``--summarise``)."""
    rows = []
    for p in paths:
        with open(p, newline="") as f:
            rows += list(csv.DictReader(f))
    return rows


def plot(summary, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cases = list(dict.fromkeys(s["case"] for s in summary))
    modes = list(dict.fromkeys(s["mode"] for s in summary))
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    width = 0.8 / max(len(modes), 1)
    for j, mode in enumerate(modes):
        rate = [next((s["success"] / s["n"] for s in summary
                      if s["case"] == c and s["mode"] == mode), 0.0) for c in cases]
        secs = [next((s["median_seconds"] for s in summary
                      if s["case"] == c and s["mode"] == mode), 0.0) for c in cases]
        x = np.arange(len(cases)) + j * width
        axes[0].bar(x, rate, width, label=mode)
        axes[1].bar(x, secs, width, label=mode)
    for ax, title in zip(axes, ("success rate (≤ 1e-6)", "median seconds per fit"), strict=True):
        ax.set_xticks(np.arange(len(cases)) + width * (len(modes) - 1) / 2, cases)
        ax.set_title(title)
    axes[0].set_ylim(0, 1.05)
    axes[0].legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None) -> list[dict]:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cases", nargs="+", default=list(CASES), choices=list(CASES))
    ap.add_argument("--modes", nargs="+", default=list(MODES), choices=list(MODES))
    ap.add_argument("--starts", type=int, default=100, help="random starts per case")
    ap.add_argument("--first", type=int, default=0,
                    help="index of the first start (a later run continues a study)")
    ap.add_argument("--size", type=int, default=32, help="image width = height (pixels)")
    ap.add_argument("--global-starts", type=int, default=256,
                    help="candidates screened by the global search")
    ap.add_argument("--probes", type=int, default=32,
                    help="clipper probes per case that fix its padded sizes (one bucket)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--scheduler", default=None, metavar="ADDRESS",
                    help="run the starts on this running dask.distributed scheduler "
                         "(tcp://host:port); default: one after another in this process")
    ap.add_argument("--stem", default=None, help="output file stem (default global_search)")
    ap.add_argument("--quick", action="store_true", help="smoke test: 1 case, 1 start, 32²")
    ap.add_argument("--out", type=Path, default=OUT)
    ap.add_argument("--summarise", nargs="+", type=Path, default=None, metavar="CSV",
                    help="only summarise these CSV files of earlier runs (a table to stdout, "
                         "the plot to <out>/<stem>.png)")
    a = ap.parse_args(argv)
    enable_compilation_cache()  # the renders' programs persist between runs
    if a.summarise:
        summary = summarise(read_rows(a.summarise))
        print(markdown(summary))
        a.out.mkdir(parents=True, exist_ok=True)
        plot(summary, a.out / f"{a.stem or 'global_search'}.png")
        return summary
    if a.quick:
        a.cases, a.starts, a.size, a.global_starts = ["pergola"], 1, 32, 64
    a.out.mkdir(parents=True, exist_ok=True)
    stem = a.stem or ("global_search_quick" if a.quick else "global_search")
    study = Study(a.size, tuple(a.modes), a.global_starts, a.seed, a.probes)
    t0 = time.perf_counter()
    # written row by row as units finish (a long run that is stopped keeps what it
    # measured), then rewritten in (case, start, mode) order: the same file wherever it ran
    with open(a.out / f"{stem}.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=FIELDS)
        w.writeheader()

        def write(row):
            w.writerow(row)
            f.flush()

        rows = run_study(study, a.cases, a.starts, first=a.first, scheduler=a.scheduler,
                         write=write)
    with open(a.out / f"{stem}.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=FIELDS)
        w.writeheader()
        w.writerows(rows)
    summary = summarise(rows)
    for s in summary:
        print(f"{s['case']:8s} {s['mode']:6s} {s['success']}/{s['n']} recovered, "
              f"{s['wrong_but_converged']} wrong-but-converged, {s['crashed']} crashed, "
              f"median {s['median_seconds']:.1f} s "
              f"({s['median_seconds_without_compile']:.1f} s without compiling; "
              f"{s['compile_seconds_total']:.0f} s compiling in {s['fits_that_compiled']} fits)")
    print(f"{len(rows)} fits in {time.perf_counter() - t0:.0f} s wall")
    plot(summary, a.out / f"{stem}.png")
    return summary


if __name__ == "__main__":
    main()
