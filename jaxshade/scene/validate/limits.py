"""Caps and tolerances of the scene format (``docs/scene-format.md``).

The checks read these as ``limits.NAME`` at call time, so a test may lower a cap with
``monkeypatch.setattr(jaxshade.scene.validate.limits, "MAX_VERTICES", 1000)``.
"""

from __future__ import annotations

MAX_VERTICES = 1_000_000  # all rings of all polygons (and lit detail) together
MAX_COORD = 1e12  # |x| above this is rejected: float64 geometry there has no usable precision
MAX_IMAGE_SIDE = 8192
MAX_TABLE_ENTRIES = 16_777_216  # 4096 x 4096
REL_TOL = 1e-9  # planarity / area / repeated-vertex tolerance, relative to the scene diagonal
BUMP_MODES = ("blinn", "scale_invariant")
LIGHT_TYPES = ("point", "directional", "area")
