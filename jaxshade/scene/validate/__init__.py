"""Validation of `jaxshade.scene/1` documents and scenes (``docs/scene-format.md``).

Two passes, both raising :class:`jaxshade.errors.SceneError` with a one-line message
``<file>: <where>: <rule broken, with the offending value>``, e.g.
``cube.json: object 'box' polygon 3: not planar: vertex 2 is 0.013 from the best-fit plane
(tolerance 5.2e-09)``:

* :func:`check_document` (:mod:`.structure`): the JSON structure before anything is built.
* :func:`validate_scene` (:mod:`.scene`): a built :class:`~jaxshade.scene.Scene` (from a file or
  from :mod:`jaxshade.scene.generators`): value ranges and the camera (:mod:`.values`), each
  polygon's arrays (:mod:`.polygons`), then one function per geometric polygon rule
  (:mod:`.geometry`, on the shared plane fits of :mod:`.planes`).

:func:`scene_warnings` (:mod:`.scene`) lists what is valid but likely a mistake (an area
light facing away from every polygon): the command line prints them, nothing raises.

Caps and tolerances live in :mod:`.limits` (read there at call time: patch
``jaxshade.scene.validate.limits.MAX_VERTICES`` to lower the cap); message formatting in
:mod:`.messages`. The run time is bounded by the vertex cap. Nothing is repaired here.
"""

from __future__ import annotations

from . import limits as limits
from .messages import fail as fail
from .messages import json_type as _json_type  # noqa: F401 (tests name JSON types with it)
from .scene import scene_warnings as scene_warnings
from .scene import validate_scene as validate_scene
from .structure import check_document as check_document

__all__ = ["check_document", "validate_scene", "scene_warnings", "fail", "limits"]
