"""Targets for bump-table fits, rendered at a known table (tests and experiments).

The scenes are :mod:`jaxshade.scene.bump_plane`'s; the renders are the JAX path's, in float64.
"""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp
import numpy as np

from ..rendering import Renderer
from ..scene.bump_plane import with_table
from ..scene.model import Scene


def one_light_targets(scene: Scene, table: np.ndarray, material: str = "bumps") -> list:
    """One float64 (H, W, 3) render per light of ``scene`` with ``table``, each light alone
    plus ambient: the targets of a photometric-stereo bump fit."""
    s = with_table(scene, table, material)
    out = []
    for light in s.lights:
        one = dataclasses.replace(s, lights=(light,))
        r = Renderer(one, dtype=jnp.float64)
        out.append(np.asarray(r(r.params0), dtype=np.float64))
    return out
