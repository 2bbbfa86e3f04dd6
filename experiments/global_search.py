"""How often does a light fit find the true light on periodic occluders, local vs auto vs global?

Question: on scenes whose shadows repeat (a pergola of slats under a sun, a picket fence under
a point light, louvres in front of a wall under a sun; ``jaxshade.scenes_periodic``), from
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

    .venv/bin/python experiments/global_search.py                  # 3 cases, 100 starts, 128²
    .venv/bin/python experiments/global_search.py --starts 20 --size 64 --cases pergola
    .venv/bin/python experiments/global_search.py --quick          # smoke test: tiny

Writes ``experiments/out/global_search.csv`` (one row per case, mode and start) and
``global_search.png`` (success rate and median seconds per fit, per case and mode).

Last result: see ``experiments/README.md`` ("Global light search") — the numbers there are
the ones this script printed, with the command and the machine's load.
"""

from __future__ import annotations

import argparse
import csv
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from jaxshade import Renderer  # noqa: E402
from jaxshade._fit.feasible import default_bounds, receiver_normal  # noqa: E402
from jaxshade._fit.search import AutoSearch, GlobalSearch, LocalSearch, search_fit  # noqa: E402
from jaxshade._fit.select_joint import select_lights  # noqa: E402
from jaxshade.scene import DirectionalLight  # noqa: E402
from jaxshade.scenes_periodic import louvre_scene, pergola_scene, picket_fence_scene  # noqa: E402

OUT = Path(__file__).resolve().parent / "out"
CASES = {"pergola": pergola_scene, "fence": picket_fence_scene, "louvres": louvre_scene}
MODES = ("local", "auto", "global")
TOL = 1e-6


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


def strategy(mode: str, seed: int, global_starts: int):
    g = GlobalSearch(starts=global_starts, seed=seed)
    return {"local": LocalSearch(), "auto": AutoSearch(g), "global": g}[mode]


FIELDS = ("case", "mode", "start", "error", "success", "verdict", "residual_rms", "seconds",
          "compile_seconds", "starts")


def run_case(name: str, size: int, n_starts: int, modes, global_starts: int, seed: int,
             write=lambda row: None):
    """The fits of one case; each row is passed to ``write`` as soon as it is done."""
    truth = CASES[name](width=size)
    rt = Renderer(truth, dtype=jnp.float64)
    target = np.asarray(rt(rt.params0))
    sel = select_lights(truth, 0, ("geometry",))
    true_value = np.asarray(sel(rt.params0))
    rng = np.random.default_rng(seed)
    rows = []
    for i in range(n_starts):
        start = random_start(truth, rng)
        key = "direction" if isinstance(truth.lights[0], DirectionalLight) else "position"
        scene0 = truth.with_light(0, **{key: start})
        for mode in modes:
            r = Renderer(scene0, dtype=jnp.float64)
            t0 = time.perf_counter()
            try:
                out = search_fit(r, r.params0, target, select=sel,
                                 search=strategy(mode, seed + i, global_starts))
            except Exception as e:  # a crash is a result here: it is counted, not hidden
                rows.append(dict(case=name, mode=mode, start=i, error=float("nan"),
                                 success=False, verdict=f"error: {type(e).__name__}",
                                 residual_rms=float("nan"), seconds=time.perf_counter() - t0,
                                 compile_seconds=float("nan"), starts=0))
                write(rows[-1])
                continue
            err = error(truth, out.best.value, true_value)
            compile_s = sum(m.fit.compile_seconds for m in out.minima if m.fit is not None)
            rows.append(dict(case=name, mode=mode, start=i, error=err, success=err <= TOL,
                             verdict=out.verdict.verdict, residual_rms=out.verdict.residual_rms,
                             seconds=time.perf_counter() - t0, compile_seconds=compile_s,
                             starts=out.starts))
            write(rows[-1])
            print(f"{name} {mode:6s} start {i:3d}: error {err:.2e} {out.verdict.verdict:13s} "
                  f"{rows[-1]['seconds']:.1f} s ({compile_s:.1f} s compiling)", flush=True)
    return rows


def summarise(rows) -> list[dict]:
    out = []
    for case in dict.fromkeys(r["case"] for r in rows):
        for mode in dict.fromkeys(r["mode"] for r in rows):
            sel = [r for r in rows if r["case"] == case and r["mode"] == mode]
            if not sel:
                continue
            warm = [r["seconds"] - r["compile_seconds"] for r in sel
                    if np.isfinite(r["compile_seconds"])]
            out.append(dict(
                case=case, mode=mode, n=len(sel),
                success=sum(r["success"] for r in sel),
                wrong_but_converged=sum((not r["success"]) and r["verdict"] == "converged"
                                        for r in sel),
                median_seconds=float(np.median([r["seconds"] for r in sel])),
                median_seconds_without_compile=float(np.median(warm)) if warm else float("nan"),
            ))
    return out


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
    ap.add_argument("--size", type=int, default=128, help="image width = height (pixels)")
    ap.add_argument("--global-starts", type=int, default=256,
                    help="candidates screened by the global search")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--quick", action="store_true", help="smoke test: 1 case, 1 start, 32²")
    ap.add_argument("--out", type=Path, default=OUT)
    a = ap.parse_args(argv)
    if a.quick:
        a.cases, a.starts, a.size, a.global_starts = ["pergola"], 1, 32, 64
    a.out.mkdir(parents=True, exist_ok=True)
    stem = "global_search_quick" if a.quick else "global_search"
    rows = []
    # written row by row: a long run that is stopped keeps what it measured
    with open(a.out / f"{stem}.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=FIELDS)
        w.writeheader()

        def write(row):
            w.writerow(row)
            f.flush()

        for case in a.cases:
            rows += run_case(case, a.size, a.starts, a.modes, a.global_starts, a.seed, write)
    summary = summarise(rows)
    for s in summary:
        print(f"{s['case']:8s} {s['mode']:6s} {s['success']}/{s['n']} recovered, "
              f"{s['wrong_but_converged']} wrong-but-converged, median {s['median_seconds']:.1f} s "
              f"({s['median_seconds_without_compile']:.1f} s without compiling)")
    plot(summary, a.out / f"{stem}.png")
    return summary


if __name__ == "__main__":
    main()
