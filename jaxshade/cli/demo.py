"""``jaxshade demo [--out DIR]``: the main job on the embedded demo scene, end to end.

1. exact object-space shadows from every light (computed once), the shadow-area table and the
   shadowed scene (the paper's "same 3D polygon format as the input");
2. the camera view rendered by the differentiable JAX path, checked against the independent
   reference path, plus the hidden-line SVG;
3. a hidden light recovered from a rendered target with optimistix (truth vs recovered).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from ..io.atomic import atomic_write_text
from ..io.images import write_image, write_preview
from ..reference import render_reference
from ..reference.svg import hidden_line_svg
from ..scene.document import save_scene
from ..scene.generators import demo_scene
from ..scene.model import Scene
from ..topology import compute_shadows, compute_topology, shadowed_scene
from ..topology.measure import areas_document
from .common import add_json_flag, emit_json, use_jax, verb_parser

HIDDEN_OFFSET = (0.55, -0.45, 0.35)  # scene units: where the hidden light is, from the scene's
FIT_SIZE = 128  # pixels: the recovery runs at 128² (the picture is 256²)


def add_parser(subparsers: Any) -> None:
    p = verb_parser(
        subparsers,
        __name__,
        "Renders the bundled demo scene (shadows from several lights, a "
        "bump-mapped surface), recovers a hidden light position from a rendered target, and "
        "writes the images and a short report to DIR.",
    )
    p.add_argument("--out", default="jaxshade-demo", metavar="DIR",
                   help="output folder (default ./jaxshade-demo)")
    add_json_flag(p)
    p.set_defaults(func=run)


def _say(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def _shadow_step(scene: Scene, out: Path, report: dict[str, Any]) -> dict[str, Any]:
    """[1/3] Exact shadows: the shadowed scene and the area table (json, csv)."""
    t0 = time.perf_counter()
    shadows = compute_shadows(scene)
    report["shadow_seconds"] = time.perf_counter() - t0
    save_scene(shadowed_scene(scene, shadows), out / "demo-shadowed.json")
    areas = areas_document(scene, shadows)
    atomic_write_text(out / "areas.json", json.dumps(areas, indent=1) + "\n")
    lines = ["object,index,area," + ",".join(f"lit_{k}" for k in range(len(scene.lights)))]
    for r in areas["polygons"]:
        lines.append(f"{r['object']},{r['index']},{r['area']:.9g},"
                     + ",".join(f"{a:.9g}" for a in r["lit"]))
    atomic_write_text(out / "areas.csv", "\n".join(lines) + "\n")
    return areas


def _render_step(scene: Scene, out: Path, report: dict[str, Any]) -> None:
    """[2/3] The JAX render (first call and steady state) against the reference path."""
    import jax

    from ..rendering import Renderer

    topo = compute_topology(scene)
    r = Renderer(scene, topo)
    t0 = time.perf_counter()
    img = np.asarray(r(r.params0))
    report["render_first_call_seconds"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    img = np.asarray(jax.block_until_ready(r(r.params0)))
    report["render_seconds"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    ref = render_reference(scene, topo)
    report["reference_seconds"] = time.perf_counter() - t0
    report["max_abs_jax_minus_reference"] = float(np.abs(img - ref).max())
    write_image(out / "demo.png", img)
    write_preview(out / "demo-preview.png", img)
    atomic_write_text(out / "demo.svg", hidden_line_svg(scene, topo))


def _recovery_step(scene: Scene, out: Path, report: dict[str, Any]) -> dict[str, Any]:
    """[3/3] Light 0 moved by ``HIDDEN_OFFSET`` renders the target; fit it back at 128²."""
    from ..fitting import fit, select_light_position
    from ..rendering import Renderer

    small = scene.with_size(FIT_SIZE)
    start = np.asarray(scene.lights[0].position, dtype=np.float64)
    truth = start + np.asarray(HIDDEN_OFFSET)
    rt = Renderer(small.with_light(0, position=truth))
    target = np.asarray(rt(rt.params0))
    write_image(out / "target.png", target)
    model = Renderer(small)
    t0 = time.perf_counter()
    res = fit(model, model.params0, target, select=select_light_position(0))
    report["fit_seconds"] = time.perf_counter() - t0
    got = np.asarray(res.params.lights[0].position)
    write_image(out / "recovered.png", np.asarray(res.model.image(res.params)))
    err = float(np.linalg.norm(got - truth))
    report["recovery"] = {
        "light": 0,
        "truth": truth.tolist(),
        "start": start.tolist(),
        "recovered": got.tolist(),
        "error": err,
        "error_over_diagonal": err / scene.diagonal,
        "iterations": int(res.iterations),
        "topology_updates": int(res.topology_updates),
        "loss": float(res.loss),
        "seconds": report["fit_seconds"],
        "compile_seconds": float(res.compile_seconds),
    }
    return report["recovery"]


def _report_lines(scene: Scene, areas: dict[str, Any], report: dict[str, Any]) -> list[str]:
    """``report.md``: what was computed, how long it took and how well the light came back."""
    rec = report["recovery"]
    truth, start, got = (np.asarray(rec[k]) for k in ("truth", "start", "recovered"))
    err = rec["error"]
    lit_total = np.sum([r["lit"] for r in areas["polygons"]], axis=0)
    return [
        "# jaxshade demo",
        "",
        f"Scene `{scene.name}`: {len(scene.flat_polygons())} polygons, "
        f"{len(scene.lights)} lights, {FIT_SIZE}x{FIT_SIZE} fit / "
        f"{scene.camera.width}x{scene.camera.height} picture.",
        "",
        f"- shadows (all lights, object space): {report['shadow_seconds']:.3f} s; lit area "
        "per light: " + ", ".join(f"{a:.4f}" for a in lit_total) + " (areas.csv)",
        f"- JAX render: {report['render_seconds'] * 1e3:.1f} ms after a first call of "
        f"{report['render_first_call_seconds']:.1f} s (compilation); reference path "
        f"{report['reference_seconds']:.2f} s; max |JAX - reference| = "
        f"{report['max_abs_jax_minus_reference']:.2e}",
        f"- hidden light: truth {np.round(truth, 6).tolist()}, start "
        f"{np.round(start, 6).tolist()}, recovered {np.round(got, 9).tolist()}",
        f"  error {err:.2e} ({err / scene.diagonal:.1e} of the scene diagonal), "
        f"{rec['iterations']} iterations, {rec['topology_updates']} topology updates, "
        f"{report['fit_seconds']:.1f} s of which {rec['compile_seconds']:.1f} s compilation",
        "",
        "Files: demo.png (16-bit linear), demo-preview.png (8-bit, gamma 2.2), demo.svg "
        "(hidden-line drawing), demo-shadowed.json (the shadowed scene), areas.csv / "
        "areas.json, target.png, recovered.png.",
    ]


def run(args: argparse.Namespace) -> int:
    use_jax(args)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    scene = demo_scene()
    report: dict[str, Any] = {"scene": scene.name, "out": str(out)}
    _say("[1/3] exact shadows in object space ...")
    areas = _shadow_step(scene, out, report)
    _say("[2/3] rendering (JAX, checked against the reference path) ...")
    _render_step(scene, out, report)
    _say("[3/3] recovering a hidden light from a rendered target ...")
    _recovery_step(scene, out, report)
    md = _report_lines(scene, areas, report)
    atomic_write_text(out / "report.md", "\n".join(md) + "\n")
    atomic_write_text(out / "report.json", json.dumps(report, indent=1) + "\n")
    if args.json:
        emit_json(report)
    else:
        print("\n".join(md[2:]))
        print(f"\nwrote {out}/ (demo.png, demo.svg, report.md, ...)")
    return 0
