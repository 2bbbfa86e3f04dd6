"""Time to first answer (issue 15, deliverable 6): the wall time of each ``jaxshade`` verb as a
fresh process, with a cold and a warm persistent compilation cache, split into stages.

Each case runs as a subprocess twice with one fresh ``JAXSHADE_CACHE_DIR`` (a temporary
folder): the first run is *cold* (an empty cache: everything JAX needs is traced, lowered and
compiled), the second *warm* (the same work in a new process: traced and lowered again, the
compiled programs read from the cache). The child is the command itself, ``python -X
importtime -m jaxshade.cli VERB ...``, with ``JAXSHADE_STAGE_TIMES`` set, so that it writes its
stage times at exit (``jaxshade.io.stages``):

- ``import``: the cumulative time of the top-level imports (``-X importtime``; the lazy
  imports inside a verb count too);
- ``topology``: time inside ``jaxshade.topology.compute_topology`` (the exact clipper);
- ``trace`` / ``lower`` / ``compile``: JAX's own ``jax.monitoring`` durations (jaxpr tracing,
  lowering to MLIR, the backend compile — or, warm, the cache read); cache hits and misses;
- ``other``: the rest of the child's wall time (the work itself, I/O, interpreter start).

The verbs that never import JAX (``--help``, ``check``, ``areas``, ``shadows``, ``render --path
reference``) must not import it, and the others must set it up through jaxshade (where the
stage listeners are registered): both are checked, and ``jax imported`` is reported.

Cases: every verb on each ``--scenes`` scene (default: the small data scenes; ``site.json`` is
721 polygons and slow to render; ``site:N`` is the generated site of about N polygons, e.g.
``--scenes site:10000 --size 256 --verbs areas,render-ref``, the issue's 10,000-polygon case),
at ``--size`` pixels (the scene's camera resized); plus
``fit-light`` on ``cube-on-floor`` at 128² with the light 1.1 units off (the issue's judged
case: to ≤ 1e-6 of the scene diagonal, ≤ 6 s warm, ≤ 12 s cold), its error reported. The
target is rendered by the reference path (``render --path reference --light-position``), so
the fit is judged against an independent renderer.

    nice .venv/bin/python experiments/time_to_answer.py                   # the default set
    nice .venv/bin/python experiments/time_to_answer.py --scenes two-lights --verbs fit-light
    nice .venv/bin/python experiments/time_to_answer.py --out experiments/out/time_to_answer.md
    nice .venv/bin/python experiments/time_to_answer.py --quick           # no JAX, seconds

The table is printed (markdown) and, with ``--out``, written; the load average (``uptime``)
before and after is part of it: the numbers are only comparable at similar load.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "data"
NO_JAX_VERBS = ("--help", "check", "areas", "shadows", "render-ref")
JAX_VERBS = ("render-jax", "fit-light", "demo")
DEFAULT_SCENES = ("cube-on-floor", "two-lights")
FIT_SIZE = 128
FIT_OFFSET = (0.6, -0.5, 0.77)  # 1.1 units: |(0.6, -0.5, 0.77)| = 1.098

@dataclass
class Run:
    wall: float
    stages: dict
    stdout: str


def run_child(uses_jax: bool, argv: list[str], cache: Path, cwd: Path) -> Run:
    """One fresh process: the command itself (``python -X importtime -m jaxshade.cli``), with
    ``JAXSHADE_STAGE_TIMES`` set (``jaxshade.io.stages``: the process writes its topology and
    JAX stage times at exit); its wall time and stages. ``uses_jax``: whether the verb is one
    that computes with JAX (a verb that is not must not import it)."""
    with tempfile.TemporaryDirectory() as tmp:
        report = Path(tmp) / "stages.json"
        env = {**os.environ, "JAXSHADE_CACHE_DIR": str(cache), "JAXSHADE_STAGE_TIMES": str(report)}
        cmd = [sys.executable, "-X", "importtime", "-m", "jaxshade.cli", *argv]
        t = time.perf_counter()
        p = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=cwd, timeout=1800)
        wall = time.perf_counter() - t
        if p.returncode != 0 or not report.exists():
            raise RuntimeError(f"{' '.join(argv)} failed ({p.returncode}):\n{p.stderr[-3000:]}")
        stages = json.loads(report.read_text())
    if stages["jax_imported"] and not stages["jax_listened"]:
        raise RuntimeError(f"{' '.join(argv)}: JAX was imported without jaxshade's set-up: "
                           "its stages were not seen")  # fmt: skip
    if stages["jax_imported"] and not uses_jax:
        raise RuntimeError(f"{' '.join(argv)}: a verb without JAX imported it")
    stages.update(rc=p.returncode, wall=wall)
    stages["import"] = _import_seconds(p.stderr.splitlines())
    return Run(wall, stages, p.stdout)


def _import_seconds(lines: list[str]) -> float:
    """Sum of the cumulative times of top-level imports in ``-X importtime`` output (its
    lines read ``import time: SELF | CUMULATIVE | NAME``, NAME indented two spaces a level)."""
    total = 0
    for ln in lines:
        parts = ln[len("import time:"):].split("|") if ln.startswith("import time:") else []
        if len(parts) != 3 or not parts[1].strip().isdigit():
            continue
        if not parts[2].startswith("  "):  # " name": top level; "   name": nested
            total += int(parts[1])
    return total / 1e6


def prepare_scene(name: str, size: int, folder: Path) -> Path:
    """``data/NAME.json`` with its camera at ``size``², saved in ``folder``; ``site:N`` is the
    generated site of about N polygons (``site_scene_with_polygons(N, seed=0)``)."""
    from jaxshade.scene.document import load_scene, save_scene

    out = folder / f"{name.replace(':', '-')}-{size}.json"
    if name.startswith("site:"):
        from jaxshade.scene.generators import site_scene_with_polygons

        scene = site_scene_with_polygons(int(name[5:]), seed=0)
    else:
        scene = load_scene(DATA / f"{name}.json")
    save_scene(scene.with_size(size), out)
    return out


def cases(scenes: list[str], verbs: list[str], size: int, folder: Path):
    """(label, uses_jax, argv) of every case; scenes written into ``folder``."""
    out = []
    if "--help" in verbs:
        out.append(("`jaxshade --help`", False, ["--help"]))
    for name in scenes:
        sc = str(prepare_scene(name, size, folder))
        tag = f"{name} {size}²"
        if "check" in verbs:
            out.append((f"`check` {tag}", False, ["check", sc]))
        if "areas" in verbs:
            out.append((f"`areas` {tag}", False, ["areas", sc, "--json"]))
        if "shadows" in verbs:
            out.append((f"`shadows` {tag}", False, ["shadows", sc, "-o", str(folder / "s.json")]))
        if "render-ref" in verbs:
            out.append((f"`render --path reference` {tag}", False,
                        ["render", sc, "-o", str(folder / "r.npy"), "--path", "reference"]))
        if "render-jax" in verbs:
            out.append((f"`render --path jax` {tag}", True,
                        ["render", sc, "-o", str(folder / "j.npy"), "--path", "jax"]))
    if "demo" in verbs:
        out.append(("`demo`", True, ["demo", "--out", str(folder / "demo")]))
    return out


def fit_case(folder: Path) -> tuple[str, list[str], list[float], float]:
    """The judged fit: cube-on-floor at 128², the light 1.1 units off; the target rendered by
    the reference path at the true light. Returns (label, argv, truth, diagonal)."""
    from jaxshade.scene.document import load_scene

    sc = prepare_scene("cube-on-floor", FIT_SIZE, folder)
    scene = load_scene(sc)
    truth = [float(a + b) for a, b in zip(scene.lights[0].position, FIT_OFFSET, strict=True)]
    target = folder / "fit-target.npy"
    where = "0=" + ",".join(repr(x) for x in truth)
    subprocess.run([sys.executable, "-m", "jaxshade.cli", "render", str(sc), "-o", str(target),
                    "--path", "reference", "--light-position", where],
                   check=True, env={**os.environ, "PYTHONPATH": str(ROOT)}, timeout=600)
    label = f"`fit-light` cube-on-floor {FIT_SIZE}², light 1.1 off"
    return label, ["fit-light", str(sc), str(target), "--json"], truth, float(scene.diagonal)


def fmt_row(label: str, kind: str, r: Run) -> str:
    s = r.stages
    cells = [label, kind, f"{r.wall:.2f}", f"{s['import']:.2f}", f"{s['topology']:.2f}",
             f"{s['trace']:.2f}", f"{s['lower']:.2f}", f"{s['compile']:.2f}",
             f"{s['misses']}/{s['hits']}", "yes" if s["jax_imported"] else "no"]  # fmt: skip
    return "| " + " | ".join(cells) + " |"


HEADER = ("| case | cache | wall s | import s | topology s | trace s | lower s | compile s "
          "| misses/hits | jax imported |\n| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: "
          "| ---: | --- |")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenes", default=",".join(DEFAULT_SCENES),
                    help="comma list of data/ scene names (default: %(default)s)")
    ap.add_argument("--verbs", default=",".join(NO_JAX_VERBS + JAX_VERBS),
                    help="comma list of: " + ", ".join(NO_JAX_VERBS + JAX_VERBS))
    ap.add_argument("--size", type=int, default=128, help="camera size of the scene cases")
    ap.add_argument("--out", help="also write the markdown table here")
    ap.add_argument("--quick", action="store_true",
                    help="a smoke run: --help, check and the reference render of cube-on-floor "
                    "at 32², no JAX")
    args = ap.parse_args(argv)
    if args.quick:
        args.scenes, args.verbs, args.size = "cube-on-floor", "--help,check,render-ref", 32
    verbs = args.verbs.split(",")
    scenes = [s for s in args.scenes.split(",") if s]
    load0 = os.getloadavg()
    rows, notes = [], []
    with tempfile.TemporaryDirectory(prefix="jaxshade-tta-") as tmp:
        folder = Path(tmp)
        todo = [(label, jax, a, None) for label, jax, a in cases(scenes, verbs, args.size, folder)]
        if "fit-light" in verbs:
            label, a, truth, diag = fit_case(folder)
            todo.append((label, True, a, (truth, diag)))
        for i, (label, uses_jax, a, fit) in enumerate(todo):
            cache = folder / f"cache{i}"
            for kind in ("cold", "warm"):
                r = run_child(uses_jax, a, cache, folder)
                rows.append(fmt_row(label, kind, r))
                print(rows[-1], flush=True)
                if fit is not None:
                    res = json.loads(r.stdout.strip().splitlines()[-1])
                    err = max(abs(p - t) for p, t in zip(res["position"], fit[0], strict=True))
                    notes.append(f"- {label}, {kind}: position error {err / fit[1]:.2e} of the "
                                 f"diagonal, verdict {res['verdict']}, {res['iterations']} "
                                 f"iterations, fit's own seconds {res['seconds']:.2f}")  # fmt: skip
    load1 = os.getloadavg()
    head = (f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, {os.cpu_count()} cores, "
            f"load average {load0[0]:.2f} before / {load1[0]:.2f} after; "
            f"`{' '.join(['experiments/time_to_answer.py', *(argv or sys.argv[1:])])}`")
    text = "\n".join([head, "", HEADER, *rows, "", *notes]) + "\n"
    print(text)
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
