"""The renderer's typed data: the static key (:class:`RenderSpec`) and the arrays the traced
image reads (:class:`RenderArrays`), built once in numpy by :mod:`jaxshade.rendering.prepare`.

Sizes: P planes, V vertices (padded), L lights, E edges and F fragments per layer (padded; the
light layers share one size so that one traced body serves every light).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import equinox as eqx

from .area import AreaArrays
from .bump import AbstractBumpMode, AbstractInterpolant
from .geometry import PlaneArrays
from .raster import AbstractCoverage, Layer

if TYPE_CHECKING:  # annotations only: strings, never evaluated (__future__)
    from jaxtyping import Array, Int


@dataclass(frozen=True)
class BumpSpec:
    """One bump-mapped material, static: repeat (ru, rv), scale (scene units), the mode and
    interpolant strategies, and the Gaussian pre-filter width σ in table cells (0: none)."""

    repeat: tuple[float, float]
    scale: float
    mode: AbstractBumpMode
    filter: float
    interpolant: AbstractInterpolant


@dataclass(frozen=True)
class RenderSpec:
    """Everything static about a render: the jit cache key (hashable).

    ``layers``: (edges, fragments, slots) of the visible layer and of the (shared) light layer
    size; renderers with equal specs share one compiled image function.
    """

    height: int
    width: int
    n_planes: int
    n_vertices: int
    layers: tuple[tuple[int, int, int], ...]
    coverage: AbstractCoverage
    bumps: tuple[BumpSpec, ...]
    shading_samples: int


class LayerGroup(eqx.Module):
    """L layers of equal padded size, stacked: their edges and fragments, the polygon of each
    fragment, and the sign of each fragment's image-space area where the topology was made
    (+1 / -1; 0 for padding and degenerate fragments) — a fragment whose sign flips has folded
    over, so the topology no longer holds."""

    edges: Int[Array, "L E 2"]
    edge_frag: Int[Array, "L E"]
    frag_polygon: Int[Array, "L F"]
    area_sign: Int[Array, "L F"]
    n_frag: int = eqx.field(static=True)
    height: int = eqx.field(static=True)
    width: int = eqx.field(static=True)
    n_slots: int = eqx.field(static=True)

    def layer(self, edges: Int[Array, "E 2"], edge_frag: Int[Array, " E"]) -> Layer:
        """The rasterizer's :class:`~jaxshade.rendering.raster.Layer` for one member's edges."""
        return Layer(edges, edge_frag, self.n_frag, self.height, self.width, self.n_slots)


class RenderArrays(eqx.Module):
    """All per-topology arrays of a render: planes, the visible layer (L = 1), the light
    layers (L = number of lights; ``None`` without lights), and each area light's samples
    and labelled visible parts (:class:`~jaxshade.rendering.area.AreaArrays`)."""

    planes: PlaneArrays
    visible: LayerGroup
    lit: LayerGroup | None
    areas: tuple[AreaArrays, ...] = ()
