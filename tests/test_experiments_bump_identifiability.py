"""Smoke test of ``experiments/bump_identifiability.py --quick`` (a tiny sweep and fit case).

``long``: it compiles several small renders and their Jacobians (minutes on a loaded machine).
"""

from __future__ import annotations

import csv

import pytest


@pytest.mark.long
def test_bump_identifiability_quick(tmp_path):
    import bump_identifiability

    bump_identifiability.main(["--quick", "--out", str(tmp_path)])
    with open(tmp_path / "bump_identifiability.csv") as f:
        rows = list(csv.DictReader(f))
    assert {r["study"] for r in rows} == {"angle", "size"}
    frontal = next(r for r in rows if float(r["elevation_deg"]) == 90.0)
    assert int(frontal["determined"]) == int(frontal["unknowns"]) - 4  # only the null modes
    assert (tmp_path / "bump_identifiability.png").stat().st_size > 0
    with open(tmp_path / "bump_identifiability_fit.csv") as f:
        (fit,) = list(csv.DictReader(f))
    assert fit["converged"] == "True"
    assert int(fit["determined"]) == int(fit["independent_determined"])
    assert float(fit["determined_part_error"]) <= 1e-6
