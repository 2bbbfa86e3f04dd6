"""The differentiable renderer, in three modules named after what they hold:

- :mod:`.prepare`: static preparation (numpy): topology → padded typed arrays, the jit key;
- :mod:`.image`: the traced image function (one jitted program per size bucket) and the
  traced :class:`~jaxshade.rendering.image.Validity` report;
- :mod:`.renderer`: :class:`Renderer` (the public class) and :func:`render`;
- :mod:`.arrays`: the typed data passed between them.
"""

from .arrays import RenderArrays as RenderArrays
from .arrays import RenderSpec as RenderSpec
from .image import TRACE_COUNT as TRACE_COUNT
from .image import Validity as Validity
from .renderer import SLOT_MARGIN as SLOT_MARGIN
from .renderer import Renderer as Renderer
from .renderer import render as render

__all__ = ["Renderer", "RenderArrays", "RenderSpec", "SLOT_MARGIN", "TRACE_COUNT", "Validity",
           "render"]
