"""How well, and from how far, can a light be recovered from one image?

Question: for the bundled scenes, a light moved by ~25 % of the scene diagonal (a direction
rotated by 0.25 rad) is fitted back from its rendered image with ``jaxshade.fit`` (the
engine of ``jaxshade fit-light``). (1) Noise-free: is the recovered value exact
(≤ 1e-6 × diagonal, ≤ 1e-6 rad)? (2) Gaussian noise σ = 0.01: is the RMS error over noise
draws at the Cramér–Rao bound (ratio ≤ 1.5; noisy fits start at the truth, so this measures
the estimator's spread, not its basin; CRB = sqrt(trace Σ), Σ = σ² (JᵀJ)⁻¹ at the truth, in
scene units or, for a direction, radians)? (3) Basin: from random starts (a ball of radius
0.3 × diagonal around the truth, kept above the scene; directions within 0.5 rad), how often
does the fit converge to the truth? (4) Topology: how many clipper restarts do fits cross
(the largest count is reported)? Iterations and wall time, with compile time separately.

Command::

    .venv/bin/python experiments/recover_light.py            # full run (see budget below)
    .venv/bin/python experiments/recover_light.py --quick    # smoke test: 1 scene, tiny
    .venv/bin/python experiments/recover_light.py --crossing --size 64   # case (4)

Writes ``experiments/out/recover_light.csv`` and ``recover_light.png``.

``--scheduler ADDRESS``: the basin starts (the units: :func:`basin_fit`, one fit each) run as
tasks on a running ``dask.distributed`` scheduler (``jaxshade.sun.DaskCluster``, the engine
of ``sun-study``) instead of one after another here; every start is run (no time cap). A
case's starts are all drawn from the script's generator before any is fitted (the same draws
as a sequential run that is not cut short by the cap), so the results do not depend on where
they ran; each is checked before it is counted.

Compiled solver steps are shared between all fits whose renderers fall in one size bucket
(``Renderer.split``: the topology travels as arrays); only a start that needs larger buckets
costs a compile (10-60 s on the shared 2-core CPU). A 100-start basin takes 2-45 minutes per
case at 128² (site, 721 polygons, the longest); ``--budget-min`` (default 15) caps it (the
CSV says how many starts were run) unless ``--basin-seconds`` is given.

Last result (2026-12-14, the six default cases, 100 starts each, 4,948 s on the shared 2-core
CPU): noise-free errors 1.9e-16 … 4.2e-15 × diagonal and 0.0 rad; RMS / CRB 0.74 … 1.11; basin
100/100 on five cases, 93/100 on interpenetrating. The other six data scenes (``--cases``, one
process each, 100 starts): noise-free ≤ 7.6e-10 × diagonal or 0.0 rad, basin 100/100 on all
six. Tables in ``experiments/README.md``; ``<stem>_starts.csv`` lists every basin start.
"""

from __future__ import annotations

import argparse
import csv
import time
from dataclasses import dataclass
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from jaxshade import Renderer  # noqa: E402
from jaxshade.fitting import cramer_rao, fit, select_light_direction, select_light_position  # noqa: E402
from jaxshade.rendering.params import params_from_scene  # noqa: E402
from jaxshade.scene.document import load_scene  # noqa: E402
from jaxshade.scene.model import DirectionalLight  # noqa: E402
from jaxshade.sun import DaskCluster  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
CASES = (
    ("cube-on-floor", 0),
    ("two-lights", 0),
    ("two-lights", 1),
    ("holes", 0),
    ("interpenetrating", 0),
    ("demo", 0),
)


def model_at(scene):
    """A renderer of ``scene``'s topology and ``scene``'s own params.

    ``Renderer.split`` hands the fit its topology as arrays, so fits whose renderers fall in
    the same size bucket share one compiled solver step: a new start topology costs no
    compile unless it needs larger buckets."""
    return Renderer(scene, dtype=jnp.float64), params_from_scene(scene, jnp.float64)


def set_light(scene, k, value):
    """The scene with light k's position (point) or direction (directional) set to value."""
    if isinstance(scene.lights[k], DirectionalLight):
        return scene.with_light(k, direction=value)
    return scene.with_light(k, position=value)


def rotate(d, axis, angle):
    d = d / np.linalg.norm(d)
    axis = axis - (axis @ d) * d
    axis = axis / np.linalg.norm(axis)
    return d * np.cos(angle) + np.cross(axis, d) * np.sin(angle)


def error(value, truth, directional, diag):
    """Position error / diagonal, or angle in radians."""
    v = np.asarray(value, dtype=np.float64)
    if directional:
        t = truth / np.linalg.norm(truth)
        return float(np.arccos(np.clip(v @ t / np.linalg.norm(v), -1.0, 1.0)))
    return float(np.linalg.norm(v - truth) / diag)


def run_case(name, k, size, starts, draws, rng, basin_seconds, starts_log=None,
             scheduler=None):
    """One case's row; each basin start is appended to ``starts_log`` (a list) if given.
    All ``starts`` basin starts are drawn from ``rng`` before any runs (so the next case's
    draws do not depend on how many fitted in the time cap); with ``scheduler`` they run as
    tasks on that ``dask.distributed`` scheduler."""
    scene = load_scene(ROOT / "data" / f"{name}.json")
    scene = scene.with_size(size)
    diag = scene.diagonal
    light = scene.lights[k]
    directional = isinstance(light, DirectionalLight)
    select = select_light_direction(k) if directional else select_light_position(k)
    lo, hi = scene.bounding_box()
    if directional:
        truth = rotate(light.direction, rng.normal(size=3), 0.25)
    else:
        # 25 % of the diagonal, in a random direction that keeps the light above the scene
        while True:
            u = rng.normal(size=3)
            u /= np.linalg.norm(u)
            truth = light.position + 0.25 * diag * u
            if truth[2] > hi[2] + 0.05 * diag:
                break
    t_scene = set_light(scene, k, truth)
    rt = Renderer(t_scene, dtype=jnp.float64)
    target = np.asarray(rt(rt.params0))
    row = {"scene": name, "light": k, "kind": "directional" if directional else "point",
           "size": size, "moved": 0.25 if directional else 0.25 * diag}

    # (1) noise-free, from the scene's own value
    m0, p0 = model_at(scene)
    res = fit(m0, p0, target, select=select, throw=False)
    row.update(
        noise_free_error=error(res.value, truth, directional, diag),
        converged=res.succeeded,
        iterations=res.iterations,
        topology_updates=res.topology_updates,
        seconds=round(res.seconds, 3),
        compile_seconds=round(res.compile_seconds, 3),
    )
    # (2) noise: start at the truth's topology model (the noise-free fit's final model)
    sigma = 0.01
    mt, p_truth = model_at(t_scene)
    errs, t_noise = [], time.perf_counter()
    for _ in range(draws):
        noisy = target + sigma * rng.normal(size=target.shape)
        r = fit(mt, p_truth, noisy, select=select, throw=False)
        v = np.asarray(r.value)
        if directional:
            errs.append(error(v, truth, True, diag))
        else:
            errs.append(float(np.linalg.norm(v - truth)))
    crb = float("nan")
    if draws:
        space = "internal" if directional else "user"
        cov = np.asarray(cramer_rao(mt, p_truth, select, sigma, space=space))
        crb = float(np.sqrt(np.trace(cov)))
    rms = float(np.sqrt(np.mean(np.square(errs)))) if errs else float("nan")
    row.update(noise_draws=draws, rms_error=rms, crb_rms=crb, ratio=rms / crb,
               noise_seconds=round(time.perf_counter() - t_noise, 2))

    # (3) basin of convergence from random starts; (4) the largest topology-update count
    starts_at = [basin_start_value(truth, directional, diag, hi, rng) for _ in range(starts)]
    basin = BasinCase(name, k, size, np.asarray(truth, dtype=np.float64), target)
    t_basin = time.perf_counter()
    entries = run_basin(basin, starts_at, basin_seconds, scheduler)
    ok = compiles = 0
    basin_compile = 0.0
    max_updates = res.topology_updates
    for entry in entries:
        if starts_log is not None:
            starts_log.append({k_: v for k_, v in entry.items() if k_ != "compile_seconds"})
        if "final_error" not in entry:
            print(f"  start {entry['start']}: {entry['outcome']}")
            continue
        compiles += int(entry["compile_seconds"] > 0)
        basin_compile += entry["compile_seconds"]
        ok += int(entry["success"])
        max_updates = max(max_updates, entry["topology_updates"])
    n = len(entries)
    row.update(basin_starts=n, basin_success=ok / n if n else float("nan"),
               max_topology_updates=max_updates, basin_compiles=compiles,
               basin_compile_seconds=round(basin_compile, 1),
               basin_seconds=round(time.perf_counter() - t_basin, 1))
    return row


def basin_start_value(truth, directional, diag, hi, rng) -> np.ndarray:
    """One basin start: a direction within 0.5 rad of the truth, or a position in the ball of
    radius 0.3 × diagonal around it, kept above the scene."""
    if directional:
        return rotate(truth, rng.normal(size=3), rng.uniform(0.0, 0.5))
    while True:
        u = rng.normal(size=3)
        s = truth + 0.3 * diag * rng.uniform() ** (1 / 3) * u / np.linalg.norm(u)
        if s[2] > hi[2] + 0.05 * diag:
            return s


@dataclass(frozen=True)
class BasinCase:
    """What a basin start needs (sent once to every worker): the data scene ``name`` at
    ``size``, light ``k``, its true value and the target image (H, W, 3)."""

    name: str
    k: int
    size: int
    truth: np.ndarray
    target: np.ndarray


def basin_fit(case: BasinCase, n: int, s) -> dict:
    """The unit of the basin study: the fit from start ``s`` (start number ``n``), as one
    ``_starts.csv`` entry plus its ``compile_seconds``. Deterministic given its arguments
    (only the times depend on where it runs): in this process or on any Dask worker."""
    jax.config.update("jax_enable_x64", True)  # a fresh worker process has not set it
    scene = load_scene(ROOT / "data" / f"{case.name}.json").with_size(case.size)
    directional = isinstance(scene.lights[case.k], DirectionalLight)
    select = select_light_direction(case.k) if directional else select_light_position(case.k)
    s = np.asarray(s, dtype=np.float64)
    entry = {"scene": case.name, "light": case.k, "start": n,
             "start_error": error(s, case.truth, directional, scene.diagonal)}
    try:
        t_start = time.perf_counter()
        ms, ps = model_at(set_light(scene, case.k, s))
        r = fit(ms, ps, case.target, select=select, throw=False)
    except Exception as e:  # noqa: BLE001 -- a failed start counts as a failure, reported
        return {**entry, "success": False, "outcome": f"{type(e).__name__}: {e}"[:300]}
    err = error(r.value, case.truth, directional, scene.diagonal)
    outcome = "ok" if r.succeeded else f"{r.result}, topology stable: {r.topology_stable}"
    return {**entry, "success": bool(r.succeeded and err <= 1e-6), "outcome": outcome[:300],
            "final_error": err, "iterations": r.iterations,
            "topology_updates": r.topology_updates, "final_loss": float(r.loss),
            "start_value": list(map(float, s)),
            "final_value": list(map(float, np.asarray(r.value))),
            "seconds": round(time.perf_counter() - t_start, 2),
            "compile_seconds": float(r.compile_seconds)}


def run_basin(case: BasinCase, starts, basin_seconds: float, scheduler=None) -> list[dict]:
    """The fits from ``starts``, in start order. In this process: one after another until
    ``basin_seconds`` have passed; with ``scheduler`` (an address) every start is a task on
    that ``dask.distributed`` scheduler (no time cap: the cluster's size decides the cost).
    Each entry is checked before it is kept."""
    if scheduler:
        engine = DaskCluster(address=scheduler, label="recover-light")
        got = dict(engine.map(basin_fit, case, [(n, (n, s)) for n, s in enumerate(starts)]))
        entries = [got[n] for n in range(len(starts))]
    else:
        entries, deadline = [], time.perf_counter() + basin_seconds
        for n, s in enumerate(starts):
            if time.perf_counter() > deadline:
                break
            entries.append(basin_fit(case, n, s))
    for n, e in enumerate(entries):
        if e.get("start") != n or not isinstance(e.get("success"), bool) or (
                "final_error" in e and not np.isfinite(e["final_error"])):
            raise ValueError(f"recover_light: a malformed basin result for start {n}: {e!r}")
    return entries


def crossing_case(size, truth=(1.5, -1.0, 1.6)):
    """cube-on-floor: the light passes over the cube from one side to the other, crossing the
    planes x = ±0.5 and y = ±0.5 of its side faces and dropping from z = 3.5 to 1.6 (from
    (-1.5, 1, 3.5) to (1.5, -1, 1.6): the fit crosses 2 topology changes)."""
    scene = load_scene(ROOT / "data" / "cube-on-floor.json")
    scene = scene.with_size(size)
    truth = np.asarray(truth, dtype=np.float64)
    rt = Renderer(set_light(scene, 0, truth), dtype=jnp.float64)
    target = np.asarray(rt(rt.params0))
    r0 = Renderer(scene, dtype=jnp.float64)
    res = fit(r0, r0.params0, target, select=select_light_position(0), throw=False)
    return {"scene": "cube-on-floor (crossing)", "light": 0, "kind": "point", "size": size,
            "moved": float(np.linalg.norm(truth - scene.lights[0].position)),
            "noise_free_error": error(res.value, truth, False, scene.diagonal),
            "converged": res.succeeded, "iterations": res.iterations,
            "topology_updates": res.topology_updates, "seconds": round(res.seconds, 2),
            "compile_seconds": round(res.compile_seconds, 2)}


def plot(rows, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = [f"{r['scene']}/{r['light']}" for r in rows]
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.8))
    ax[0].bar(labels, [r["ratio"] for r in rows])
    ax[0].axhline(1.0, color="k", lw=0.8)
    ax[0].axhline(1.5, color="r", lw=0.8, ls="--")
    ax[0].set_ylabel("RMS error / Cramér–Rao (σ = 0.01)")
    ax[1].bar(labels, [r["basin_success"] for r in rows])
    ax[1].set_ylabel("basin success rate")
    for a in ax:
        a.tick_params(axis="x", rotation=45)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="smoke test: one scene, tiny")
    ap.add_argument("--size", type=int, default=128)
    ap.add_argument("--starts", type=int, default=100)
    ap.add_argument("--draws", type=int, default=20)
    ap.add_argument("--budget-min", type=float, default=15.0)
    ap.add_argument("--basin-seconds", type=float, default=None,
                    help="time cap of each case's basin study (default: from the budget)")
    ap.add_argument("--cases", default=None, help="comma list scene:k (default: all)")
    ap.add_argument("--out", default=str(ROOT / "experiments" / "out"))
    ap.add_argument("--stem", default="recover_light",
                    help="output file stem: <out>/<stem>.csv and .png")
    ap.add_argument("--scheduler", default=None, metavar="ADDRESS",
                    help="run the basin starts on this running dask.distributed scheduler "
                         "(tcp://host:port; no --budget-min cap); default: in this process")
    ap.add_argument("--crossing", action="store_true",
                    help="only the case whose solution lies across several topology changes")
    a = ap.parse_args(argv)
    if a.crossing:
        row = crossing_case(64 if a.quick else a.size)
        print(row, flush=True)
        out = Path(a.out)
        out.mkdir(parents=True, exist_ok=True)
        with open(out / "recover_light_crossing.csv", "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(row))
            w.writeheader()
            w.writerow(row)
        return
    cases = CASES
    if a.cases:
        cases = tuple((c.split(":")[0], int(c.split(":")[1])) for c in a.cases.split(","))
    if a.quick:
        cases, a.size, a.starts, a.draws = cases[:1], 32, 2, 3
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(2024)
    t0 = time.perf_counter()
    rows, starts_log = [], []
    for i, (name, k) in enumerate(cases):
        # the basin study of each case gets half of its equal share of what is left
        left = a.budget_min * 60 - (time.perf_counter() - t0)
        basin_seconds = max(left, 0) / (len(cases) - i) * 0.5
        if a.basin_seconds is not None:
            basin_seconds = a.basin_seconds
        row = run_case(name, k, a.size, a.starts, a.draws, rng, basin_seconds, starts_log,
                       a.scheduler)
        rows.append(row)
        print(row, flush=True)
    with open(out / f"{a.stem}.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    if starts_log:
        keys = list(dict.fromkeys(key for e in starts_log for key in e))
        with open(out / f"{a.stem}_starts.csv", "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=keys)
            w.writeheader()
            w.writerows(starts_log)
    plot(rows, out / f"{a.stem}.png")
    print(f"wrote {out / a.stem}.csv in {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
