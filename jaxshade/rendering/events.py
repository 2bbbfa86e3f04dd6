"""Topology events at a renderer's or lit-area function's parameters, and the one warning.

:class:`~jaxshade.rendering.lit_area.LitAreas` and :class:`~jaxshade.rendering.Renderer`
both run the clipper at their parameters, so both know when those parameters sit on a
topology event (:mod:`jaxshade.topology.events`): there a plain ``jax.grad`` or ``jacfwd``
returns the derivative on the clipper's own topology, which is one side of a kink (or
neither, for a tilt that sinks one edge either way). They warn once (Python ``warnings``,
:class:`~jaxshade.topology.events.TopologyEventWarning`), naming the event;
:func:`~jaxshade.rendering.lit_area.lit_area_derivatives` says, derivative by derivative, which
side plain ``jax.grad`` returns, and :meth:`~jaxshade.rendering.Renderer.one_sided` gives an
image's two sides. The Richardson pieces both use are here (:func:`richardson_side`).
"""

from __future__ import annotations

import warnings
from collections.abc import Callable

import jax
import numpy as np

from ..scene.model import Scene
from ..topology.events import TopologyEvent, TopologyEventWarning, detect_events
from .params import RenderParams, scene_with_params


def events_at(
    scene: Scene, params: RenderParams, *, objects_move: bool | None = None
) -> tuple[TopologyEvent, ...]:
    """The events ``scene`` at ``params`` sits on: light events always, contacts when
    ``objects_move`` (every object may move; default: when ``params`` carries motions)."""
    moves = bool(params.motions) if objects_move is None else objects_move
    return detect_events(scene_with_params(scene, params), moving=None if moves else (),
                         lights=True)  # fmt: skip


def warn_on_event(events: tuple[TopologyEvent, ...], where: str) -> None:
    """One warning line when an event may make first derivatives one-sided (``kink``)."""
    kinks = [ev for ev in events if ev.kink]
    if not kinks:
        return
    more = f" (and {len(kinks) - 1} more)" if len(kinks) > 1 else ""
    warnings.warn(
        f"{where}: the parameters sit on a topology event: {kinks[0].describe()}{more}; plain "
        "jax.grad/jacfwd returns the derivative on the clipper's topology at this point, one "
        "side of the kink (which one depends on the derivative: a resting box's floor gets "
        "the lifted side for its height, the sunk side for a tilt) or neither; "
        "jaxshade.lit_area_derivatives gives both sides and which one plain jax.grad returns "
        "(Renderer.one_sided: an image's two sides)",
        TopologyEventWarning,
        stacklevel=3,
    )


def nudged(params: RenderParams, tangent: RenderParams, h: float) -> RenderParams:
    """``params + h · tangent`` (leaf by leaf; ``tangent`` a pytree like ``params``)."""
    return jax.tree.map(lambda x, t: x + h * t, params, tangent)


def richardson_side(
    jvp: Callable[[RenderParams, RenderParams], tuple[np.ndarray, np.ndarray]],
    params: RenderParams, tangent: RenderParams, h: float, sign: float,
) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """(value, derivative along ``tangent``) at ``params`` from one side: ``jvp(p, tangent)``
    (float64 numpy, on that side's topology) at ``params + sign · h · tangent`` and at
    ``sign · 2h``, extrapolated to ``params`` (Richardson: error O(h²)). At ``params`` itself
    the side's vertices may be singular (a cut that exists only off the event)."""
    v1, d1 = jvp(nudged(params, tangent, sign * h), tangent)
    v2, d2 = jvp(nudged(params, tangent, 2 * sign * h), tangent)
    return 2 * v1 - v2, 2 * d1 - d2


def value_jump(v_lo: np.ndarray, v_hi: np.ndarray) -> np.ndarray:
    """``v_hi − v_lo`` where the two sides' values differ by more than 1e-6 × the larger of
    1 and the largest |v_lo| (a real jump, not round-off), 0 elsewhere (float64)."""
    scale = max(1.0, float(np.max(np.abs(v_lo), initial=0.0)))
    return np.where(np.abs(v_hi - v_lo) > 1e-6 * scale, v_hi - v_lo, 0.0)
