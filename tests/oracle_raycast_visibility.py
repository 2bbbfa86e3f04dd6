"""Old home of the ray-casting visibility oracle and the scene builders, kept for the test
files that still import from here. New code imports the oracle from
:mod:`jaxshade.testing.visibility_oracle` and the builders from ``tests/builders.py``."""

from builders import box, make_scene, poly, quad

from jaxshade.testing.visibility_oracle import (
    GRAZING,
    Flat,
    blocked,
    covered_by_lower_coplanar,
    flats,
    in_rings,
    oracle_check,
    sample_on,
    source_side,
)

__all__ = ["GRAZING", "Flat", "blocked", "box", "covered_by_lower_coplanar", "flats", "in_rings",
           "make_scene", "oracle_check", "poly", "quad", "sample_on", "source_side"]
