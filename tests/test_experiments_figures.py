"""Smoke tests of experiments/paper_figures.py and experiments/bump_timing.py (``--quick``).

The fast tests skip the JAX renders (each render compiles for several seconds on the shared
CPU): ``paper_figures --quick --vector-only`` and ``bump_timing --quick --no-renderer``. The
full ``--quick`` runs, with halftone renders and the full ``Renderer`` timing, are ``long``.
"""

from __future__ import annotations

import csv
import math
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
EXP = ROOT / "experiments"


def run_script(name: str, *args: str) -> str:
    proc = subprocess.run(
        [sys.executable, str(EXP / name), *args],
        capture_output=True, text=True, cwd=ROOT, timeout=600,
    )  # fmt: skip
    assert proc.returncode == 0, f"{name} {args} failed:\n{proc.stdout}\n{proc.stderr}"
    return proc.stdout


def read_csv(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def check_site_areas(out: Path) -> None:
    """Area bookkeeping of the lit-area table (4-building generated site, one sun)."""
    objs = read_csv(out / "site_lit_areas_by_object.csv")
    assert len(objs) == 5  # ground + 4 buildings, one light
    for o in objs:
        area, lit, shadow = float(o["area"]), float(o["lit"]), float(o["shadow"])
        cast, away = float(o["cast"]), float(o["away"])
        assert 0.0 <= lit <= area * (1 + 1e-9)
        assert math.isclose(area, lit + shadow, rel_tol=1e-5, abs_tol=1e-6)
        assert math.isclose(shadow, cast + away, rel_tol=1e-5, abs_tol=1e-6)
    ground = next(o for o in objs if o["object"] == "ground")
    # site_scene(4): a 2×2 grid of 10-unit lots plus a 10-unit margin each side -> 40 × 40
    assert math.isclose(float(ground["area"]), 1600.0, rel_tol=1e-9)
    # the ground faces the sun (no "turned away" part) and the buildings do shade it
    assert float(ground["away"]) == 0.0
    assert float(ground["cast"]) > 0.0
    # each building has faces turned away from the sun
    assert all(float(o["away"]) > 0.0 for o in objs if o["object"] != "ground")


def check_timing(out: Path, halftone: bool) -> None:
    rows = read_csv(out / "paper_figures_timing.csv")
    names = [r["figure"] for r in rows]
    assert names == [
        "fig6_two-lights", "fig7_three-lights", "fig7_four-lights",
        "fig8_site shadows (once)", "fig8_site_view1", "fig8_site_view2",
    ]  # fmt: skip
    for r in rows:
        assert float(r["topology_s"]) > 0.0
    for r in rows[4:]:
        # LIT fragments do not depend on the camera: each view's lit areas equal the one
        # shadow computation's
        assert float(r["lit_area_diff"]) <= 1e-12
        assert float(r["camera_hsr_s"]) > 0.0
        assert (float(r["render_s"]) > 0.0) == halftone
    for r in rows:
        stem = r["figure"]
        if r["svg"] == "ok":
            root = ET.parse(out / f"{stem}.svg").getroot()
            lines = root.findall(".//{http://www.w3.org/2000/svg}line")
            assert len(lines) > 10, stem
        elif r["svg"] != "-":
            # a failed drawing is reported, not written
            assert "Error" in r["svg"] and not (out / f"{stem}.svg").exists()
    assert (out / "paper_figures_sheet.png").stat().st_size > 0
    assert (out / "paper_figures_site.png").stat().st_size > 0
    md = (out / "paper_figures_timing.md").read_text()
    assert "Site lit areas" in md and "| ground | 0 | 1600.00 |" in md


def test_paper_figures_quick_vector_only(tmp_path):
    stdout = run_script("paper_figures.py", "--quick", "--vector-only", "--out", str(tmp_path))
    assert "shadow computation once" in stdout
    check_timing(tmp_path, halftone=False)
    check_site_areas(tmp_path)
    assert not list(tmp_path.glob("fig*.png"))  # no halftone previews


@pytest.mark.long
def test_paper_figures_quick_with_renders(tmp_path):
    from jaxshade.io.images import read_png

    run_script("paper_figures.py", "--quick", "--out", str(tmp_path))
    check_timing(tmp_path, halftone=True)
    check_site_areas(tmp_path)
    for stem in ("fig6_two-lights", "fig7_three-lights", "fig7_four-lights",
                 "fig8_site_view1", "fig8_site_view2"):  # fmt: skip
        img, channels, _ = read_png(tmp_path / f"{stem}.png")
        assert img.shape == (48, 48, 3) and channels == 3
        assert img.max() > 0.2  # lit surfaces, not a black frame


def check_bump_tables(out: Path, renderer: bool, sizes: tuple[int, ...]) -> None:
    rows = read_csv(out / "bump_timing.csv")
    variants = ["phong", "texture_rgb", "texture_gray", "bump", "bump_elementwise"]
    if renderer:
        variants += ["renderer_bump", "renderer_no_bump"]
    got = {(int(r["pixels"]), r["variant"], r["mode"]) for r in rows}
    want = {(n, v, m) for n in sizes for v in variants for m in ("forward", "gradient")}
    assert got == want
    for r in rows:
        t = float(r["seconds"])
        assert math.isfinite(t) and t > 0.0
    md = (out / "bump_timing.md").read_text()
    assert "bump/Phong" in md and "Blinn 1978" in md
    assert (out / "bump_timing.png").stat().st_size > 0


def test_bump_timing_quick_no_renderer(tmp_path):
    stdout = run_script("bump_timing.py", "--quick", "--no-renderer", "--out", str(tmp_path))
    check_bump_tables(tmp_path, renderer=False, sizes=(24,))
    # the micro-benchmark's Phong mirrors jaxshade.rendering.shading.shade_light
    line = next(s for s in stdout.splitlines() if "shade_light, max |diff|" in s)
    assert float(line.rsplit("=", 1)[1]) < 1e-12
    # the candidate lookup gives jaxshade.rendering.bump.lookup's F, Fu, Fv
    line = next(s for s in stdout.splitlines() if "lookup_elementwise vs" in s)
    assert float(line.rsplit("=", 1)[1]) < 1e-9


@pytest.mark.long
def test_bump_timing_quick_with_renderer(tmp_path):
    run_script("bump_timing.py", "--quick", "--out", str(tmp_path))
    check_bump_tables(tmp_path, renderer=True, sizes=(24,))
