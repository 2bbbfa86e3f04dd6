"""``experiments/peer_mitsuba_area.py`` run tiny (``--quick``: the slab at 16², 16 and 64 spp,
5 Adam steps; with a 32² figure): it runs end to end and writes its tables, and its numbers
say what they must (jaxshade's JAX image is the reference's, Mitsuba's image is jaxshade's up
to Monte Carlo noise and the π of its BSDF, jaxshade's fit recovers its own exact target).
Long tier (2–4 minutes on a shared 2-core machine, and it needs Mitsuba 3: ``pip install
mitsuba``, the extra ``peer``); skipped where Mitsuba is not installed, so the default tests
never need it."""

from __future__ import annotations

import csv

import pytest

pytestmark = pytest.mark.long

pytest.importorskip("mitsuba")
pytest.importorskip("drjit")

import peer_mitsuba_area  # noqa: E402  experiments/ is on pytest's pythonpath (pyproject.toml)


def _rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_the_quick_run_writes_its_outputs_and_its_numbers_agree(tmp_path):
    fig = tmp_path / "penumbra.png"
    assert peer_mitsuba_area.main(["--quick", "--out", str(tmp_path), "--figure",
                                   "--figure-size", "32", "--figure-spp", "16",
                                   "--figure-out", str(fig)]) == 0  # fmt: skip
    for name in ("peer_mitsuba_area.csv", "peer_mitsuba_area_fit.csv", "peer_mitsuba_area.md",
                 "peer_mitsuba_area.png"):
        assert (tmp_path / name).stat().st_size > 0, name
    assert fig.stat().st_size > 0

    fwd = {(r["renderer"], r["spp"]): r for r in _rows(tmp_path / "peer_mitsuba_area.csv")}
    assert float(fwd[("jaxshade JAX float64, warm", "")]["max"]) < 1e-9
    assert float(fwd[("jaxshade JAX float32, warm", "")]["max"]) < 1e-3
    low, high = fwd[("mitsuba direct", "16")], fwd[("mitsuba direct", "64")]
    # Monte Carlo noise: 4x the samples roughly halves the error; a factor π off would not
    assert float(high["rmse_vs_integrated"]) < float(low["rmse_vs_integrated"])
    assert float(high["psnr"]) > 25.0

    fits = _rows(tmp_path / "peer_mitsuba_area_fit.csv")
    ours = [r for r in fits if r["renderer"] == "jaxshade"]
    assert float(ours[-1]["error"]) < 1e-8  # its own exact target: recovered to rounding
    cross = [r for r in fits if r["renderer"] == "jaxshade on cross"]
    assert float(cross[-1]["error"]) < 0.05  # Mitsuba's noisy target: near, not exact
    text = (tmp_path / "peer_mitsuba_area.md").read_text()
    assert "Inverse: the emitter's position" in text and "Gradient check" in text
