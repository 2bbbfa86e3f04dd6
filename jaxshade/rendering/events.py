"""Topology events at a renderer's or lit-area function's parameters, and the one warning.

:class:`~jaxshade.rendering.lit_area.LitAreas` and :class:`~jaxshade.rendering.Renderer`
both run the clipper at their parameters, so both know when those parameters sit on a
topology event (:mod:`jaxshade.topology.events`): there a plain ``jax.grad`` or ``jacfwd``
returns the derivative on the clipper's own topology, which is one side of a kink (or
neither, for a tilt that sinks one edge either way). They warn once (Python ``warnings``,
:class:`~jaxshade.topology.events.TopologyEventWarning`), naming the event;
:func:`~jaxshade.rendering.lit_area.lit_area_derivatives` says, derivative by derivative, which
side plain ``jax.grad`` returns.
"""

from __future__ import annotations

import warnings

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
        "jaxshade.lit_area_derivatives gives both sides and which one plain jax.grad returns",
        TopologyEventWarning,
        stacklevel=3,
    )
