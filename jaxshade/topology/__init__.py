"""Exact object-space shadows and camera visibility with plane-labelled fragments.

See ``docs/topology.md``. The contract (planes, fragments) is in :mod:`.types`.
"""

from .measure import fragment_polygons as fragment_polygons
from .measure import lit_areas as lit_areas
from .measure import polygon_areas as polygon_areas
from .measure import shadowed_scene as shadowed_scene
from .pipeline import compute_shadows as compute_shadows
from .pipeline import compute_topology as compute_topology
from .pipeline import compute_view as compute_view
from .recompute import SingularVertexError as SingularVertexError
from .recompute import plane_equations as plane_equations
from .recompute import recompute_vertices as recompute_vertices
from .types import FIXED as FIXED
from .types import LIT as LIT
from .types import NEAR as NEAR
from .types import SHADOW as SHADOW
from .types import SIGHT as SIGHT
from .types import VISIBLE as VISIBLE
from .types import VISLIT as VISLIT
from .types import Planes as Planes
from .types import Topology as Topology
from .types import TopologyError as TopologyError
