"""jaxshade: differentiable object-space polygon shadows and bump mapping in JAX.

The public API, in pipeline order: scene model and I/O → exact topology (shadows and
visibility, numpy + shapely) → differentiable rendering (JAX: geometry, coverage, shading, bump
mapping) → fitting (optimistix). The reference path (numpy + shapely, independent of the JAX
code) is :mod:`jaxshade.reference`.

The names are loaded lazily (PEP 562): ``import jaxshade`` imports nothing heavy, and a name
imports its module on first use, so the JAX-free work (reading and checking scenes, shadows,
areas, the reference render) never imports JAX or optimistix (``shared/spec/cli.md``).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

# public name -> the module (relative to this package) that defines it, in pipeline order
_LAZY: dict[str, str] = {
    # errors: one base class over the five
    "JaxshadeError": ".errors",
    "SceneError": ".errors",
    "InputError": ".errors",
    "TopologyError": ".errors",
    "SingularVertexError": ".errors",
    "FitError": ".errors",
    # scene model and I/O
    "Bump": ".scene",
    "Camera": ".scene",
    "DirectionalLight": ".scene",
    "Material": ".scene",
    "PointLight": ".scene",
    "Polygon": ".scene",
    "Scene": ".scene",
    "SceneObject": ".scene",
    "load_scene": ".io",
    "save_scene": ".io",
    "scene_from_dict": ".io",
    "scene_to_dict": ".io",
    "validate_scene": ".validate",
    "demo_scene": ".generators",
    "site_scene": ".generators",
    "site_scene_with_polygons": ".generators",
    # exact topology: shadows in object space, camera visibility, plane labels
    "Topology": ".topology",
    "compute_shadows": ".topology",
    "compute_topology": ".topology",
    "compute_view": ".topology",
    "lit_areas": ".topology",
    "polygon_areas": ".topology",
    "areas_document": ".topology.measure",
    "recompute_vertices": ".topology",
    "shadowed_scene": ".topology",
    # differentiable rendering (JAX)
    "enable_compilation_cache": ".compile_cache",
    "CameraParams": ".params",
    "DirectionalLightParams": ".params",
    "PointLightParams": ".params",
    "RenderParams": ".params",
    "params_from_scene": ".params",
    "scene_with_params": ".params",
    "ObjectMotion": ".params",
    "moved_scene": ".rigid",
    # differentiable lit areas (JAX): derivatives w.r.t. lights and object motions
    "LitAreas": ".lit_area",
    "differentiable_lit_areas": ".lit_area",
    "lit_area_gradients": ".lit_area",
    "AbstractCoverage": ".raster",
    "ExactCoverage": ".raster",
    "SupersampledCoverage": ".raster",
    "parse_coverage": ".raster",
    "Renderer": "._render",
    "render": "._render",
    "bump_normal": ".bump",
    "filter_table": ".bump",
    "lookup": ".bump",
    "perturbed_normal": ".bump",
    "patterns": ".patterns",  # a module
    # fitting (optimistix)
    "FitResult": "._fit",
    "StepInfo": "._fit",
    "cramer_rao": "._fit",
    "cramer_rao_bound": "._fit",
    "default_solver": "._fit",
    "fit": "._fit",
    "clear_caches": "._fit",
    "select_ambient": "._fit",
    "select_bump_table": "._fit",
    "select_light_direction": "._fit",
    "select_light_intensity": "._fit",
    "select_light_position": "._fit",
    "StackedModel": "._fit",
    "build_problem": "._fit",
    "null_modes": "._fit",
    "remove_null": "._fit",
    "select_lights": "._fit.select_joint",
    "select_many": "._fit.select_joint",
    "estimate_noise_sigma": "._fit.verdict",
    "search_fit": "._fit.search",
    "AutoSearch": "._fit.search",
    "GlobalSearch": "._fit.search",
    "LocalSearch": "._fit.search",
    "SearchResult": "._fit.search",
    "Progress": ".progress",
    # reference path and outputs
    "render_reference": ".reference",
    "hidden_line_svg": ".svg",
    "write_image": ".imagefile",
}

__all__ = list(_LAZY)
_SUBMODULES = frozenset({"patterns"})  # names that are modules, not attributes of one


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    mod = importlib.import_module(module, __name__)
    value = mod if name in _SUBMODULES else getattr(mod, name)
    globals()[name] = value  # later lookups skip this function
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


if TYPE_CHECKING:  # the same names, eagerly, for type checkers and IDEs
    from . import patterns as patterns
    from ._fit import (
        FitResult as FitResult,
        StackedModel as StackedModel,
        StepInfo as StepInfo,
        build_problem as build_problem,
        clear_caches as clear_caches,
        cramer_rao as cramer_rao,
        cramer_rao_bound as cramer_rao_bound,
        default_solver as default_solver,
        fit as fit,
        null_modes as null_modes,
        remove_null as remove_null,
        select_ambient as select_ambient,
        select_bump_table as select_bump_table,
        select_light_direction as select_light_direction,
        select_light_intensity as select_light_intensity,
        select_light_position as select_light_position,
    )
    from ._fit.search import (
        AutoSearch as AutoSearch,
        GlobalSearch as GlobalSearch,
        LocalSearch as LocalSearch,
        SearchResult as SearchResult,
        search_fit as search_fit,
    )
    from ._fit.select_joint import select_lights as select_lights, select_many as select_many
    from ._fit.verdict import estimate_noise_sigma as estimate_noise_sigma
    from ._render import Renderer as Renderer, render as render
    from .bump import (
        bump_normal as bump_normal,
        filter_table as filter_table,
        lookup as lookup,
        perturbed_normal as perturbed_normal,
    )
    from .compile_cache import enable_compilation_cache as enable_compilation_cache
    from .errors import (
        FitError as FitError,
        InputError as InputError,
        JaxshadeError as JaxshadeError,
        SceneError as SceneError,
        SingularVertexError as SingularVertexError,
        TopologyError as TopologyError,
    )
    from .generators import (
        demo_scene as demo_scene,
        site_scene as site_scene,
        site_scene_with_polygons as site_scene_with_polygons,
    )
    from .imagefile import write_image as write_image
    from .io import (
        load_scene as load_scene,
        save_scene as save_scene,
        scene_from_dict as scene_from_dict,
        scene_to_dict as scene_to_dict,
    )
    from .lit_area import (
        LitAreas as LitAreas,
        differentiable_lit_areas as differentiable_lit_areas,
        lit_area_gradients as lit_area_gradients,
    )
    from .params import (
        CameraParams as CameraParams,
        DirectionalLightParams as DirectionalLightParams,
        ObjectMotion as ObjectMotion,
        PointLightParams as PointLightParams,
        RenderParams as RenderParams,
        params_from_scene as params_from_scene,
        scene_with_params as scene_with_params,
    )
    from .progress import Progress as Progress
    from .raster import (
        AbstractCoverage as AbstractCoverage,
        ExactCoverage as ExactCoverage,
        SupersampledCoverage as SupersampledCoverage,
        parse_coverage as parse_coverage,
    )
    from .reference import render_reference as render_reference
    from .rigid import moved_scene as moved_scene
    from .scene import (
        Bump as Bump,
        Camera as Camera,
        DirectionalLight as DirectionalLight,
        Material as Material,
        PointLight as PointLight,
        Polygon as Polygon,
        Scene as Scene,
        SceneObject as SceneObject,
    )
    from .svg import hidden_line_svg as hidden_line_svg
    from .topology import (
        Topology as Topology,
        compute_shadows as compute_shadows,
        compute_topology as compute_topology,
        compute_view as compute_view,
        lit_areas as lit_areas,
        polygon_areas as polygon_areas,
        recompute_vertices as recompute_vertices,
        shadowed_scene as shadowed_scene,
    )
    from .topology.measure import areas_document as areas_document
