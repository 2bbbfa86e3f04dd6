"""Can jaxshade re-create Atherton–Weiler–Greenberg's Figures 6–8, and does a second view of
a shadowed site really cost no shadow work?

Question
    1. Figures 6–7 ("Shadowed image displays with two / three and four distinct light
       sources"): render ``data/two-lights.json``, ``three-lights.json`` and
       ``four-lights.json`` as halftone images (8-bit previews) and hidden-line vector
       drawings (SVG, shadow boundaries dashed, one colour per light), plus a contact sheet.
    2. Figure 8 ("Visual examination of a simulated shadowed site from two observer
       positions"): the shadows are camera independent, so they are computed once and two
       views are made from them. How long does the shadow computation take, and how long does
       each view's camera part take? ``compute_topology`` recomputes the shadows every call (it
       has no way to take precomputed ones, see ``jaxshade/topology/_build.py``), so per view
       we time the full ``compute_topology`` and the camera hidden-surface removal alone (the
       same scene with no lights); the shadow part is timed once with ``compute_shadows``.
       We also check that each view's LIT fragments give the same lit areas as the one shadow
       computation (they must: LIT fragments do not depend on the camera).
    3. Object-space shadows serve analysis: the lit-area table of the site (area, lit area,
       shadow area per object, split into faces turned away from the sun and cast shadow).

Command
    .venv/bin/python experiments/paper_figures.py [--quick] [--repeat 3] [--out DIR]

    ``--vector-only`` skips the halftone renders (and their compile time): SVGs, timing and
    areas only. Writes to DIR (default experiments/out/): fig6_two-lights.{png,svg},
    fig7_three-lights.{png,svg}, fig7_four-lights.{png,svg}, fig8_site_view{1,2}.{png,svg},
    paper_figures_sheet.png (Figures 6–7), paper_figures_site.png (Figure 8),
    paper_figures_timing.{md,csv}, site_lit_areas.csv (per polygon),
    site_lit_areas_by_object.csv. ``--quick`` renders at 48², uses a 4-building generated site
    and repeats once (the smoke test).

Last result (2026-12-14; jax 0.10.2, numpy 2.4.6, shapely 2.2.0 / GEOS 3.14.1, float64; CPU
x86_64, 2 cores shared with other jobs, load average ≈ 14, so absolute times are inflated;
``--repeat 5``, interleaved medians). Tables: experiments/README_figures.md.
    site.json (721 polygons, one sun): compute_shadows 4.44 s once; per view compute_topology
    9.80 / 10.69 s, of which camera hidden-surface removal alone 5.25 / 6.79 s; so each view
    re-does ≈ the whole shadow computation, which a reusable-shadows entry point would save.
    Lit areas of each view's LIT fragments equal the one shadow computation's exactly (diff 0).
    Ground 6400 units², 61.8 % in cast shadow; all 37 objects 65.2 % in shadow. SVG:
    two-lights ok; three-lights, four-lights and both site views fail in hidden_line_svg
    (TopologyError "share no plane", two distinct planes labelling one line), so their sheet
    panels show unclassified fragment outlines instead.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import pathlib
import platform
import statistics
import time

import jax

jax.config.update("jax_enable_x64", True)

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import shapely  # noqa: E402

from jaxshade import Renderer  # noqa: E402
from jaxshade.io.images import write_preview  # noqa: E402
from jaxshade.reference.camera import pinhole_frame, project  # noqa: E402
from jaxshade.reference.svg import SHADOW_COLOURS, classify_segments, hidden_line_svg  # noqa: E402
from jaxshade.scene.document import load_scene  # noqa: E402
from jaxshade.scene.generators import look_at_bounds, site_scene  # noqa: E402
from jaxshade.scene.model import DirectionalLight, Scene, polygon_plane  # noqa: E402
from jaxshade.topology import compute_shadows, compute_topology, lit_areas, polygon_areas  # noqa: E402
from jaxshade.topology.types import VISIBLE, VISLIT, Topology, TopologyError  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parent.parent
OUT = pathlib.Path(__file__).resolve().parent / "out"
LIGHT_SCENES = (("fig6", "two-lights"), ("fig7", "three-lights"), ("fig7", "four-lights"))
# the second observer: from the other side of the site, lower (Figure 8 shows two positions)
SECOND_VIEW_FROM = (-1.0, -0.45, 0.75)


def timed(fn, repeat: int):
    """(result of the last call, median wall seconds over ``repeat`` calls)."""
    times, out = [], None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return out, statistics.median(times)


def resized(scene: Scene, size: int | None) -> Scene:
    """``scene`` with a size × size camera (same view), or unchanged when ``size`` is None."""
    if size is None:
        return scene
    return scene.with_size(size)


def render(scene: Scene, topo: Topology, halftone: bool = True):
    """(image (H, W, 3) linear, seconds for build + compile + first render, seconds for a
    second render) of ``scene`` with the precomputed ``topo``; (None, nan, nan) without
    ``halftone`` (vector display only)."""
    if not halftone:
        return None, float("nan"), float("nan")
    t = time.perf_counter()
    r = Renderer(scene, topo)
    img = r(r.params0).block_until_ready()
    first = time.perf_counter() - t
    t = time.perf_counter()
    img = r(r.params0).block_until_ready()
    return np.asarray(img), first, time.perf_counter() - t


def write_views(out: pathlib.Path, stem: str, scene: Scene, topo: Topology, img):
    """8-bit preview PNG (when ``img`` is not None) and hidden-line SVG of one view.

    Returns (segments for the contact sheet, error message or ""). When ``hidden_line_svg``
    raises :class:`TopologyError` no SVG is written (a stale one is removed), the error is
    returned, and the sheet gets :func:`fragment_outlines` instead, labelled as such.
    """
    if img is not None:
        write_preview(out / f"{stem}.png", img)
    svg = out / f"{stem}.svg"
    try:
        svg.write_text(hidden_line_svg(scene, topo), encoding="utf-8")
        return classify_segments(scene, topo), ""
    except TopologyError as e:
        svg.unlink(missing_ok=True)
        return fragment_outlines(scene, topo), f"{type(e).__name__}: {e}"


def fragment_outlines(scene: Scene, topo: Topology) -> dict:
    """A stand-in drawing: every edge of the VISIBLE fragments (black) and of each light's
    VISLIT fragments (dashed, the light's colour), unclassified, in image coordinates."""
    frame = pinhole_frame(scene.camera)
    edges, shadows = [], {}
    for f in range(topo.n_fragments):
        kind = int(topo.frag_kind[f])
        if kind not in (VISIBLE, VISLIT):
            continue
        for ring in topo.rings_of(f):
            xy = project(frame, topo.vertex_xyz[ring])
            nxt = np.roll(xy, -1, axis=0)
            segs = [(*a, *b, int(topo.frag_polygon[f])) for a, b in zip(xy, nxt, strict=True)]
            if kind == VISIBLE:
                edges += segs
            else:
                shadows.setdefault(int(topo.frag_light[f]), []).extend(segs)
    return {"edges": edges, "silhouettes": [], "shadows": shadows}


def draw_lines(ax, segments, width: int, height: int, lw: float = 0.6) -> None:
    """The hidden-line drawing on a matplotlib axis, in image coordinates (y down)."""

    def plot(segs, **kw):
        for x1, y1, x2, y2, _ in segs:
            ax.plot([x1, x2], [y1, y2], **kw)

    plot(segments["edges"], color="black", lw=lw)
    plot(segments["silhouettes"], color="#555555", lw=lw)
    for k, segs in segments["shadows"].items():
        plot(segs, color=SHADOW_COLOURS[k % len(SHADOW_COLOURS)], lw=lw, ls=(0, (3, 2)))
    ax.set_xlim(0, width)
    ax.set_ylim(height, 0)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])


def line_title(err: str) -> str:
    if not err:
        return "hidden-line drawing, shadows dashed"
    return "hidden_line_svg failed; fragment outlines shown"


def show_image(ax, img, title: str) -> None:
    ax.set_title(title, fontsize=8)
    ax.set_xticks([])
    ax.set_yticks([])
    if img is None:
        ax.text(0.5, 0.5, "halftone skipped\n(--vector-only)", ha="center", va="center",
                fontsize=8, transform=ax.transAxes)
        return
    ax.imshow(np.clip(img, 0, 1) ** (1 / 2.2), interpolation="nearest")


# ---------------------------------------------------------------------------- Figures 6–7
def figures_lights(out: pathlib.Path, size: int | None, repeat: int, halftone: bool = True):
    rows, panels = [], []
    for fig, name in LIGHT_SCENES:
        scene = resized(load_scene(ROOT / "data" / f"{name}.json"), size)
        topo, t_topo = timed(lambda s=scene: compute_topology(s), repeat)
        img, t_first, t_render = render(scene, topo, halftone)
        stem = f"{fig}_{name}"
        segs, err = write_views(out, stem, scene, topo, img)
        rows.append({
            "figure": stem, "polygons": len(scene.flat_polygons()), "lights": len(scene.lights),
            "fragments": topo.n_fragments, "topology_s": t_topo, "first_render_s": t_first,
            "render_s": t_render, "pixels": f"{scene.camera.width}x{scene.camera.height}",
            "svg": err or "ok",
        })  # fmt: skip
        panels.append((scene, img, segs, err, f"{stem}: {len(scene.lights)} lights"))
    fig_, axes = plt.subplots(2, len(panels), figsize=(3.2 * len(panels), 6.6))
    for j, (scene, img, segs, err, title) in enumerate(panels):
        show_image(axes[0, j], img, title)
        draw_lines(axes[1, j], segs, scene.camera.width, scene.camera.height)
        axes[1, j].set_title(line_title(err), fontsize=7)
    fig_.suptitle("Atherton et al. Figures 6–7: shadows from two, three and four lights")
    fig_.tight_layout()
    fig_.savefig(out / "paper_figures_sheet.png", dpi=130)
    plt.close(fig_)
    return rows


# ---------------------------------------------------------------------------- Figure 8
def second_camera(scene: Scene):
    lo, hi = scene.bounding_box()
    cam = scene.camera
    return look_at_bounds(
        lo, hi, view_from=SECOND_VIEW_FROM, fov_y_deg=cam.fov_y_deg, width=cam.width,
        height=cam.height,
    )  # fmt: skip


def figure_site(scene: Scene, out: pathlib.Path, repeat: int, halftone: bool = True):
    """Two views from one shadow computation; returns timing rows and the area analysis."""
    views = [dataclasses.replace(scene, camera=c) for c in (scene.camera, second_camera(scene))]
    # the camera part alone: hidden-surface removal with no lights (no shadow work)
    jobs = {"shadows": lambda: compute_shadows(scene)}
    for v, view in enumerate(views, start=1):
        jobs[("full", v)] = lambda s=view: compute_topology(s)
        # the view from the one shadow computation (this round's "shadows" result)
        jobs[("view", v)] = lambda s=view: compute_topology(s, shadows=results["shadows"])
        jobs[("hsr", v)] = lambda s=dataclasses.replace(view, lights=()): compute_topology(s)
    # interleaved rounds, so that every median sees the same load on the shared CPU
    results, times = {}, {k: [] for k in jobs}
    for _ in range(repeat):
        for k, job in jobs.items():
            t = time.perf_counter()
            results[k] = job()
            times[k].append(time.perf_counter() - t)
    med = {k: statistics.median(v) for k, v in times.items()}
    shadows, t_shadows = results["shadows"], med["shadows"]
    lit0 = lit_areas(scene, shadows)
    rows = [{"figure": "fig8_site shadows (once)", "polygons": len(scene.flat_polygons()),
             "lights": len(scene.lights), "fragments": shadows.n_fragments,
             "topology_s": t_shadows, "camera_hsr_s": float("nan"),
             "view_s": float("nan"),
             "first_render_s": float("nan"), "render_s": float("nan"),
             "pixels": "-", "svg": "-", "lit_area_diff": 0.0}]  # fmt: skip
    panels = []
    for v, view in enumerate(views, start=1):
        cam = view.camera
        topo, t_full, t_hsr = results[("full", v)], med[("full", v)], med[("hsr", v)]
        diff = float(np.max(np.abs(lit_areas(view, topo) - lit0), initial=0.0))
        img, t_first, t_render = render(view, topo, halftone)
        stem = f"fig8_site_view{v}"
        segs, err = write_views(out, stem, view, topo, img)
        rows.append({
            "figure": stem, "polygons": len(scene.flat_polygons()), "lights": len(scene.lights),
            "fragments": topo.n_fragments, "topology_s": t_full, "camera_hsr_s": t_hsr,
            "view_s": med[("view", v)],
            "first_render_s": t_first, "render_s": t_render,
            "pixels": f"{cam.width}x{cam.height}", "svg": err or "ok", "lit_area_diff": diff,
        })  # fmt: skip
        panels.append((view, img, segs, err, f"observer {v}"))
    fig_, axes = plt.subplots(2, 2, figsize=(6.6, 6.6))
    for j, (view, img, segs, err, title) in enumerate(panels):
        show_image(axes[0, j], img, title)
        draw_lines(axes[1, j], segs, view.camera.width, view.camera.height, lw=0.3)
        axes[1, j].set_title(line_title(err), fontsize=7)
    fig_.suptitle("Figure 8: simulated site from two observers, one shadow computation",
                  fontsize=9)
    fig_.tight_layout()
    fig_.savefig(out / "paper_figures_site.png", dpi=130)
    plt.close(fig_)
    return rows, {"lit": lit0}


def site_areas(scene: Scene, lit: np.ndarray, out: pathlib.Path) -> list[dict]:
    """Per polygon and per object: area, lit area, shadow area = area − lit (units²).

    Shadow area is split into ``away``: faces turned away from the light (one-sided polygons
    get no light on their back; "attached" shadow) and ``cast``: the part of faces turned
    toward the light that another polygon blocks.
    """
    area = polygon_areas(scene)
    flat = scene.flat_polygons()
    per_poly, per_obj = [], {}
    for g, (oi, pi, poly, _mat) in enumerate(flat):
        n, _ = polygon_plane(poly)
        for k, light in enumerate(scene.lights):
            if isinstance(light, DirectionalLight):
                facing = float(n @ -np.asarray(light.direction)) > 0
            else:
                facing = float(n @ (np.asarray(light.position) - poly.vertices.mean(0))) > 0
            shadow = area[g] - lit[g, k]
            rec = {"object": scene.objects[oi].name, "polygon": pi, "index": g, "light": k,
                   "area": area[g], "lit": lit[g, k], "shadow": shadow,
                   "cast": shadow if facing else 0.0, "away": 0.0 if facing else shadow}
            per_poly.append(rec)
            o = per_obj.setdefault((rec["object"], k), {"object": rec["object"], "light": k,
                                                        "area": 0.0, "lit": 0.0, "shadow": 0.0,
                                                        "cast": 0.0, "away": 0.0})
            for key in ("area", "lit", "shadow", "cast", "away"):
                o[key] += rec[key]
    write_csv(out / "site_lit_areas.csv", per_poly)
    objs = list(per_obj.values())
    write_csv(out / "site_lit_areas_by_object.csv", objs)
    return objs


# ---------------------------------------------------------------------------- output
def write_csv(path: pathlib.Path, rows: list[dict]) -> None:
    with open(path, "w", newline="") as f:
        names = list(dict.fromkeys(k for r in rows for k in r))  # union, first-seen order
        w = csv.DictWriter(f, fieldnames=names, restval="")
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})


def fmt(x, nd=3) -> str:
    return "–" if isinstance(x, float) and np.isnan(x) else f"{x:.{nd}f}"


def timing_markdown(rows: list[dict]) -> str:
    lines = [
        "| figure | polygons | lights | fragments | topology s | view from the shadows s | "
        "camera HSR alone s | build+compile+render s | render s | pixels | "
        "lit-area diff vs shadows | SVG |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- | ---: | --- |",
    ]
    for r in rows:
        diff = f"{r['lit_area_diff']:.3g}" if "lit_area_diff" in r else "–"
        lines.append(
            f"| {r['figure']} | {r['polygons']} | {r['lights']} | {r['fragments']} | "
            f"{fmt(r['topology_s'])} | {fmt(r.get('view_s', float('nan')))} | "
            f"{fmt(r.get('camera_hsr_s', float('nan')))} | "
            f"{fmt(r['first_render_s'], 2)} | {fmt(r['render_s'])} | {r['pixels']} | "
            f"{diff} | {'ok' if r['svg'] in ('ok', '-') else 'failed (see below)'} |"
        )
    for r in rows:
        if r["svg"] not in ("ok", "-"):
            lines.append(f"\n{r['figure']}: {r['svg']}")
    return "\n".join(lines)


def area_markdown(objs: list[dict], top: int = 8) -> str:
    ground = [o for o in objs if o["object"] == "ground"]
    bld = sorted((o for o in objs if o["object"] != "ground"), key=lambda o: -o["shadow"])
    total = {k: sum(o[k] for o in objs) for k in ("area", "lit", "shadow", "cast", "away")}
    lines = [
        "| object | light | area | lit | shadow | of which cast | of which turned away | "
        "shadow % |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for o in [*ground, *bld[:top]]:
        lines.append(
            f"| {o['object']} | {o['light']} | {o['area']:.2f} | {o['lit']:.2f} | "
            f"{o['shadow']:.2f} | {o['cast']:.2f} | {o['away']:.2f} | "
            f"{100 * o['shadow'] / o['area']:.1f} |"
        )
    lines.append(
        f"| all {len(objs)} objects | | {total['area']:.2f} | {total['lit']:.2f} | "
        f"{total['shadow']:.2f} | {total['cast']:.2f} | {total['away']:.2f} | "
        f"{100 * total['shadow'] / total['area']:.1f} |"
    )
    return "\n".join(lines)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="tiny run for the smoke test")
    ap.add_argument("--repeat", type=int, default=None, help="timing repeats (median)")
    ap.add_argument("--vector-only", action="store_true",
                    help="hidden-line drawings only (the paper's vector display), no renders")
    ap.add_argument("--out", type=pathlib.Path, default=OUT)
    args = ap.parse_args(argv)
    repeat = args.repeat or (1 if args.quick else 3)
    if repeat < 1:
        raise SystemExit(f"--repeat must be >= 1, got {repeat}")
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    size = 48 if args.quick else None
    if args.quick:
        site = site_scene(4, seed=0, subdivide=1)
    else:
        site = load_scene(ROOT / "data" / "site.json")
    site = resized(site, size)

    halftone = not args.vector_only
    rows = figures_lights(out, size, repeat, halftone)
    site_rows, analysis = figure_site(site, out, repeat, halftone)
    objs = site_areas(site, analysis["lit"], out)
    all_rows = rows + site_rows
    write_csv(out / "paper_figures_timing.csv", all_rows)
    head = (
        f"jax {jax.__version__}, numpy {np.__version__}, shapely {shapely.__version__} "
        f"(GEOS {shapely.geos_version_string}), {platform.machine()}, "
        f"float64, medians of {repeat}"
    )
    md_t = timing_markdown(all_rows)
    md_a = area_markdown(objs)
    (out / "paper_figures_timing.md").write_text(
        f"{head}\n\n{md_t}\n\nSite lit areas (units²)\n\n{md_a}\n", encoding="utf-8"
    )
    print(head)
    print(md_t)
    t_sh = site_rows[0]["topology_s"]
    for r in site_rows[1:]:
        print(
            f"{r['figure']}: from scratch {r['topology_s']:.3f} s; from the one shadow "
            f"computation {r['view_s']:.3f} s (camera HSR alone {r['camera_hsr_s']:.3f} s); "
            f"lit-area diff vs the one shadow computation {r['lit_area_diff']:.3g}"
        )
    print(f"shadow computation once: {t_sh:.3f} s ({site_rows[0]['fragments']} LIT fragments)")
    print("Site lit areas (units², light 0 = the sun):")
    print(md_a)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
