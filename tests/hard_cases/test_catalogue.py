"""Every hard case through every stage (``harness.check_case``), plus checks of the harness.

Default run: each case in float64 and float32 at 16², compiled with ``FAST_COMPILE``; every
renderer is padded to ``harness.MIN_SIZES``, so the whole catalogue compiles the loss and its
gradient once per (light types, bump set, dtype): 3 × 2 times. Slow run (``pytest -m long
tests/hard_cases``): each case again with XLA's default optimisation, the largest cases at
48², and a real fit whose light crosses a topology event.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from builders import make_scene, quad
from catalogue import BY_NAME, CASES, FLOOR, shadow_edge_through_vertex
from harness import (
    SIZE,
    Case,
    _compare_leaf,
    check_case,
    check_fd,
    check_topology,
    compile_count,
    compiled_keys,
    reference_loss,
    trace_count,
    with_light,
)

from jaxshade import Renderer
from jaxshade.fitting import fit, select_light_position
from jaxshade.topology import compute_topology

jax.config.update("jax_enable_x64", True)

NAMES = [c.name for c in CASES]

# Cases expected to fail until a named library bug is fixed (strict: each turns into a
# failure once fixed). None at present: see README.md for the six diagnosed at hand-off.
OPEN: dict[str, str] = {}


# the two costliest cases (52 s and 30 s of the default run) run with ``-m long`` only
SLOW = ("bump-steps", "grazing")


def _param(name):
    if name in OPEN:
        return pytest.param(name, marks=pytest.mark.xfail(strict=True, reason=OPEN[name]))
    if name in SLOW:
        return pytest.param(name, marks=pytest.mark.long)
    return name


@pytest.mark.parametrize("name", [_param(n) for n in NAMES])
def test_case(name):
    rep = check_case(BY_NAME[name])
    assert rep["value_err"] <= 1e-9


def test_compile_count(capsys):
    # runs after the cases (file order). Every renderer is padded to MIN_SIZES, so the
    # catalogue compiles once per (light types, bump set, dtype): 3 × 2 for the shipped cases
    keys = compiled_keys()
    with capsys.disabled():
        print(f"\n[hard_cases] loss-and-gradient compilations: {compile_count()} (traces "
              f"{trace_count()}); groups: "
              f"{sorted({(str(k[1]).count('Point'), len(k[0].bumps), k[2]) for k in keys})}")
    assert trace_count() == compile_count()  # no key was traced twice
    # no two compilations differ only in padded sizes: if one does, a case outgrew MIN_SIZES
    groups = {(k[0].height, k[1], k[0].bumps, k[2], k[4]) for k in keys}
    assert len(groups) == len(keys), (
        "some case's padded sizes exceed harness.MIN_SIZES (an extra compilation): raise them",
        [(k[0].n_planes, k[0].n_vertices, k[0].layers) for k in keys],
    )


@pytest.mark.long
@pytest.mark.parametrize("name", NAMES)
def test_case_full_xla_optimisation(name):
    check_case(BY_NAME[name], compiler_options=None)


@pytest.mark.long
@pytest.mark.parametrize("name", ["occluder-64", "cyclic", "bump-steps", "offset-1e6"])
def test_case_larger_image(name):
    check_case(BY_NAME[name], size=48)


# --------------------------------------------------------------------------- the harness itself


def test_harness_rejects_a_wrong_closed_form():
    def wrong(scene, topo):
        raise AssertionError("closed form violated")  # stands for any false invariant

    case = dataclasses.replace(BY_NAME["sliver"], invariants=(wrong,))
    scene = case.build().with_size(SIZE)
    with pytest.raises(AssertionError, match="closed form violated"):
        check_topology(case, scene, compute_topology(scene))


def test_harness_refuses_a_central_fd_across_a_topology_event():
    # the light in the wall's plane: any move of the light changes the topology, so a case
    # claiming smoothness there must be told so (not silently pass or skip)
    case = dataclasses.replace(BY_NAME["light-in-plane"], fd="smooth")
    scene = case.build().with_size(SIZE)
    topo = compute_topology(scene)
    zero = (np.zeros(3), np.zeros(3), ())
    with pytest.raises(AssertionError, match="topology changes within the light FD stencil"):
        check_fd(case, scene, topo, zero)


def _sticks_meeting_on_the_symmetry_plane():
    # the catalogue's first "cyclic" scene: sticks 1 and 3 interpenetrate along x = 0, z = 1.15,
    # a line in the plane x = 0 of the eye and the target, so its image lies exactly on the
    # pixel boundary at column 8 of a 16-wide image: moving the eye along x moves that edge
    # across the boundary, a kink of both pixels' coverage (constant topology). AD returns
    # one one-sided derivative (d/d eye_x 0.117574), the central FD the mean (0.117353).
    sticks = [
        quad((-1.5, -0.2, 1.0), (3, 0, 0.3), (0, 0.4, 0)),
        quad((-0.2, -1.5, 1.3), (0, 3, -0.3), (0.4, 0, 0)),
        quad((-1.0, -1.0, 1.15), (2, 2, 0), (-0.3, 0.3, 0)),
    ]
    return make_scene([[FLOOR], sticks], [("point", (0.2, 0.1, 4.0), 9.0)])


def test_harness_reports_a_kink_instead_of_a_gradient_mismatch():
    case = Case("kink", _sticks_meeting_on_the_symmetry_plane, "edge on a pixel boundary")
    scene = case.build().with_size(SIZE)
    topo = compute_topology(scene)
    x0, e0 = scene.lights[0].position, np.array(scene.camera.eye)
    f0 = reference_loss(scene, topo, 0, x0, e0)
    h = case.fd_step * scene.diagonal
    out = {}
    with pytest.raises(AssertionError, match="kink w.r.t. the eye"):
        _compare_leaf(case, "eye", np.zeros(3), lambda e: reference_loss(scene, topo, 0, x0, e),
                      e0, h, f0, out)  # fmt: skip
    # and the same leaf declared non-smooth passes with the gradient AD gives there
    bracketed = dataclasses.replace(case, nonsmooth=("eye",))
    g = np.array([0.11757364181732011, 7.679643655773496, 1.9136799015078747])
    _compare_leaf(bracketed, "eye", g, lambda e: reference_loss(scene, topo, 0, x0, e),
                  e0, h, f0, out)  # fmt: skip
    assert out["kink_eye"] > 1e-5


def test_every_case_is_named_and_described():
    assert len(set(NAMES)) == len(NAMES)
    for c in CASES:
        assert isinstance(c, Case) and c.stresses
        if c.fd == "event" or c.nonsmooth or c.f32 != "close":
            assert c.exceptional, f"{c.name}: an exceptional case must say why"


# --------------------------------------------------------------------------- a fit across an event


@pytest.mark.long
def test_fit_light_across_the_topology_event():
    # start on one side of the event of "shadow-edge-through-vertex", target on the other:
    # the fit must refresh the topology at least once and still recover the light
    base = shadow_edge_through_vertex().with_size(SIZE)
    x_event = base.lights[0].position
    truth, start = x_event + [0.12, 0.03, 0.05], x_event + [-0.12, -0.02, -0.04]
    target_r = Renderer(with_light(base, 0, truth), dtype=jnp.float64)
    target = target_r(target_r.params0)
    scene = with_light(base, 0, start)
    assert compute_topology(scene).signature() != target_r.signature  # the event is crossed
    r = Renderer(scene, dtype=jnp.float64)
    res = fit(r, r.params0, target, select=select_light_position(0))
    assert res.succeeded and res.topology_updates >= 1
    np.testing.assert_allclose(np.asarray(res.value), truth, atol=1e-6)
