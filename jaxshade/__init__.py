"""jaxshade: differentiable object-space polygon shadows and bump mapping in JAX.

The public API, in pipeline order: scene model and I/O → exact topology (shadows and
visibility, numpy + shapely) → differentiable rendering (JAX: geometry, coverage, shading, bump
mapping) → fitting (optimistix). The reference path (numpy + shapely, independent of the JAX
code) is :mod:`jaxshade.reference`.
"""

# scene model and I/O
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
from .io import (
    load_scene as load_scene,
    save_scene as save_scene,
    scene_from_dict as scene_from_dict,
    scene_to_dict as scene_to_dict,
)
from .validate import validate_scene as validate_scene
from .generators import (
    demo_scene as demo_scene,
    site_scene as site_scene,
    site_scene_with_polygons as site_scene_with_polygons,
)

# exact topology: shadows in object space, camera visibility, plane labels
from .topology import (
    Topology as Topology,
    TopologyError as TopologyError,
    compute_shadows as compute_shadows,
    compute_topology as compute_topology,
    compute_view as compute_view,
    lit_areas as lit_areas,
    polygon_areas as polygon_areas,
    recompute_vertices as recompute_vertices,
    shadowed_scene as shadowed_scene,
)

# differentiable rendering
from .params import (
    CameraParams as CameraParams,
    DirectionalLightParams as DirectionalLightParams,
    PointLightParams as PointLightParams,
    RenderParams as RenderParams,
    params_from_scene as params_from_scene,
    scene_with_params as scene_with_params,
)
from .raster import (
    AbstractCoverage as AbstractCoverage,
    ExactCoverage as ExactCoverage,
    SupersampledCoverage as SupersampledCoverage,
    parse_coverage as parse_coverage,
)
from ._render import Renderer as Renderer, render as render
from .bump import (
    bump_normal as bump_normal,
    filter_table as filter_table,
    lookup as lookup,
    perturbed_normal as perturbed_normal,
)
from . import patterns as patterns

# fitting
from ._fit import (
    FitResult as FitResult,
    cramer_rao as cramer_rao,
    default_solver as default_solver,
    fit as fit,
    select_ambient as select_ambient,
    select_bump_table as select_bump_table,
    select_light_direction as select_light_direction,
    select_light_intensity as select_light_intensity,
    select_light_position as select_light_position,
)

# reference path and outputs
from .reference import render_reference as render_reference
from .svg import hidden_line_svg as hidden_line_svg
from .imagefile import write_image as write_image

__version__ = "0.1.0"
