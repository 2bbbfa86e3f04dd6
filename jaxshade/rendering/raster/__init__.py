"""Rasterizing one layer of disjoint polygon fragments into per-pixel coverage (JAX).

A :class:`Layer` holds a layer's static structure (edges, their fragments, the static sizes);
the vertex positions ``xy`` travel separately. A coverage strategy (:class:`ExactCoverage`,
:class:`SupersampledCoverage`) sizes a layer once in numpy (``sized``) and computes its coverage
under ``jit`` (``layer_coverage``). ``exact``: the box-filtered area of every fragment in every
pixel, sparse over the cells its boundary crosses, differentiable in the vertex positions.
``ssK``: K x K point samples per pixel (zero gradient). Conventions: ``docs/conventions.md``;
image model: ``docs/image-model.md``.
"""

from ._layout import count_slots as count_slots
from ._layout import count_supersample_slots as count_supersample_slots
from ._winding import signed_areas as signed_areas
from .exact import LayerCoverage as LayerCoverage
from .exact import coverage_image as coverage_image
from .exact import dense_coverage_debug as dense_coverage_debug
from .exact import exact_coverage as exact_coverage
from .layer import AbstractLayerCoverage as AbstractLayerCoverage
from .layer import Layer as Layer
from .layer import bucket_size as bucket_size
from .layer import layer_from_rings as layer_from_rings
from .strategy import AbstractCoverage as AbstractCoverage
from .strategy import ExactCoverage as ExactCoverage
from .strategy import SupersampledCoverage as SupersampledCoverage
from .strategy import parse_coverage as parse_coverage
from .supersample import SampledCoverage as SampledCoverage
from .supersample import supersampled_coverage as supersampled_coverage
from .supersample import supersampled_coverage_image as supersampled_coverage_image
from .supersample import supersampled_ids as supersampled_ids
