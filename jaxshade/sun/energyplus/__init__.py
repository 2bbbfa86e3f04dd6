"""EnergyPlus models in, EnergyPlus shading out (``docs/energyplus.md``).

:func:`import_idf` reads an ``.idf`` (through EnergyPlus's own converter) or ``.epJSON`` model
as a scene with one object per EnergyPlus surface; :func:`energyplus_surfaces` gives the
surfaces themselves in world coordinates; :func:`handover_idf` writes the IDF objects that make
EnergyPlus apply a sun study's ``Schedule:File:Shading`` CSV; :func:`energyplus_shading_suns`
is the sun EnergyPlus shades with (not the one it reports).
"""

from ._geometry import EnergyPlusSurface as EnergyPlusSurface
from ._handover import handover_idf as handover_idf
from ._read import energyplus_binary as energyplus_binary
from ._read import is_model_path as is_model_path
from ._read import read_model as read_model
from ._scene import energyplus_surfaces as energyplus_surfaces
from ._scene import exterior_names as exterior_names
from ._scene import import_idf as import_idf
from ._scene import model_site as model_site
from ._scene import surfaces_scene as surfaces_scene
from ._sun import energyplus_reported_suns as energyplus_reported_suns
from ._sun import energyplus_shading_suns as energyplus_shading_suns
from ._sun import energyplus_suns_at as energyplus_suns_at
from ._surfaces import model_surfaces as model_surfaces
