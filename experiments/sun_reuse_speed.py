"""A year's shading: EnergyPlus, jaxshade's clipper on every sun, and topologies reused.

Question (issue 33, items 1-2): on the small buildings of ``tests/idf`` (one zone with a
window, an overhang, fins and a neighbouring block; two rotated zones with windows, a
skylight, overhangs, fins, a screen and a neighbour), how long does a year of sunlit
fractions take, side by side in one run and on the same suns,

* in EnergyPlus 25.2 (PolygonClipping at every timestep): its shading time, the CPU time
  ``perf record`` finds in its beam-shading routines (:data:`SHADING`, SolarShading.cc: the
  sun's cosines, the shadow overlaps, the clipping) in the same year's run -- its whole run
  and its reflection calculations (the models ask for FullExteriorWithReflections) beside
  it. The difference between runs with and without shading is below the runs' noise at
  these sizes, so it cannot time the shading;
* in jaxshade's clipper run on every sun (``chunk_fractions`` of a study without reuse, eight
  suns per call, one process);
* in jaxshade reusing topologies (:mod:`jaxshade.sun._reuse`: chunks of 1,024 suns taken by
  time of day then date, as ``sun-study`` takes them; one process),

and how far apart are the two jaxshade answers (the reuse path must equal the clipper's to
1e-12)? The suns are EnergyPlus's own (its reported azimuth and altitude at each timestep
with the sun up), so all three compute the same thing.

Run:  .venv/bin/python experiments/sun_reuse_speed.py [--timesteps 1 6] [--models world two_zones]
Needs EnergyPlus (``pip install 'jaxshade[energyplus]'``) and Linux ``perf``; writes
``experiments/out/sun_reuse_speed.md``. Results: docs/results.md ("Sun studies at building
scale").
"""

from __future__ import annotations

import argparse
import os
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from jaxshade.sun import chunk_fractions, study_scene
from jaxshade.sun._chunk import _cached, _polygons
from jaxshade.sun._reuse import reused_fractions
from jaxshade.sun._study import REUSE_CHUNK
from jaxshade.sun.energyplus import import_idf
from jaxshade.testing import energyplus as ep
from jaxshade.testing import energyplus_models as models

OUT = Path(__file__).resolve().parent / "out"
YEAR = ((1, 1), (12, 31))


# EnergyPlus's beam shading (SolarShading.cc): the per-timestep sunlit fractions by polygon
# clipping, from the sun's cosines to the overlaps; not the solar distribution inside zones,
# the sky view factors, the reports, nor the reflections (SolarReflectionManager)
SHADING = ("CalcPerSolarBeam", "FigureSolarBeamAtTimestep", "FigureSunCosines", "SHADOW",
           "SHDBKS", "SHDGSS", "SHDRVL", "SHDSBS", "CLIPPOLY", "CLIPLINE", "CLIPRECT", "CLIP",
           "HTRANS", "HTRANS0", "HTRANS1", "CTRANS", "INCLOS", "INTCPT", "ORDER",
           "DeterminePolygonOverlap", "CHKBKS", "CHKGSS", "CHKSBS", "SUN3", "SUN4",
           "polygon_contains_point", "MULTOL", "CalcBeamSolarOnWinRevealSurface")
HZ = 4000  # perf's sampling frequency (CPU clock)


def _perf_seconds(data: Path) -> tuple[float, float, float]:
    """(beam shading, reflections, everything) CPU seconds of a ``perf record`` of EnergyPlus."""
    out = subprocess.run(["perf", "report", "-i", str(data), "--stdio", "-n", "--sort", "symbol"],
                         capture_output=True, text=True, check=True).stdout
    shade = refl = total = 0
    for line in out.splitlines():
        parts = line.split()
        if len(parts) < 4 or not parts[0].endswith("%") or not parts[1].isdigit():
            continue
        n, sym = int(parts[1]), parts[3]
        total += n
        if sym.startswith("EnergyPlus::SolarShading::") and sym.split("::")[-1] in SHADING:
            shade += n
        elif sym.startswith("EnergyPlus::SolarReflectionManager::"):
            refl += n
    return shade / HZ, refl / HZ, total / HZ


def energyplus_shading(tmp: Path, model: str, per_hour: int):
    """(beam-shading CPU s, reflections CPU s, run CPU s, wall s, the run, the model's
    file): one PolygonClipping run of the year under ``perf record``."""
    text = models.MODELS[f"{model}.idf"](1.0, per_hour=per_hour, period=YEAR)
    idf = tmp / f"{model}-{per_hour}.idf"
    idf.write_text(text)
    folder = tmp / f"{model}-{per_hour}"
    folder.mkdir()
    data = folder / "perf.data"
    cmd = ["perf", "record", "-q", "-F", str(HZ), "-o", str(data), str(ep.energyplus_binary()),
           "-d", str(folder)]
    w = ep.weather_file()
    if w is not None:
        cmd += ["-w", str(w)]
    t0 = time.perf_counter()
    subprocess.run([*cmd, str(idf)], capture_output=True, text=True, check=True)
    wall = time.perf_counter() - t0
    shade, refl, total = _perf_seconds(data)
    return shade, refl, total, wall, ep.Run(folder=folder, seconds=wall), idf


def by_time_of_day(labels: list, n: int) -> np.ndarray:
    """The order a reusing study takes its suns in: by time of day, then date."""
    tod = np.array([lab[2] * 60 + lab[3] for lab in labels])[:n]
    return np.lexsort((np.arange(n), tod))


def jaxshade_times(scene, d: np.ndarray, order: np.ndarray):
    """(per-sun clipper seconds, reuse seconds, max |difference|, clipper suns of the reuse
    path, (receiver, sun) pairs from another sun's labels / all pairs)."""
    st = study_scene(scene)
    t0 = time.perf_counter()
    per_sun = np.concatenate([chunk_fractions(st, d[a : a + 8]) for a in range(0, len(d), 8)],
                             axis=1)
    t_clip = time.perf_counter() - t0
    rs = _cached(study_scene(scene, reuse=True))
    pol = _polygons(rs)
    dd = d[order]
    t0 = time.perf_counter()
    parts, stats = [], []
    for a in range(0, len(dd), REUSE_CHUNK):
        fr, s = reused_fractions(rs, pol, dd[a : a + REUSE_CHUNK])
        parts.append(fr)
        stats.append(s)
    t_reuse = time.perf_counter() - t0
    reused = np.empty_like(per_sun)
    reused[:, order] = np.concatenate(parts, axis=1)
    borrowed = sum(s.borrowed_pairs for s in stats)
    pairs = sum(s.reused_pairs + s.direct_pairs for s in stats)
    return (t_clip, t_reuse, float(np.abs(reused - per_sun).max()),
            sum(s.clipper_suns for s in stats), borrowed / max(pairs, 1))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--timesteps", type=int, nargs="+", default=[1, 6])
    ap.add_argument("--models", nargs="+", default=["world", "two_zones"])
    a = ap.parse_args()
    if ep.energyplus_binary() is None:
        raise SystemExit("EnergyPlus is not installed: pip install 'jaxshade[energyplus]'")
    lines = [f"# A year's shading: EnergyPlus 25.2 beside jaxshade (load {os.getloadavg()[0]:.2f} "
             f"at the start)", "",
             "| model | timesteps/h | suns | EnergyPlus beam shading CPU s (its reflections; "
             "whole run) | jaxshade clipper on every sun s | reuse s | clipper suns of the "
             "reuse path | pairs from another sun's labels | reuse / EnergyPlus | "
             "max abs diff |", "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    with tempfile.TemporaryDirectory(prefix="reuse-speed-") as t:
        tmp = Path(t)
        for per_hour in a.timesteps:
            for model in a.models:
                shade, refl, total, _, run, idf = energyplus_shading(tmp, model, per_hour)
                labels, dirs, alt = ep.sun_of_run(run.sql)
                up = alt > 0
                d = np.ascontiguousarray(dirs[up])
                lab = [x for x, u in zip(labels, up, strict=True) if u]
                scene = import_idf(idf)
                t_clip, t_reuse, diff, csuns, frac = jaxshade_times(
                    scene, d, by_time_of_day(lab, len(d)))
                lines.append(f"| {model} | {per_hour} | {len(d)} | {shade:.3f} ({refl:.2f}; "
                             f"{total:.2f}) | {t_clip:.2f} | {t_reuse:.2f} | {csuns} | "
                             f"{frac:.1%} | {t_reuse / max(shade, 1e-9):.0f} × | {diff:.1e} |")
                print(lines[-1], flush=True)
    text = "\n".join(lines)
    print(text)
    OUT.mkdir(exist_ok=True)
    (OUT / "sun_reuse_speed.md").write_text(text + "\n")


if __name__ == "__main__":
    main()
