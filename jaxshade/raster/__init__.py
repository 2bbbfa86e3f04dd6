"""Rasterizing one layer of disjoint polygon fragments into per-pixel coverage (JAX).

``exact``: the box-filtered area of every fragment in every pixel, sparse over the cells its
boundary crosses, differentiable in the vertex positions. ``ssK``: K x K point samples per
pixel (zero gradient). Conventions: ``docs/conventions.md``; image model:
``shared/spec/image-model.md``.
"""

from ._layout import LayerEdges as LayerEdges
from ._layout import bucket_size as bucket_size
from ._layout import count_slots as count_slots
from ._layout import count_supersample_slots as count_supersample_slots
from ._layout import layer_from_rings as layer_from_rings
from .exact import LayerCoverage as LayerCoverage
from .exact import coverage_image as coverage_image
from .exact import dense_coverage_debug as dense_coverage_debug
from .exact import exact_coverage as exact_coverage
from .strategy import AbstractCoverage as AbstractCoverage
from .strategy import ExactCoverage as ExactCoverage
from .strategy import SupersampledCoverage as SupersampledCoverage
from .strategy import parse_coverage as parse_coverage
from .supersample import SampledCoverage as SampledCoverage
from .supersample import supersampled_coverage as supersampled_coverage
from .supersample import supersampled_coverage_image as supersampled_coverage_image
from .supersample import supersampled_ids as supersampled_ids
