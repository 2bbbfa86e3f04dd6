"""The rendering benchmarks (``experiments/bench_render.py``, ``experiments/speed_vs_error.py``).

Fast tests check the scripts' own numerics (error metrics, the light-0 selector, the table)
against values worked out by hand. The smoke tests run each script's ``--quick`` mode in process
and check what it writes; they compile several renderers (~1 min on 2 shared cores), so they are
``long``: ``pytest tests/test_experiments_render.py -m long``.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import bench_render  # experiments/ is on pytest's pythonpath (pyproject.toml)
import jax.numpy as jnp
import numpy as np
import pytest
import speed_vs_error


def test_image_errors_by_hand():
    ref = np.zeros((2, 2, 3))
    img = ref.copy()
    img[0, 0, 0] = 0.1  # one value off by 0.1 among 12
    e = speed_vs_error.image_errors(img, ref)
    assert e["img_max_abs"] == pytest.approx(0.1)
    assert e["img_mean_abs"] == pytest.approx(0.1 / 12)
    assert e["psnr_db"] == pytest.approx(10 * math.log10(1 / (0.01 / 12)))
    assert speed_vs_error.image_errors(ref, ref)["psnr_db"] == math.inf


def test_gradient_errors_by_hand():
    g_ref = np.array([3.0, 4.0, 0.0])  # |g_ref| = 5
    same = speed_vs_error.gradient_errors(g_ref, g_ref)
    assert same == {"grad_rel_err": 0.0, "grad_cos": 1.0, "grad_mag_ratio": 1.0}
    # perpendicular, half as long: rel err = |(-2, 1.5, 0) - (3, 4, 0)| / 5 = sqrt(25 + 6.25) / 5
    e = speed_vs_error.gradient_errors([-2.0, 1.5, 0.0], g_ref)
    assert e["grad_cos"] == pytest.approx(0.0, abs=1e-15)
    assert e["grad_mag_ratio"] == pytest.approx(0.5)
    assert e["grad_rel_err"] == pytest.approx(math.sqrt(31.25) / 5)
    # a zero gradient (what point sampling gives for a pure edge term) is 100 % wrong
    z = speed_vs_error.gradient_errors(np.zeros(3), g_ref)
    assert z == {"grad_rel_err": 1.0, "grad_cos": 0.0, "grad_mag_ratio": 0.0}
    with pytest.raises(ValueError, match="non-zero"):
        speed_vs_error.gradient_errors(g_ref, np.zeros(3))


def test_light0_selects_position_or_direction():
    from jaxshade.rendering.params import (
        DirectionalLightParams,
        PointLightParams,
        params_from_scene,
    )

    params = params_from_scene(bench_render.load_bench_scene("demo"))
    assert isinstance(params.lights[0], PointLightParams)
    new = bench_render.with_light0(params, jnp.array([1.0, 2.0, 3.0]))
    np.testing.assert_array_equal(np.asarray(new.lights[0].position), [1.0, 2.0, 3.0])
    np.testing.assert_array_equal(  # the other light is untouched
        np.asarray(new.lights[1].direction), np.asarray(params.lights[1].direction)
    )
    site = params_from_scene(bench_render.load_bench_scene("site"))
    assert isinstance(site.lights[0], DirectionalLightParams)
    np.testing.assert_array_equal(np.asarray(bench_render.light0(site)), [0.8, 0.35, -0.6])


def test_markdown_table_marks_missing_values():
    rows = [{"a": "x", "b": 1.23456}, {"a": "y", "b": float("nan")}]
    t = bench_render.markdown_table(rows, (("a", "A", "{}"), ("b", "B", "{:.2f}")))
    assert t.splitlines() == ["| A | B |", "|---|---|", "| x | 1.23 |", "| y | — |"]


def test_unknown_scene_is_a_value_error():
    with pytest.raises(ValueError, match="no-such-scene"):
        bench_render.load_bench_scene("no-such-scene")


def _read_csv(path: Path) -> list[dict]:
    with open(path) as f:
        return list(csv.DictReader(line for line in f if not line.startswith("#")))


@pytest.mark.long
def test_bench_render_quick(tmp_path):
    rows = bench_render.main(["--quick", "--out", str(tmp_path)])
    assert len(rows) == 1
    r = rows[0]
    # the JAX image agrees with the reference (float64: both exact) and the timings are real
    assert r["max_abs_vs_ref"] < 1e-9
    assert r["grad_rel_vs_ref_fd"] < 1e-4
    assert r["fwd_ms"] > 0 and r["vg_ms"] > 0 and r["ref_ms"] > 0
    written = _read_csv(tmp_path / "bench_render.csv")
    assert [w["scene"] for w in written] == ["demo"]
    assert (tmp_path / "bench_render.csv").read_text().startswith("# date:")


@pytest.mark.long
def test_speed_vs_error_quick(tmp_path):
    all_rows = speed_vs_error.main(["--quick", "--out", str(tmp_path)])
    rows = [r for r in all_rows if r["study"] == "coverage"]
    modes = [(r["mode"], r["dtype"]) for r in rows]
    assert modes == [("exact", "float64"), ("ss2", "float64")]
    exact, ss2 = rows
    assert exact["img_max_abs"] == 0.0 and exact["grad_rel_err"] == 0.0
    # the yardstick itself agrees with central differences of the reference path
    assert exact["grad_rel_vs_ref_fd"] < 1e-4
    # point sampling is visibly wrong at edges and misses the edge part of the gradient
    assert ss2["img_max_abs"] > 1e-3
    assert ss2["grad_rel_err"] > 1e-3
    assert (tmp_path / "speed_vs_error.png").stat().st_size > 1000
    written = _read_csv(tmp_path / "speed_vs_error.csv")
    assert [w["study"] for w in written if w["study"] == "coverage"] == ["coverage"] * 2
    # float32 exact is close to, but not bit-equal with, float64 (it really ran in float32)
    (f32,) = [r for r in all_rows if r["study"] == "precision"]
    assert 0.0 < f32["img_max_abs"] < 1e-3
    # bump study: bicubic beats bilinear at the finer table, and both improve with n
    bump = {(r["mode"], r["table_n"], r["shading_samples"]): r for r in all_rows
            if r["study"] == "bump"}
    for ip in ("bilinear", "bicubic"):
        assert bump[(ip, 32, 1)]["normal_max_angle"] < bump[(ip, 8, 1)]["normal_max_angle"]
    assert bump[("bicubic", 32, 1)]["normal_max_angle"] < bump[("bilinear", 32, 1)][
        "normal_max_angle"]
    assert (tmp_path / "speed_vs_error.md").read_text().startswith("# Speed against error")
