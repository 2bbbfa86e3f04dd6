"""The reference path: an exact, non-differentiable renderer in numpy + shapely.

The yardstick for the JAX renderer (``docs/image-model.md``, written independently: it
shares no geometry or shading code with :mod:`jaxshade.render`). Slow and meant to be read.
"""

from .render import Fragment as Fragment
from .render import fragments_from_topology as fragments_from_topology
from .render import render_fragments as render_fragments
from .render import render_reference as render_reference
from .render import resolve_lights as resolve_lights
