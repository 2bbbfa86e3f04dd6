"""End-to-end fuzzing of the pipeline: random scene documents through load, topology, the
reference image and (sampled) the JAX image and its gradient.

* :mod:`.draw`: the :class:`Draw` protocol (numpy :class:`RngDraw`, hypothesis :class:`HypDraw`);
* :mod:`.scenes`: the generators (:data:`GENERATORS`, :func:`gen_piercing`,
  :func:`gen_grazing`) and valid perturbations of the data scenes (:func:`perturb`);
* :mod:`.corrupt`: documents every reading of the format rejects (:func:`corrupt`);
* :mod:`.cases`: one case end to end (:func:`run_case`, :func:`make_case`) and its checks.

Used by ``tests/test_pipeline_fuzz.py`` (hypothesis, shrinking) and
``experiments/fuzz_campaign.py`` (seeded, resumable, 100,000 cases).
"""

from .cases import (
    FUZZ_MIN_SIZES,
    ZERO_EDGE,
    CaseFailure,
    CaseResult,
    JaxChecker,
    check_topology,
    make_case,
    run_case,
    shortest_ring_edge,
)
from .corrupt import CORRUPTIONS, corrupt
from .draw import Draw, HypDraw, RngDraw
from .scenes import (
    DATA,
    GENERATORS,
    HEAVY_SCENES,
    LIGHT_SCENES,
    SIZE,
    box_docs,
    data_doc,
    gen_boxes,
    gen_concave_holes,
    gen_grazing,
    gen_piercing,
    gen_quads,
    perturb,
    quad_doc,
)

__all__ = [
    "CORRUPTIONS",
    "CaseFailure",
    "CaseResult",
    "DATA",
    "Draw",
    "FUZZ_MIN_SIZES",
    "GENERATORS",
    "HEAVY_SCENES",
    "HypDraw",
    "JaxChecker",
    "LIGHT_SCENES",
    "RngDraw",
    "SIZE",
    "ZERO_EDGE",
    "box_docs",
    "check_topology",
    "corrupt",
    "data_doc",
    "gen_boxes",
    "gen_concave_holes",
    "gen_grazing",
    "gen_piercing",
    "gen_quads",
    "make_case",
    "perturb",
    "quad_doc",
    "run_case",
    "shortest_ring_edge",
]
