"""Coverage strategies for the renderer: ``exact`` and ``ssK`` (``--coverage exact | ssK``).

Pass one as a keyword argument (``coverage=ExactCoverage()``); the renderer calls
``strategy.count_slots(...)`` on the numpy layer to get the static bucket, then
``strategy(xy, edges, edge_frag, n_frag, height, width, n_slots)`` inside ``jit``, and reads the
result through ``.weighted(s_at)`` / ``.image()``, which both result types provide.
"""

from __future__ import annotations

import abc
import re

import equinox as eqx
from jaxtyping import Array, Float, Int

from ._layout import bucket_size, check_k, count_slots, count_supersample_slots
from .exact import LayerCoverage, exact_coverage
from .supersample import SampledCoverage, supersampled_coverage


class AbstractCoverage(eqx.Module):
    """How a layer's polygons become per-pixel weights.

    Finals carry ``throw`` (static): raise when a layer needs more slots than given, rather
    than returning the ``overflow`` flag.
    """

    @abc.abstractmethod
    def count_slots(self, xy, edges, edge_frag, height: int, width: int) -> int:
        """Static, bucketed slot count for this layer (numpy arrays, before tracing)."""

    @abc.abstractmethod
    def __call__(
        self,
        xy: Float[Array, "V 2"],
        edges: Int[Array, "E 2"],
        edge_frag: Int[Array, " E"],
        n_frag: int,
        height: int,
        width: int,
        n_slots: int,
    ) -> LayerCoverage | SampledCoverage:
        """The layer's coverage, with ``.weighted(s_at)`` and ``.image()``."""


class ExactCoverage(AbstractCoverage):
    """Exact box-filtered area coverage (the default); differentiable in the vertices."""

    throw: bool = eqx.field(default=True, static=True)

    def count_slots(self, xy, edges, edge_frag, height: int, width: int) -> int:
        return bucket_size(count_slots(xy, edges, edge_frag, height, width))

    def __call__(self, xy, edges, edge_frag, n_frag, height, width, n_slots) -> LayerCoverage:
        return exact_coverage(
            xy, edges, edge_frag, n_frag, height, width, n_slots, throw=self.throw
        )


class SupersampledCoverage(AbstractCoverage):
    """``ssK``: K x K stratified point samples per pixel; zero gradient in the vertices."""

    k: int = eqx.field(static=True)
    throw: bool = eqx.field(default=True, static=True)

    def __check_init__(self):
        check_k(self.k, "SupersampledCoverage(k=...)")

    def count_slots(self, xy, edges, edge_frag, height: int, width: int) -> int:
        return bucket_size(count_supersample_slots(xy, edges, edge_frag, height, width, self.k))

    def __call__(self, xy, edges, edge_frag, n_frag, height, width, n_slots) -> SampledCoverage:
        return supersampled_coverage(
            xy, edges, edge_frag, n_frag, height, width, self.k, n_slots, throw=self.throw
        )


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
