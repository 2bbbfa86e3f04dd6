"""Coverage strategies for the renderer: ``exact`` and ``ssK`` (``--coverage exact | ssK``).

Pass one as a keyword argument (``Renderer(scene, coverage=ExactCoverage())``). The renderer
sizes each layer once in numpy with ``strategy.sized(layer, xy)`` (the static slot bucket at the
given vertex positions), then calls ``strategy.layer_coverage(layer, xy)`` inside ``jit`` and
reads the result through ``.shade(values, dtype)`` (or ``.image()`` / ``.weighted(s_at)``),
which every result type provides. That is the whole interface: tests and benchmarks drive
exactly this path.
"""

from __future__ import annotations

import abc
import dataclasses
import math
import re
from typing import TYPE_CHECKING

import equinox as eqx

from ._layout import check_k, count_slots, count_supersample_slots
from .exact import LayerCoverage, exact_coverage, exact_needed
from .layer import AbstractLayerCoverage, Layer, bucket_size
from .supersample import SampledCoverage, supersampled_coverage

if TYPE_CHECKING:  # annotations only: strings, never evaluated (__future__)
    from jaxtyping import Array, Float, Int


class AbstractCoverage(eqx.Module):
    """How a layer's polygons become per-pixel weights.

    Finals carry ``throw`` (static): raise when a layer needs more slots than its
    ``n_slots``, rather than returning the ``overflow`` flag in the result.
    """

    @abc.abstractmethod
    def slots_needed(self, layer: Layer, xy) -> int:
        """Slots this layer needs at ``xy`` (numpy, before tracing; not bucketed)."""

    @abc.abstractmethod
    def layer_coverage(self, layer: Layer, xy: Float[Array, "V 2"]) -> AbstractLayerCoverage:
        """The layer's coverage at ``xy`` (traceable), with ``.shade`` / ``.image()``."""

    def sized(self, layer: Layer, xy, *, margin: float = 1.0, minimum: int = 16) -> Layer:
        """``layer`` with ``n_slots = bucket_size(ceil(margin × slots_needed), minimum)``."""
        need = self.slots_needed(layer, xy)
        return layer.with_slots(bucket_size(math.ceil(need * margin), minimum))

    def quiet(self) -> AbstractCoverage:
        """This strategy with ``throw=False``: an overflow comes back as the result's flag."""
        return dataclasses.replace(self, throw=False)

    def needed(self, layer: Layer, xy: Float[Array, "V 2"]) -> Int[Array, ""]:
        """Slots the layer needs at ``xy``, traced (never raises): compare with n_slots."""
        return self.quiet().layer_coverage(layer, xy).needed


class ExactCoverage(AbstractCoverage):
    """Exact box-filtered area coverage (the default); differentiable in the vertices."""

    throw: bool = eqx.field(default=True, static=True)

    def slots_needed(self, layer: Layer, xy) -> int:
        return count_slots(layer, xy)

    def layer_coverage(self, layer: Layer, xy: Float[Array, "V 2"]) -> LayerCoverage:
        return exact_coverage(layer, xy, throw=self.throw)

    def needed(self, layer: Layer, xy: Float[Array, "V 2"]) -> Int[Array, ""]:
        """As the base class, tracing only the slot count (:func:`.exact.exact_needed`)."""
        return exact_needed(layer, xy)


class SupersampledCoverage(AbstractCoverage):
    """``ssK``: K x K stratified point samples per pixel; zero gradient in the vertices."""

    k: int = eqx.field(static=True)
    throw: bool = eqx.field(default=True, static=True)

    def __check_init__(self):
        check_k(self.k, "SupersampledCoverage(k=...)")

    def slots_needed(self, layer: Layer, xy) -> int:
        return count_supersample_slots(layer, xy, self.k)

    def layer_coverage(self, layer: Layer, xy: Float[Array, "V 2"]) -> SampledCoverage:
        return supersampled_coverage(layer, xy, self.k, throw=self.throw)


_SS = re.compile(r"ss([0-9]+)")


def parse_coverage(name: str) -> AbstractCoverage:
    """``"exact"`` -> ``ExactCoverage()``; ``"ssK"`` (K >= 1, e.g. ``"ss4"``) ->
    ``SupersampledCoverage(K)``; anything else raises ValueError."""
    if not isinstance(name, str):
        raise TypeError(f"parse_coverage: expected a string like 'exact' or 'ss4', got {name!r}")
    if name == "exact":
        return ExactCoverage()
    m = _SS.fullmatch(name)
    if m is None or int(m.group(1)) < 1:
        raise ValueError(
            f"unknown coverage mode {name!r}: expected 'exact' or 'ssK' with an integer K >= 1 "
            "(e.g. 'ss4')"
        )
    return SupersampledCoverage(int(m.group(1)))
