"""Both one-sided image derivatives at a topology event (``Renderer.one_sided``).

Expected values come from the reference path only: ``render_reference`` (numpy + shapely, the
exact box-filtered coverage, float64) of the numpy-moved scene (``Scene.with_motion``), the
clipper run from scratch there, at steps h and 2h on each side of the point (Richardson:
O(h²)), as ``one_sided_differences`` in tests/test_topology_events.py does for lit areas.
Errors are relative to the largest entry of the pair of differences compared.

Measured on the resting box below (16 × 16, float64): left and right against the reference's
one-sided differences to ~1e-8 of the largest entry, for every motion axis (no pixel noisier
than that: coverage is exact, so the differences are smooth on each side of the event).
"""

from __future__ import annotations

import warnings

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxshade.reference import render_reference
from jaxshade.rendering.params import params_from_scene
from jaxshade.rendering.renderer import Renderer
from jaxshade.scene.generators import box, floor, make_scene
from jaxshade.scene.model import DirectionalLight, Material
from jaxshade.topology.events import TopologyEventWarning

MATS = {"floor": Material(albedo=np.full(3, 0.8)), "box": Material(albedo=np.full(3, 0.5))}
SUN = DirectionalLight(np.array([0.6, 0.3, -1.0]), 1.0)
H = 1e-6  # the reference's finite-difference step (scene units / radians), as for lit areas
RTOL = 1e-6  # × the largest entry
NUDGE = 1e-7  # Renderer.one_sided's step, × the scene diagonal (÷ the box's radius for turns)
AXES = ("tx", "ty", "tz", "rx", "ry", "rz")


def box_scene(height: float):
    """A unit cube over a 6 × 6 floor, its bottom at z = ``height`` (0: resting on it)."""
    return make_scene("image-events", [floor(6.0), box((0.0, 0.0, 0.5 + height), 1.0,
                                                       name="box")],
                      MATS, [SUN], width=16, height=16)  # fmt: skip


def renderer_of(scene) -> Renderer:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TopologyEventWarning)
        return Renderer(scene, params=params_from_scene(scene, motions=True))


def tangent(r: Renderer, axis: int):
    """Zeros like the params but 1 on the box's motion component ``axis`` (AXES)."""
    zero = jax.tree.map(jnp.zeros_like, r.params0)
    leaf = (lambda q: q.motions[1].translation) if axis < 3 else (
        lambda q: q.motions[1].rotation)  # fmt: skip
    return eqx.tree_at(leaf, zero, jnp.eye(3)[axis % 3])


def step(r: Renderer, axis: int) -> float:
    radius = 0.5 * np.sqrt(3.0)  # the unit cube's corners from its centroid
    return NUDGE * r.scene.diagonal / (1.0 if axis < 3 else radius)


def reference_image(scene, axis: int, x: float) -> np.ndarray:
    """The reference image (H, W, 3) with the box moved by x along motion axis ``axis``."""
    e = np.zeros(6)
    e[axis] = x
    return render_reference(scene.with_motion("box", translation=e[:3], rotation=e[3:]))


def one_sided_differences(scene, axis: int) -> tuple[np.ndarray, np.ndarray]:
    """(from below, from above) (H, W, 3): Richardson one-sided differences of the reference
    image along the box's motion axis ``axis``."""
    f0 = reference_image(scene, axis, 0.0)
    up1, up2 = reference_image(scene, axis, H), reference_image(scene, axis, 2 * H)
    dn1, dn2 = reference_image(scene, axis, -H), reference_image(scene, axis, -2 * H)
    return -(4 * dn1 - dn2 - 3 * f0) / (2 * H), (4 * up1 - up2 - 3 * f0) / (2 * H)


def rel(a: np.ndarray, b: np.ndarray) -> float:
    """max |a − b| over the largest entry of either."""
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(a)), np.max(np.abs(b)), 1e-300))


@pytest.mark.slow
def test_resting_box_image_gets_both_sides_matching_the_reference():
    scene = box_scene(0.0)
    r = renderer_of(scene)
    assert r.on_event and [(e.kind, e.objects) for e in r.events] == [
        ("contact", ("box", "floor"))]
    for a, name in enumerate(AXES):
        left, right, jump = r.one_sided(tangent(r, a), step(r, a))
        below, above = one_sided_differences(scene, a)
        assert left.shape == right.shape == (16, 16, 3) and left.dtype == np.float64
        assert np.isfinite(left).all() and np.isfinite(right).all()
        assert rel(left, below) <= RTOL, (name, rel(left, below))
        assert rel(right, above) <= RTOL, (name, rel(right, above))
        assert not jump.any()  # the image is continuous across a contact
        kink = rel(below, above)
        if name in ("tz", "rx", "ry"):  # lifting, sinking, tilting: the shadow changes shape
            assert kink > 1e-2, (name, kink)
        else:  # sliding and spinning on the floor keep the contact: smooth
            assert kink < 1e-6 and rel(left, right) < 1e-6, (name, kink)
    # a fit that ends there gives the same two sides (its model: this renderer)
    done = fit_result_at(r)
    assert done.events == r.events
    left, right, _ = done.one_sided(tangent(r, 2), step(r, 2))
    below, above = one_sided_differences(scene, 2)
    assert rel(left, below) <= RTOL and rel(right, above) <= RTOL


def fit_result_at(r: Renderer, model=None):
    """A finished fit whose estimate is ``r.params0`` and whose model is ``r`` (or ``model``)."""
    import optimistix as optx

    from jaxshade.fitting.refresh import FitResult

    return FitResult(params=r.params0, value=None, loss=0.0, iterations=1, topology_updates=0,
                     result=optx.RESULTS.successful, topology_stable=True, history=(),
                     seconds=0.0, compile_seconds=0.0, model=r if model is None else model,
                     solver=None)  # fmt: skip


@pytest.mark.slow
def test_off_an_event_both_sides_are_the_plain_jvp():
    scene = box_scene(0.3)  # floating: its shadow on the floor, no contact
    r = renderer_of(scene)
    assert not r.on_event and r.events == ()
    for a in (2, 3):  # tz, rx
        t = tangent(r, a)
        left, right, jump = r.one_sided(t, step(r, a))
        _, plain = jax.jvp(r, (r.params0,), (t,))
        plain = np.asarray(plain, np.float64)
        assert rel(left, plain) <= 1e-9 and rel(right, plain) <= 1e-9, AXES[a]
        assert not jump.any()
        below, above = one_sided_differences(scene, a)  # and it is the reference's derivative
        assert rel(plain, below) <= RTOL and rel(plain, above) <= RTOL, AXES[a]


def test_one_sided_refuses_a_tangent_unlike_the_params():
    scene = box_scene(0.0)
    r = renderer_of(scene)
    no_motions = jax.tree.map(jnp.zeros_like, params_from_scene(scene))
    with pytest.raises(ValueError, match="tangent must be a pytree like the params"):
        r.one_sided(no_motions, 1e-6)
    with pytest.raises(ValueError, match="step must be finite and > 0"):
        r.one_sided(tangent(r, 2), 0.0)
    done = fit_result_at(r, model=object())  # a model without one-sided derivatives
    with pytest.raises(TypeError, match="FitResult.one_sided: the model \\(object\\)"):
        done.one_sided(tangent(r, 2), 1e-6)
