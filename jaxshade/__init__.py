"""jaxshade: differentiable object-space polygon shadows and bump mapping in JAX.

The public API, in pipeline order: scene model and I/O → exact topology (shadows and
visibility, numpy + shapely) → differentiable rendering (JAX: geometry, coverage, shading, bump
mapping) → fitting (optimistix). The reference path (numpy + shapely, independent of the JAX
code) is :mod:`jaxshade.reference`.

The names are loaded lazily (PEP 562): ``import jaxshade`` imports nothing heavy, and a name
imports its module on first use, so the JAX-free work (reading and checking scenes, shadows,
areas, the reference render) never imports JAX or optimistix (``docs/cli.md``).
"""

import importlib as _importlib
from typing import TYPE_CHECKING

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
    "Bump": ".scene.model",
    "Camera": ".scene.model",
    "DirectionalLight": ".scene.model",
    "AreaLight": ".scene.model",
    "Material": ".scene.model",
    "PointLight": ".scene.model",
    "Polygon": ".scene.model",
    "Scene": ".scene.model",
    "SceneObject": ".scene.model",
    "load_scene": ".scene.document",
    "save_scene": ".scene.document",
    "scene_from_dict": ".scene.document",
    "scene_to_dict": ".scene.document",
    "validate_scene": ".scene.validate",
    "demo_scene": ".scene.generators",
    "site_scene": ".scene.generators",
    "site_scene_with_polygons": ".scene.generators",
    # scenes built in code: polygons, solids, a material, a camera that frames them
    "quad": ".scene.generators",
    "box": ".scene.generators",
    "floor": ".scene.generators",
    "uv_sphere": ".scene.generators",
    "material": ".scene.generators",
    "make_scene": ".scene.generators",
    "look_at_bounds": ".scene.generators",
    # exact topology: shadows in object space, camera visibility, plane labels
    "Topology": ".topology",
    "compute_shadows": ".topology",
    "visible_parts": ".topology.emitter",
    "VisibleParts": ".topology.emitter",
    "fully_lit_parts": ".topology.emitter",
    "compute_topology": ".topology",
    "compute_view": ".topology",
    "lit_areas": ".topology",
    "polygon_areas": ".topology",
    "areas_document": ".topology.measure",
    "detect_events": ".topology.events",
    "TopologyEvent": ".topology.events",
    "OneSidedDerivative": ".topology.events",
    "TopologyEventWarning": ".topology.events",
    "recompute_vertices": ".topology",
    "shadowed_scene": ".topology",
    # differentiable rendering (JAX)
    "enable_compilation_cache": ".compilation.cache",
    "CameraParams": ".rendering.params",
    "DirectionalLightParams": ".rendering.params",
    "AreaLightParams": ".rendering.params",
    "PointLightParams": ".rendering.params",
    "RenderParams": ".rendering.params",
    "params_from_scene": ".rendering.params",
    "scene_with_params": ".rendering.params",
    "ObjectMotion": ".rendering.params",
    "moved_scene": ".scene.rigid",
    # differentiable lit areas (JAX): derivatives w.r.t. lights and object motions
    "LitAreas": ".rendering.lit_area",
    "differentiable_lit_areas": ".rendering.lit_area",
    "lit_area_gradients": ".rendering.lit_area",
    "lit_area_derivatives": ".rendering.lit_area",
    "LitAreaDerivatives": ".rendering.lit_area",
    "AbstractCoverage": ".rendering.raster",
    "ExactCoverage": ".rendering.raster",
    "SupersampledCoverage": ".rendering.raster",
    "parse_coverage": ".rendering.raster",
    "Renderer": ".rendering",
    "render": ".rendering",
    "bump_normal": ".rendering.bump",
    "filter_table": ".rendering.bump",
    "lookup": ".rendering.bump",
    "perturbed_normal": ".rendering.bump",
    "patterns": ".scene.patterns",  # a module
    # fitting (optimistix)
    "FitResult": ".fitting",
    "StepInfo": ".fitting",
    "cramer_rao": ".fitting",
    "cramer_rao_bound": ".fitting",
    "default_solver": ".fitting",
    "fit": ".fitting",
    "clear_caches": ".fitting",
    "select_ambient": ".fitting",
    "select_bump_table": ".fitting",
    "select_light_direction": ".fitting",
    "select_light_intensity": ".fitting",
    "select_light_position": ".fitting",
    "select_area_light": ".fitting",
    "StackedModel": ".fitting",
    "build_problem": ".fitting",
    "null_modes": ".fitting",
    "remove_null": ".fitting",
    "select_lights": ".fitting.select_joint",
    "select_many": ".fitting.select_joint",
    "trade_offs": ".fitting.trade_offs",
    "TradeOffs": ".fitting.trade_offs",
    "estimate_noise_sigma": ".fitting.verdict",
    "search_fit": ".fitting.search",
    "AutoSearch": ".fitting.search",
    "GlobalSearch": ".fitting.search",
    "LocalSearch": ".fitting.search",
    "SearchResult": ".fitting.search",
    # the commands' Python twins: a bump table with what the images determine, an object's pose
    "fit_bump_table": ".fitting.bump_min_norm",
    "BumpFit": ".fitting.bump_min_norm",
    "fit_object": ".fitting.object_fit",
    "ObjectFit": ".fitting.object_fit",
    "Progress": ".io.progress",
    # sun studies (no JAX): sunlit fractions over a period, in this process or on Dask
    "sun_study": ".sun",
    "SunStudy": ".sun",
    "InProcess": ".sun",
    "DaskCluster": ".sun",
    "parse_time": ".sun",
    # EnergyPlus models in, EnergyPlus shading out (no JAX)
    "import_idf": ".sun.energyplus",
    "energyplus_surfaces": ".sun.energyplus",
    "EnergyPlusSurface": ".sun.energyplus",
    "handover_idf": ".sun.energyplus",
    # reference path and outputs
    "render_reference": ".reference",
    "hidden_line_svg": ".reference.svg",
    "write_image": ".io.images",
}

__all__ = list(_LAZY)
_SUBMODULES = frozenset({"patterns"})  # names that are modules, not attributes of one


def __getattr__(name: str) -> object:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    mod = _importlib.import_module(module, __name__)
    value = mod if name in _SUBMODULES else getattr(mod, name)
    globals()[name] = value  # later lookups skip this function
    return value


def __dir__() -> list[str]:
    """The public names (and the subpackages already imported), not this module's helpers."""
    loaded = {k for k, v in globals().items() if type(v) is type(_importlib)} - {"_importlib"}
    return sorted(set(__all__) | {"__version__"} | loaded)


if TYPE_CHECKING:  # the same names, eagerly, for type checkers and IDEs
    from .compilation.cache import enable_compilation_cache as enable_compilation_cache
    from .errors import (
        FitError as FitError,
        InputError as InputError,
        JaxshadeError as JaxshadeError,
        SceneError as SceneError,
        SingularVertexError as SingularVertexError,
        TopologyError as TopologyError,
    )
    from .fitting import (
        build_problem as build_problem,
        clear_caches as clear_caches,
        cramer_rao as cramer_rao,
        cramer_rao_bound as cramer_rao_bound,
        default_solver as default_solver,
        fit as fit,
        FitResult as FitResult,
        null_modes as null_modes,
        remove_null as remove_null,
        select_ambient as select_ambient,
        select_area_light as select_area_light,
        select_bump_table as select_bump_table,
        select_light_direction as select_light_direction,
        select_light_intensity as select_light_intensity,
        select_light_position as select_light_position,
        StackedModel as StackedModel,
        StepInfo as StepInfo,
    )
    from .fitting.bump_min_norm import BumpFit as BumpFit, fit_bump_table as fit_bump_table
    from .fitting.object_fit import fit_object as fit_object, ObjectFit as ObjectFit
    from .fitting.search import (
        AutoSearch as AutoSearch,
        GlobalSearch as GlobalSearch,
        LocalSearch as LocalSearch,
        search_fit as search_fit,
        SearchResult as SearchResult,
    )
    from .fitting.select_joint import select_lights as select_lights, select_many as select_many
    from .fitting.trade_offs import trade_offs as trade_offs, TradeOffs as TradeOffs
    from .fitting.verdict import estimate_noise_sigma as estimate_noise_sigma
    from .io.images import write_image as write_image
    from .io.progress import Progress as Progress
    from .reference import render_reference as render_reference
    from .reference.svg import hidden_line_svg as hidden_line_svg
    from .rendering import render as render, Renderer as Renderer
    from .rendering.bump import (
        bump_normal as bump_normal,
        filter_table as filter_table,
        lookup as lookup,
        perturbed_normal as perturbed_normal,
    )
    from .rendering.lit_area import (
        differentiable_lit_areas as differentiable_lit_areas,
        lit_area_derivatives as lit_area_derivatives,
        lit_area_gradients as lit_area_gradients,
        LitAreaDerivatives as LitAreaDerivatives,
        LitAreas as LitAreas,
    )
    from .rendering.params import (
        AreaLightParams as AreaLightParams,
        CameraParams as CameraParams,
        DirectionalLightParams as DirectionalLightParams,
        ObjectMotion as ObjectMotion,
        params_from_scene as params_from_scene,
        PointLightParams as PointLightParams,
        RenderParams as RenderParams,
        scene_with_params as scene_with_params,
    )
    from .rendering.raster import (
        AbstractCoverage as AbstractCoverage,
        ExactCoverage as ExactCoverage,
        parse_coverage as parse_coverage,
        SupersampledCoverage as SupersampledCoverage,
    )
    from .scene.document import (
        load_scene as load_scene,
        save_scene as save_scene,
        scene_from_dict as scene_from_dict,
        scene_to_dict as scene_to_dict,
    )
    from .scene.generators import (
        box as box,
        demo_scene as demo_scene,
        floor as floor,
        look_at_bounds as look_at_bounds,
        make_scene as make_scene,
        material as material,
        quad as quad,
        site_scene as site_scene,
        site_scene_with_polygons as site_scene_with_polygons,
        uv_sphere as uv_sphere,
    )
    from .scene.model import (
        AreaLight as AreaLight,
        Bump as Bump,
        Camera as Camera,
        DirectionalLight as DirectionalLight,
        Material as Material,
        PointLight as PointLight,
        Polygon as Polygon,
        Scene as Scene,
        SceneObject as SceneObject,
    )
    from .scene import patterns as patterns
    from .scene.rigid import moved_scene as moved_scene
    from .scene.validate import validate_scene as validate_scene
    from .sun import (
        DaskCluster as DaskCluster,
        InProcess as InProcess,
        parse_time as parse_time,
        sun_study as sun_study,
        SunStudy as SunStudy,
    )
    from .sun.energyplus import (
        energyplus_surfaces as energyplus_surfaces,
        EnergyPlusSurface as EnergyPlusSurface,
        handover_idf as handover_idf,
        import_idf as import_idf,
    )
    from .topology import (
        compute_shadows as compute_shadows,
        compute_topology as compute_topology,
        compute_view as compute_view,
        lit_areas as lit_areas,
        polygon_areas as polygon_areas,
        recompute_vertices as recompute_vertices,
        shadowed_scene as shadowed_scene,
        Topology as Topology,
    )
    from .topology.emitter import (
        fully_lit_parts as fully_lit_parts,
        visible_parts as visible_parts,
        VisibleParts as VisibleParts,
    )
    from .topology.events import (
        detect_events as detect_events,
        OneSidedDerivative as OneSidedDerivative,
        TopologyEvent as TopologyEvent,
        TopologyEventWarning as TopologyEventWarning,
    )
    from .topology.measure import areas_document as areas_document
