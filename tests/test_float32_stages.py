"""float32 against float64, stage by stage (``experiments/float32_stages.py``, issue 8 item 4).

One scene (cube-on-floor) at 16² runs the whole chain once in each dtype (module fixture);
each stage must be finite in float32 and within its derived bound (the bounds and their safety
constants are stated in the script's docstring: first-order roundoff propagation with u = 2⁻²³
and condition numbers computed in numpy from the scene and topology). The demo (bump map) and
the float32 fit are ``long``.
"""

from __future__ import annotations

import float32_stages as fs  # experiments/ is on pytest's pythonpath (pyproject.toml)
import jax.numpy as jnp
import numpy as np
import pytest

STAGES = ("planes", "vertices", "image_xy", "coverage[visible]", "coverage[light 0]",
          "shading[0]", "image", "grad_light", "grad_eye")


@pytest.fixture(scope="module")
def cube_rows():
    return {r["stage"]: r for r in fs.stage_table("cube-on-floor", 16)}


@pytest.mark.long  # one ~3 min fixture; float32 renders stay checked in test_render.py
@pytest.mark.parametrize("stage", STAGES)
def test_stage_finite_and_within_bound(cube_rows, stage):
    row = cube_rows[stage]
    assert row["finite"], f"{stage}: float32 produced non-finite values"
    assert row["err_over_bound"] <= 1.0, (
        f"{stage}: float32 error {row['max_err']:.3e} exceeds its bound "
        f"{row['bound_at_worst']:.3e} (ratio {row['err_over_bound']:.3f})"
    )
    # the comparison is real: float32 differs from float64 somewhere (a stage that silently ran
    # in float64 would show exactly zero error)
    assert row["max_err"] > 0.0


def test_float32_render_has_no_float64_ops():
    from jaxshade import Renderer

    scene = fs.resized(fs.load_bench_scene("cube-on-floor"), 16)
    r = Renderer(scene, dtype=jnp.float32)
    assert fs.float64_ops(r, r.params0) == []
    assert r(r.params0).dtype == jnp.float32


def test_float64_ops_detects_a_leak():
    def leaky(x):
        return x * jnp.ones(3, jnp.float64)

    assert fs.float64_ops(leaky, jnp.ones(3, jnp.float32)) != []
    assert fs.float64_ops(lambda x: x * 2.0, jnp.ones(3, jnp.float32)) == []


def test_table_d2_by_hand():
    # F = column index on a periodic row 0 1 2 3: CD_u = F[c+1] − F[c−1] = [1−3, 2−0, 3−1, 0−2]
    # = [−2, 2, 2, −2]; neighbouring CDs differ by at most |2 − (−2)| = 4; rows are equal
    t = np.tile(np.arange(4.0), (2, 1))
    du, dv = fs.table_d2(t)
    assert du == 4.0 and dv == 0.0


@pytest.mark.long
def test_demo_stages_within_bounds():
    rows = fs.stage_table("demo", 24)
    assert {"bump_normal", "shading[1]"} <= {r["stage"] for r in rows}
    for r in rows:
        assert r["finite"] and r["err_over_bound"] <= 1.0, r


@pytest.mark.long
def test_float32_fit_recovers_the_light():
    rows = fs.stage_table("cube-on-floor", 32, with_fit=True)
    fit = rows[-1]
    assert fit["stage"] == "fit" and fit["finite"]
    assert fit["err_over_bound"] <= 1.0, fit
    assert fit["fit_err64"] < 1e-6
