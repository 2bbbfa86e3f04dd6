"""The continuous parameters of a render: a pytree you can differentiate and fit.

Everything the image depends on continuously — and that a research script may want to fit —
lives here; the discrete structure (which polygons shade which) lives in the topology. Select
what to differentiate with a function, ``eqx.tree_at``-style::

    p = params_from_scene(scene)
    p = eqx.tree_at(lambda p: p.lights[0].position, p, jnp.array([1.0, 2.0, 3.0]))

Units: scene units for positions; intensity I of a point light gives irradiance I / d^2;
``fov_y_deg`` in degrees. Light order is the scene's.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..scene.model import AreaLight, DirectionalLight, PointLight, Scene

if TYPE_CHECKING:  # annotations only: strings, never evaluated (__future__)
    from jaxtyping import Array, Float


class PointLightParams(eqx.Module):
    position: Float[Array, "3"]
    intensity: Float[Array, ""]


class DirectionalLightParams(eqx.Module):
    direction: Float[Array, "3"]  # the way the light travels; any non-zero length
    irradiance: Float[Array, ""]


class AreaLightParams(eqx.Module):
    """An area light's continuous values (``docs/area-lights.md``).

    ``vertices`` (J, 3): its rings' vertices as the scene gives them (outer ring, then each
    hole), scene units; ``radiance`` L ≥ 0; and a motion of the whole emitter about
    ``centre`` (the outer ring's vertex centroid, fixed), the unknowns of ``fit-light``: its
    world vertices are ``centre + translation + exp(log_scale) · R(rotation) (vertices −
    centre)`` (:func:`jaxshade.rendering.area.emitter_vertices`), ``rotation`` an axis-angle
    vector in radians. The identity motion is zeros. ``ring_sizes`` (static): the vertex
    count of each ring; ``two_sided`` (static): it emits from both faces.
    """

    vertices: Float[Array, "J 3"]
    radiance: Float[Array, ""]
    translation: Float[Array, "3"]
    rotation: Float[Array, "3"]
    log_scale: Float[Array, ""]
    centre: Float[Array, "3"]
    ring_sizes: tuple[int, ...] = eqx.field(static=True)
    two_sided: bool = eqx.field(static=True, default=False)


LightParams = PointLightParams | DirectionalLightParams | AreaLightParams


class CameraParams(eqx.Module):
    eye: Float[Array, "3"]
    target: Float[Array, "3"]
    up: Float[Array, "3"]
    fov_y_deg: Float[Array, ""]


class ObjectMotion(eqx.Module):
    """A rigid motion with uniform scale of one object, about its vertex centroid ``centre``:
    x' = centre + translation + exp(log_scale) · R(rotation) (x − centre), ``rotation`` an
    axis-angle vector in radians (``jaxshade.rendering.motion.rotation_matrix``). The identity is
    zeros. ``centre`` (scene units) is the scene's, fixed: it is a leaf so that one compiled
    program serves every scene, not a parameter to fit."""

    translation: Float[Array, "3"]
    rotation: Float[Array, "3"]
    log_scale: Float[Array, ""]
    centre: Float[Array, "3"]


class RenderParams(eqx.Module):
    """All continuous inputs of :func:`jaxshade.render`.

    ``bump_tables[m]`` is the table of the m-th bump-mapped material, in the order of
    ``scene.materials`` restricted to materials with a bump (see ``Scene.bump_material_names``).
    ``motions``: empty (the scene's polygons as they are), or one :class:`ObjectMotion` per
    object in scene order (``params_from_scene(scene, motions=True)``).
    """

    lights: tuple[LightParams, ...]
    camera: CameraParams
    ambient: Float[Array, ""]
    background: Float[Array, ""]
    bump_tables: tuple[Float[Array, "h w"], ...] = ()
    motions: tuple[ObjectMotion, ...] = ()


def default_float(dtype=None) -> np.dtype:
    """``dtype`` as a numpy dtype; default JAX's default float (float64 with x64, else
    float32); float64 becomes float32 when x64 is off, as JAX would make it."""
    return np.dtype(jax.dtypes.canonicalize_dtype(jnp.float64 if dtype is None else dtype))


def bump_material_names(scene: Scene) -> tuple[str, ...]:
    """Names of the materials with a bump table, in the order used by ``bump_tables``
    (delegates to :meth:`jaxshade.scene.Scene.bump_material_names`)."""
    return scene.bump_material_names()


def params_from_scene(scene: Scene, dtype=None, *, motions: bool = False) -> RenderParams:
    """The scene's own parameter values as a :class:`RenderParams` pytree.

    ``dtype`` defaults to JAX's default float (float64 when x64 is enabled, else float32).
    ``motions``: also one identity :class:`ObjectMotion` per object (to differentiate or fit
    the objects' poses); without, ``motions`` is empty.
    """
    dtype = default_float(dtype)

    def arr(x):  # cast in numpy and device_put: compiles nothing (jnp.asarray would)
        return jax.device_put(np.asarray(x, dtype=np.float64).astype(dtype))

    lights = []
    for light in scene.lights:
        if isinstance(light, PointLight):
            lights.append(PointLightParams(arr(light.position), arr(light.intensity)))
        elif isinstance(light, DirectionalLight):
            lights.append(DirectionalLightParams(arr(light.direction), arr(light.irradiance)))
        elif isinstance(light, AreaLight):
            lights.append(area_light_params(light, arr))
        else:  # pragma: no cover - the loader only makes these three
            raise TypeError(f"params_from_scene: unknown light type {type(light).__name__}")
    cam = scene.camera
    camera = CameraParams(arr(cam.eye), arr(cam.target), arr(cam.up), arr(cam.fov_y_deg))
    tables = tuple(arr(scene.materials[n].bump.table) for n in scene.bump_material_names())
    return RenderParams(
        lights=tuple(lights),
        camera=camera,
        ambient=arr(scene.ambient),
        background=arr(scene.background),
        bump_tables=tables,
        motions=identity_motions(scene, dtype) if motions else (),
    )


def area_light_params(light: AreaLight, arr) -> AreaLightParams:
    """``light`` as :class:`AreaLightParams` at the identity motion (``arr``: numpy → leaf)."""
    rings = [np.asarray(r, dtype=np.float64) for r in light.rings]
    return AreaLightParams(
        vertices=arr(np.concatenate(rings)), radiance=arr(light.radiance),
        translation=arr(np.zeros(3)), rotation=arr(np.zeros(3)), log_scale=arr(0.0),
        centre=arr(rings[0].mean(axis=0)), ring_sizes=tuple(len(r) for r in rings),
        two_sided=bool(light.two_sided),
    )


def area_world_vertices(light: AreaLightParams) -> np.ndarray:
    """The world vertices (J, 3) of an area light's params, in numpy (concrete values): the
    motion applied (:func:`jaxshade.rendering.area.emitter_vertices` is the traced twin)."""
    from ..scene.rigid import rotation_matrix

    v = np.asarray(light.vertices, dtype=np.float64)
    c = np.asarray(light.centre, dtype=np.float64)
    rot = rotation_matrix(np.asarray(light.rotation, dtype=np.float64))
    s = float(np.exp(np.float64(light.log_scale)))
    return c + np.asarray(light.translation, dtype=np.float64) + s * (v - c) @ rot.T


def area_light_of(light: AreaLightParams, two_sided: bool | None = None) -> AreaLight:
    """The scene's :class:`~jaxshade.scene.model.AreaLight` at these params (numpy)."""
    v = area_world_vertices(light)
    starts = np.cumsum((0, *light.ring_sizes))
    rings = [v[a:b] for a, b in zip(starts[:-1], starts[1:], strict=True)]
    return AreaLight(vertices=rings[0], radiance=float(light.radiance), holes=tuple(rings[1:]),
                     two_sided=light.two_sided if two_sided is None else two_sided)  # fmt: skip


def identity_motions(scene: Scene, dtype=None) -> tuple[ObjectMotion, ...]:
    """One identity :class:`ObjectMotion` per object of ``scene`` (centres: vertex
    centroids, :func:`jaxshade.scene.rigid.object_centroid`)."""
    from ..scene.rigid import object_centroid

    dtype = default_float(dtype)

    def arr(x):
        return jax.device_put(np.asarray(x, dtype=np.float64).astype(dtype))

    return tuple(ObjectMotion(arr(np.zeros(3)), arr(np.zeros(3)), arr(0.0),
                              arr(object_centroid(o))) for o in scene.objects)  # fmt: skip


def with_motions(params: RenderParams, scene: Scene) -> RenderParams:
    """``params`` with identity motions for every object of ``scene`` when it has none."""
    if params.motions:
        return params
    return eqx.tree_at(lambda p: p.motions, params, identity_motions(scene, _leaf_dtype(params)))


def _leaf_dtype(params: RenderParams):
    return np.asarray(params.ambient).dtype


def moved_by_params(scene: Scene, params: RenderParams) -> Scene:
    """``scene`` with every object moved by ``params.motions`` (numpy; itself when empty).

    Raises ``ValueError`` when the number of motions is not the number of objects."""
    if not params.motions:
        return scene
    if len(params.motions) != len(scene.objects):
        raise ValueError(f"RenderParams.motions has {len(params.motions)} entries; the scene "
                         f"has {len(scene.objects)} objects")  # fmt: skip
    for i, m in enumerate(params.motions):
        scene = scene.with_motion(i, translation=np.asarray(m.translation, np.float64),
                                  rotation=np.asarray(m.rotation, np.float64),
                                  scale=float(np.exp(np.float64(m.log_scale))))  # fmt: skip
    return scene


def scene_with_params(scene: Scene, params: RenderParams) -> Scene:
    """A copy of ``scene`` whose lights, camera, ambient and background take ``params``' values.

    Used to re-run the (numpy) clipper at a fitted estimate; bump tables are not copied back
    (they do not change the topology). Object motions (``params.motions``) are applied to the
    polygons (:func:`moved_by_params`).
    """
    import dataclasses

    def np3(x):
        return np.asarray(x, dtype=np.float64).reshape(3)

    lights = []
    for old, new in zip(scene.lights, params.lights, strict=True):
        if isinstance(new, PointLightParams):
            lights.append(PointLight(np3(new.position), float(new.intensity)))
        elif isinstance(new, AreaLightParams):
            lights.append(area_light_of(new))
        else:
            lights.append(DirectionalLight(np3(new.direction), float(new.irradiance)))
    cam = params.camera
    camera = dataclasses.replace(
        scene.camera,
        eye=np3(cam.eye),
        target=np3(cam.target),
        up=np3(cam.up),
        fov_y_deg=float(cam.fov_y_deg),
    )
    return dataclasses.replace(
        scene,
        lights=tuple(lights),
        camera=camera,
        ambient=float(params.ambient),
        background=float(params.background),
        objects=moved_by_params(scene, params).objects,
    )
