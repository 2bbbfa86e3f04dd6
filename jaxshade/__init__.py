"""jaxshade: differentiable object-space polygon shadows and bump mapping in JAX.

The public API, in pipeline order: scene model and I/O, topology (exact shadows), rendering,
bump mapping, fitting.
"""

from .scene import (
    Bump as Bump,
    Camera as Camera,
    DirectionalLight as DirectionalLight,
    Material as Material,
    PointLight as PointLight,
    Polygon as Polygon,
    Scene as Scene,
    SceneError as SceneError,
    SceneObject as SceneObject,
)

__version__ = "0.1.0"
