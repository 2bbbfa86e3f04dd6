"""``experiments/time_to_answer.py`` (issue 15's table): its rows come from real child
processes, split into stages. No timing is asserted, only what the stages must be: the
verbs without JAX import none, and a warm JAX render traces, lowers and compiles nothing
(two child processes rendering at 16²: ~7 s, in the default suite because it is the only
test that runs the experiment's JAX side)."""

from __future__ import annotations

import time_to_answer  # experiments/ is on pytest's pythonpath (pyproject.toml)


def _rows(path):
    """{(case, cache): cells} of the table ``--out`` wrote."""
    out = {}
    for line in path.read_text().splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 10 and cells[1] in ("cold", "warm"):
            out[(cells[0], cells[1])] = cells
    return out


def test_the_quick_run_times_the_verbs_without_jax(tmp_path):
    assert time_to_answer.main(["--quick", "--out", str(tmp_path / "t.md")]) == 0
    rows = _rows(tmp_path / "t.md")
    assert len(rows) == 6  # --help, check, the reference render; each cold and warm
    assert all(cells[-1] == "no" for cells in rows.values())  # JAX never imported
    assert all(float(cells[2]) > 0 for cells in rows.values())


def test_a_warm_jax_render_traces_lowers_and_compiles_nothing(tmp_path):
    """The use_jax the verbs call (with their arguments, for the read-ahead) is the one the
    experiment's child wraps: a verb whose set-up it missed would have no stages."""
    out = tmp_path / "t.md"
    assert time_to_answer.main(["--scenes", "cube-on-floor", "--verbs", "render-jax",
                                "--size", "16", "--out", str(out)]) == 0  # fmt: skip
    rows = _rows(out)
    cold = next(c for (case, kind), c in rows.items() if kind == "cold")
    warm = next(c for (case, kind), c in rows.items() if kind == "warm")
    assert cold[-1] == warm[-1] == "yes"
    assert float(cold[7]) > 0  # compiled the first time
    assert warm[5:8] == ["0.00", "0.00", "0.00"] and warm[8] == "0/0"
