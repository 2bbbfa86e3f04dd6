"""A design whose optimum lies on a topology event: a fin touching a window's edge.

Question: when the optimum of a design sits exactly on a topology event (here a vertical fin
whose wall edge touches the window's edge), does an optimiser that is given both one-sided
derivatives (``jaxshade.lit_area_derivatives``) stop there with the right optimality check
(0 between the left and right derivatives), and what does one fed the silent one-sided
value of plain ``jax.grad`` do?

The scene: a window 2 × 1.5 in the wall plane y = 0 (x ∈ [0, 2], facing −y) and a fin, a
two-sided plate 0.5 deep standing out of the wall at x = s (its wall edge on the wall plane),
taller than the window. The sun comes from the −x side, so the fin's shadow on the wall runs
from x = s to s + 0.5: while s ∈ [−0.5, 0] it covers the window's part [0, s + 0.5], for
s ∈ [0, 1.5] a full 0.5-wide strip. Design: the fin's position s, objective f(s) = the
window's sunlit area + λ (s − s_pref)², a cost of moving the fin from where the facade
wants it (s_pref = −0.5, λ = 0.5). So f′ = −1.5 + 2λ (s − s_pref) left of 0 and
2λ (s − s_pref) right of it: at s = 0 the left derivative is −1.0 and the right one +0.5 —
the minimum is the kink s* = 0, where the fin touches the window's edge.

Both optimisers take the same steps (gradient descent with a fixed step, bracketing a sign
change of the derivative and bisecting it) from s = −0.45; they differ in what they are
told and when they stop:

* **both sides**: at each iterate ``lit_area_derivatives(scene, obj="fin")``; when it reports
  an event with left ≤ 0 ≤ right (0 in the subdifferential) the iterate is optimal and the
  optimiser stops. Bisection lands within the clipper's tolerance (1e-9 × the scene
  diagonal) of the kink, where the contact is detected.
* **silent**: the plain derivative (``d_object``: what ``jax.grad`` returns on the
  clipper's topology) and the usual check |f′| ≤ 1e-6, which never holds near a kink: it
  bisects until its iteration budget runs out, never declaring the optimum.
* **scipy BFGS** with the plain derivative, for comparison.

The sides reported at s* are checked against one-sided differences of the reference path
(the numpy clipper on the moved scene). Command::

    .venv/bin/python experiments/event_design.py

Writes ``experiments/out/event_design.csv`` (the table printed).
"""

from __future__ import annotations

import csv
import warnings
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402
from scipy.optimize import minimize  # noqa: E402

from jaxshade.rendering.lit_area import lit_area_derivatives  # noqa: E402
from jaxshade.scene.model import Camera, DirectionalLight, Material, Polygon, Scene, SceneObject  # noqa: E402
from jaxshade.topology import compute_shadows, lit_areas  # noqa: E402
from jaxshade.topology.events import TopologyEventWarning  # noqa: E402

OUT = Path(__file__).resolve().parent / "out"
LAMBDA, S_PREF, S0 = 0.5, -0.5, -0.45
STEP, MAX_ITER, GTOL = 0.2, 60, 1e-6


def scene() -> Scene:
    """The window (object 0) and the fin (object 1) at s = 0."""
    window = Polygon(vertices=np.array([[2.0, 0.0, 1.0], [2.0, 0.0, 2.5], [0.0, 0.0, 2.5],
                                        [0.0, 0.0, 1.0]]))  # front normal −y  # fmt: skip
    fin = Polygon(vertices=np.array([[0.0, 0.0, 0.5], [0.0, 0.0, 3.2], [0.0, -0.5, 3.2],
                                     [0.0, -0.5, 0.5]]), two_sided=True)  # fmt: skip
    cam = Camera(eye=np.array([1.0, -8.0, 2.0]), target=np.array([1.0, 0.0, 1.75]),
                 up=np.array([0.0, 0.0, 1.0]), fov_y_deg=40.0, width=16, height=16)
    sun = DirectionalLight(np.array([1.0, 1.0, -0.3]), 1.0)  # shadow: +0.5 in x per 0.5 out
    return Scene("fin", 0.1, 0.0, {"m": Material(albedo=np.array([0.8, 0.8, 0.8]))},
                 (SceneObject("window", "m", (window,)), SceneObject("fin", "m", (fin,))),
                 (sun,), cam)  # fmt: skip


def at(base: Scene, s: float) -> Scene:
    return base.with_motion("fin", translation=(s, 0.0, 0.0))


def derivatives(base: Scene, s: float):
    """(f, plain f′, (left f′, right f′) or None) at fin position s."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TopologyEventWarning)
        res = lit_area_derivatives(at(base, s), obj="fin")
    cost, dcost = LAMBDA * (s - S_PREF) ** 2, 2 * LAMBDA * (s - S_PREF)
    f, plain = float(res.lit[0, 0]) + cost, float(res.d_object[0, 0, 0]) + dcost
    sides = [e for e in res.one_sided if e.polygon == 0 and e.axis == "tx"]
    both = (sides[0].left + dcost, sides[0].right + dcost) if sides else None
    return f, plain, both


def descend(base: Scene, both_sides: bool):
    """Gradient descent with bracketing and bisection; returns (s, iterations, verdict)."""
    s, lo, hi = S0, None, None
    for it in range(1, MAX_ITER + 1):
        _, g, sides = derivatives(base, s)
        if both_sides and sides is not None and sides[0] <= 0.0 <= sides[1]:
            return s, it, f"optimal: 0 in [{sides[0]:.4f}, {sides[1]:.4f}]"
        if not both_sides and abs(g) <= GTOL:
            return s, it, "optimal: |f'| <= 1e-6"
        if both_sides and sides is not None:  # on the event but not optimal: the downhill side
            g = sides[1] if sides[1] < 0 else sides[0]
        lo, hi = (s, hi) if g < 0 else (lo, s)  # the minimum lies on the downhill side
        s = 0.5 * (lo + hi) if lo is not None and hi is not None else s - STEP * g
    return s, MAX_ITER, f"stopped: {MAX_ITER} iterations, f' = {g:.4f} (no optimum declared)"


def bfgs(base: Scene):
    res = minimize(lambda z: derivatives(base, float(z[0]))[0], [S0], method="BFGS",
                   jac=lambda z: np.array([derivatives(base, float(z[0]))[1]]),
                   options={"gtol": GTOL, "maxiter": MAX_ITER})  # fmt: skip
    return float(res.x[0]), int(res.nit), f"success={res.success}: {res.message}"


def reference_sides(base: Scene, s: float, h: float = 1e-6) -> tuple[float, float]:
    """One-sided differences (Richardson) of f from the numpy clipper."""
    def f(x):
        m = at(base, x)
        return float(lit_areas(m, compute_shadows(m))[0, 0]) + LAMBDA * (x - S_PREF) ** 2

    f0 = f(s)
    right = (4 * f(s + h) - f(s + 2 * h) - 3 * f0) / (2 * h)
    left = -(4 * f(s - h) - f(s - 2 * h) - 3 * f0) / (2 * h)
    return left, right


def main() -> None:
    base = scene()
    rows = []
    for name, run in (("both sides", lambda: descend(base, True)),
                      ("silent one-sided", lambda: descend(base, False)),
                      ("scipy BFGS, silent", lambda: bfgs(base))):  # fmt: skip
        s, it, verdict = run()
        rows.append((name, s, abs(s), it, verdict))
    ref = reference_sides(base, 0.0)
    _, _, sides = derivatives(base, 0.0)
    OUT.mkdir(exist_ok=True)
    with open(OUT / "event_design.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["optimiser", "s", "abs_s_minus_s_star", "iterations", "verdict"])
        w.writerows(rows)
    print("| optimiser | s | abs(s − s*) | iterations | verdict |")
    print("| --- | --- | --- | --- | --- |")
    for r in rows:
        print(f"| {r[0]} | {r[1]:.3e} | {r[2]:.1e} | {r[3]} | {r[4]} |")
    print(f"at s* = 0: left/right f' from jaxshade {sides[0]:.9f} / {sides[1]:.9f}, "
          f"reference one-sided differences {ref[0]:.9f} / {ref[1]:.9f}")


if __name__ == "__main__":
    main()
