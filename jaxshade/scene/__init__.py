"""The scene: what is lit and seen, as `jaxshade.scene/1` documents describe it.

* :mod:`.model`: the scene model (numpy, float64, immutable): :class:`Scene`, :class:`Polygon`,
  :class:`SceneObject`, :class:`Material`, :class:`Bump`, the lights and :class:`Camera`;
* :mod:`.document`: reading and writing documents (``load_scene``, ``save_scene``);
* :mod:`.validate`: the checks every scene passes, with one-line messages naming the place;
* :mod:`.rigid`: rigid motions of objects (numpy);
* :mod:`.generators`, :mod:`.periodic`, :mod:`.bump_plane`, :mod:`.penumbra`: scenes built
  in code (boxes and sites; periodic occluders; the bump-fit plane; area-light scenes);
  :mod:`.patterns`: bump tables (Blinn's patterns).

Importing this package imports the model only (numpy); the other modules load when named.
The format itself is ``docs/scene-format.md``.
"""

from .model import FORMAT as FORMAT
from .model import Bump as Bump
from .model import Camera as Camera
from .model import DirectionalLight as DirectionalLight
from .model import Light as Light
from .model import LitRegion as LitRegion
from .model import Material as Material
from .model import PointLight as PointLight
from .model import Polygon as Polygon
from .model import Scene as Scene
from .model import SceneObject as SceneObject
