"""jaxshade beside EnergyPlus itself: geometry, sunlit fractions, the hand-over, the known losses.

Question (issue 33): on small buildings (one zone with a window, an overhang, fins and a
neighbouring block; two rotated zones in relative coordinates), does jaxshade agree with
EnergyPlus 25.2's PolygonClipping at EnergyPlus's own suns, does EnergyPlus apply jaxshade's
hand-over exactly, and what does EnergyPlus lose on a concave caster and on a block floating on
an adiabatic floor? Parts:

(a) fractions at EnergyPlus's reported suns (``Site Solar Azimuth/Altitude Angle``), every
    caster convex; EnergyPlus's whole run with PolygonClipping and with ``ShadowCalculation`` =
    Scheduled (their difference bounds its shading time) beside jaxshade's clipper on the same
    suns;
(b) the Scheduled hand-over of a ``sun-study --format energyplus`` run: EnergyPlus's reported
    fractions against the file's (where EnergyPlus's sun is up);
(c) an L-shaped (concave) canopy against the same L split into two rectangles, and a block
    standing 0.5 m up on an adiabatic floor (EnergyPlus lets only outdoor-exposed faces cast);
(d) imported world vertices against EnergyPlus's report on copies scaled ×10,000;
(e) the instant of a timestep EnergyPlus's reported sun belongs to (pvlib at its start, middle
    and end).

Run:  .venv/bin/python experiments/energyplus_side_by_side.py [--timesteps 6] [--year] [--quick]
(default: June 21 for (a)-(c), December 21 for the floating block; ``--year``: Jan 1 - Dec 31;
``--quick``: hourly). Needs EnergyPlus (``pip install 'jaxshade[energyplus]'``); writes
``experiments/out/energyplus_side_by_side.md`` (``_year.md`` with ``--year``). Models:
:mod:`jaxshade.testing.energyplus_models`.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from jaxshade.sun import chunk_fractions, study_scene
from jaxshade.sun.energyplus import energyplus_surfaces, import_idf, surfaces_scene
from jaxshade.sun.energyplus._geometry import newell as models_normal
from jaxshade.testing import energyplus as ep
from jaxshade.testing import energyplus_models as models

OUT = Path(__file__).resolve().parent / "out"
L_CANOPY = [(1.2, 0, 2.4), (4.8, 0, 2.4), (4.8, -2.0, 2.4), (4.0, -2.0, 2.4), (4.0, -0.8, 2.4),
            (1.2, -0.8, 2.4)]  # seen from above: an L, counter-clockwise, facing up
L_PIECES = [[(1.2, 0, 2.4), (4.8, 0, 2.4), (4.8, -0.8, 2.4), (1.2, -0.8, 2.4)],
            [(4.0, -0.8, 2.4), (4.8, -0.8, 2.4), (4.8, -2.0, 2.4), (4.0, -2.0, 2.4)]]


def _shade(name: str, ring) -> str:
    pts = ",\n  ".join(", ".join(f"{c:.10g}" for c in p) for p in ring)
    return f"Shading:Site:Detailed, {name}, , {len(ring)},\n  {pts};"


def _with_shading(text: str, method: str) -> str:
    return text.replace("ShadowCalculation, PolygonClipping,", f"ShadowCalculation, {method},")


def _run(tmp: Path, name: str, text: str) -> ep.Run:
    (tmp / f"{name}.idf").write_text(text)
    return ep.run_energyplus(tmp / f"{name}.idf", tmp / name)


def _at_suns(run: ep.Run, scene) -> tuple[list[tuple[str, np.ndarray, np.ndarray]], int, float]:
    """(name, jaxshade, EnergyPlus) per reported surface, the suns, jaxshade's seconds."""
    _, dirs, alt = ep.sun_of_run(run.sql)
    _, reported = ep.series(run.sql, "Surface Outside Face Sunlit Fraction")
    up = alt > 0
    payload = study_scene(scene)
    t0 = time.perf_counter()
    fr = chunk_fractions(payload, dirs[up], 0)
    seconds = time.perf_counter() - t0
    rows = [(o.name, fr[i], reported[o.name.upper()][up]) for i, o in enumerate(scene.objects)
            if o.name.upper() in reported]
    return rows, int(up.sum()), seconds


def part_a(tmp: Path, period, per_hour: int) -> list[str]:
    lines = ["## (a) Fractions at EnergyPlus's suns (every caster convex)", "",
             "| model | suns | surface-sun pairs | max abs diff | ≤ 1e-5 | ≤ 1e-4 | > 1e-2 | "
             "EnergyPlus run s, PolygonClipping / Scheduled | jaxshade clipper s |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for model, scale in (("world", 1.0), ("two_zones", 1.0), ("two_zones", 10.0)):
        text = models.MODELS[f"{model}.idf"](scale, per_hour=per_hour, period=period)
        name = f"{model}-x{scale:g}"
        run = _run(tmp, name, text)
        sched = _run(tmp, name + "-sched", _with_shading(text, "Scheduled"))
        rows, suns, js_s = _at_suns(run, import_idf(tmp / f"{name}.idf"))
        diff = np.concatenate([np.abs(a - b) for _, a, b in rows])
        lines.append(f"| {name} | {suns} | {diff.size} | {diff.max():.2e} | "
                     f"{(diff <= 1e-5).mean():.2%} | {(diff <= 1e-4).mean():.2%} | "
                     f"{int((diff > 1e-2).sum())} | {run.seconds:.2f} / {sched.seconds:.2f} | "
                     f"{js_s:.3f} |")
    return lines


def part_b(tmp: Path, period, per_hour: int) -> list[str]:
    model = ep.without_shading_settings(models.world(1.0, per_hour=per_hour, period=period))
    run, rows = ep.handover_round_trip(tmp / "handover", model, per_hour, *period)
    worst, n = ep.file_against_reported(
        run, rows, ["ROOM-S", "ROOM-E", "ROOM-N", "ROOM-W", "ROOM-ROOF", "ROOM-S-WIN"])
    return ["## (b) The Scheduled hand-over, applied by EnergyPlus", "",
            f"{n} surface-timestep pairs with EnergyPlus's sun up: max |EnergyPlus − file| = "
            f"{worst:.2e} ({per_hour} timesteps per hour)."]


def part_c_concave(tmp: Path, period, per_hour: int) -> list[str]:
    out = {}
    for label, extra in (("L", _shade("CANOPY", L_CANOPY)),
                         ("split", "\n".join(_shade(f"CANOPY-{i}", r)
                                             for i, r in enumerate(L_PIECES)))):
        text = models.world(1.0, per_hour=per_hour, period=period, extra=extra, overhang=False)
        run = _run(tmp, f"concave-{label}", text)
        rows, suns, _ = _at_suns(run, import_idf(tmp / f"concave-{label}.idf"))
        out[label] = {name: (a, b) for name, a, b in rows}
        warned = "non-convex" in run.errors().lower() or "nonconvex" in run.errors().lower()
        out[label + "-warned"] = warned
    w = "ROOM-S-WIN"
    eplus = out["L"][w][1] - out["split"][w][1]
    ours = out["L"][w][0] - out["split"][w][0]
    return ["## (c) A concave canopy: EnergyPlus's L against its split into two rectangles", "",
            f"{len(eplus)} suns; EnergyPlus warned about a non-convex caster: "
            f"{out['L-warned']}.", "",
            "| | window sunlit fraction, L − split: max | mean |", "|---|---:|---:|",
            f"| EnergyPlus | {eplus.max():.3f} | {eplus.mean():.3f} |",
            f"| jaxshade | {np.abs(ours).max():.1e} | {np.abs(ours).mean():.1e} |"]


def _oracle_fraction(scene, name: str, direction: np.ndarray, n: int, seed: int = 0) -> float:
    """The lit fraction of surface ``name`` by the independent ray caster
    (:mod:`jaxshade.testing.visibility_oracle`) at ``n`` random points: a Monte Carlo estimate,
    standard error ≤ 0.5 / √n."""
    from jaxshade.testing.visibility_oracle import blocked, flats, sample_on

    fls = flats(scene)
    i = [o.name for o in scene.objects].index(name)
    if float(fls[i].n @ direction) >= 0:  # the sun behind the surface
        return 0.0
    x = sample_on(fls[i], n, np.random.default_rng(seed))
    blk, _ = blocked(fls, x, i, direction=direction)
    return float(1.0 - blk.mean())


def part_c_floating(tmp: Path, per_hour: int, samples: int = 200_000) -> list[str]:
    block = models.zone_box("FLOAT", models.box_faces(8, -3, 0.5, 3, 3, 3),
                            ("UpperLeftCorner", "Counterclockwise"), 1.0, floor_bc="Adiabatic")
    text = models.world(1.0, per_hour=per_hour, period=((12, 21), (12, 21)),
                        extra="Zone, FLOAT;\n" + block)
    run = _run(tmp, "floating", text)
    surfaces = energyplus_surfaces(tmp / "floating.idf")
    scene = surfaces_scene(surfaces, "floating")
    rows, suns, _ = _at_suns(run, scene)
    _, dirs, alt = ep.sun_of_run(run.sql)
    dirs = dirs[alt > 0]
    lines = ["## (c) A block 0.5 m up on an adiabatic floor (December 21)", "",
             f"{suns} suns. Where EnergyPlus and jaxshade differ by more than 1e-5, at the sun "
             f"of the largest difference: the ray-casting oracle ({samples:,} random points, "
             "standard error ≤ 0.5/√n), and jaxshade with EnergyPlus's casters only (the "
             "block's outdoor walls and roof that face away from the sun):", "",
             "| surface | max abs diff | EnergyPlus | jaxshade | oracle | jaxshade, "
             "EnergyPlus's casters |", "|---|---:|---:|---:|---:|---:|"]
    for name, a, b in rows:
        k = int(np.argmax(np.abs(a - b)))
        if not name.startswith("ROOM") or abs(a[k] - b[k]) <= 1e-5:
            continue
        d = dirs[k]
        averted = [s for s in surfaces if not s.name.startswith("FLOAT") or (
            s.name != "FLOAT-FLOOR" and float(models_normal(s.ring) @ d) > 0)]
        alone = surfaces_scene(averted, "eplus-casters")
        j = [o.name for o in alone.objects].index(name)
        fr = chunk_fractions(study_scene(alone), d[None], 0)[j, 0]
        lines.append(f"| {name} | {abs(a[k] - b[k]):.2e} | {b[k]:.5f} | {a[k]:.5f} | "
                     f"{_oracle_fraction(scene, name, d, samples):.5f} | {fr:.5f} |")
    return lines


def part_d(tmp: Path) -> list[str]:
    lines = ["## (d) Imported world vertices against EnergyPlus's (models ×10,000)", "",
             "| model | surfaces | max vertex error, m at 1:1 |", "|---|---:|---:|"]
    for model in ("two_zones", "world"):
        text = models.MODELS[f"{model}.idf"](1e4, per_hour=1)
        (tmp / f"{model}-big.idf").write_text(text)
        run = ep.run_energyplus(tmp / f"{model}-big.idf", tmp / f"{model}-big")
        reported = ep.eio_vertices(run.eio)
        got = energyplus_surfaces(tmp / f"{model}-big.idf")
        worst = max(float(np.abs(s.ring - reported[s.name.upper()]).max()) for s in got)
        lines.append(f"| {model} | {len(got)} | {worst / 1e4:.1e} |")
    return lines


def part_e(tmp: Path) -> list[str]:
    """Which instant EnergyPlus's reported sun belongs to: its altitude against pvlib's
    (geometric, no refraction) at the start, middle and end of each timestep, sun above 5°."""
    import pandas as pd
    import pvlib

    lat, lon, tz = ep.GOLDEN
    lines = ["## (e) The instant of a timestep's sun (June 21)", "",
             "| timesteps per hour | max abs altitude diff, end | middle | start |",
             "|---:|---:|---:|---:|"]
    for per_hour in (1, 6):
        run = _run(tmp, f"sun-{per_hour}", models.world(1.0, per_hour=per_hour))
        labels, _, alt = ep.sun_of_run(run.sql)
        ends = pd.DatetimeIndex([pd.Timestamp(2025, m, d, tz="-07:00")
                                 + pd.Timedelta(minutes=60 * h + mi) for m, d, h, mi in labels])
        step = pd.Timedelta(minutes=60 // per_hour)
        up = alt > 5
        cells = []
        for back in (0, 0.5, 1.0):
            pos = pvlib.solarposition.get_solarposition(ends - back * step, lat, lon)
            cells.append(np.abs(90 - pos["zenith"].to_numpy() - alt)[up].max())
        lines.append(f"| {per_hour} | " + " | ".join(f"{c:.2f}°" for c in cells) + " |")
    return lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--timesteps", type=int, default=6, help="EnergyPlus timesteps per hour")
    ap.add_argument("--year", action="store_true", help="Jan 1 - Dec 31 for (a) and (b)")
    ap.add_argument("--quick", action="store_true", help="hourly")
    a = ap.parse_args()
    per_hour = 1 if a.quick else a.timesteps
    period = ((1, 1), (12, 31)) if a.year else ((6, 21), (6, 21))
    if ep.energyplus_binary() is None:
        raise SystemExit("EnergyPlus is not installed: pip install 'jaxshade[energyplus]'")
    with tempfile.TemporaryDirectory(prefix="eplus-side-") as t:
        tmp = Path(t)
        report = [f"# jaxshade beside EnergyPlus ({per_hour} timesteps per hour, "
                  f"{'the year' if a.year else 'June 21'}; Golden, CO)", ""]
        for part in (lambda: part_a(tmp, period, per_hour), lambda: part_b(tmp, period, per_hour),
                     lambda: part_c_concave(tmp, ((6, 21), (6, 21)), per_hour),
                     lambda: part_c_floating(tmp, per_hour), lambda: part_d(tmp),
                     lambda: part_e(tmp)):
            report += [*part(), ""]
            print("\n".join(report[-2:]), flush=True)
    text = "\n".join(report)
    print(text)
    OUT.mkdir(exist_ok=True)
    (OUT / f"energyplus_side_by_side{'_year' if a.year else ''}.md").write_text(text + "\n")


if __name__ == "__main__":
    main()
