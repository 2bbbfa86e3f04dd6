"""Differentiable lit areas: every polygon's lit area per light as a JAX function of the params.

The LIT fragments of a topology are rings of vertices, each the meeting point of three planes
(:mod:`jaxshade.rendering.geometry`); their area is exact from the solved vertices. For polygon g
and light k::

    A_gk = ½ n_g · Σ_(edges (x_i, x_j) of g's LIT rings for k) (x_i − o) × (x_j − o)

with n_g the receiver's unit front normal (moved with its object when the params carry
motions) and o the scene centre (precision only: the sum over closed rings does not depend on
it). Outer rings run counter-clockwise seen from the front and holes clockwise, so holes
subtract by themselves; ragged rings become one static list of edges, summed per (polygon,
light) by ``segment_sum``. The numpy twin is :func:`jaxshade.topology.lit_areas`.

Derivatives are exact while the topology holds (no edge passes a vertex); at a change of
topology the area is continuous but its derivative may jump (a kink).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..compilation.cache import use_default_cache
from ..scene.model import Scene
from ..topology.types import LIT, Topology
from .geometry import PlaneArrays, plane_equations, solve_vertices
from .params import DirectionalLightParams, RenderParams, default_float, params_from_scene
from .prepare import plane_arrays, to_jax
from .renderer import clip_at

if TYPE_CHECKING:  # annotations only: strings, never evaluated (__future__)
    from jaxtyping import Array, Float, Int


class AreaArrays(eqx.Module):
    """A topology's LIT rings as arrays: the plane table (padded, ``PlaneArrays``), every
    ring edge as two vertex indices (E, 2), the (polygon · K + light) cell each edge adds to
    (E,), and each polygon's own plane (N,)."""

    planes: PlaneArrays
    edges: Int[Array, "E 2"]
    edge_cell: Int[Array, " E"]
    receiver_plane: Int[Array, " N"]
    n_polygons: int = eqx.field(static=True)
    n_lights: int = eqx.field(static=True)


def area_arrays(scene: Scene, topo: Topology, dtype=None) -> AreaArrays:
    """The :class:`AreaArrays` of ``topo``'s LIT fragments (numpy work, then one transfer)."""
    k = len(scene.lights)
    edges, cells = [np.zeros((0, 2), np.int64)], [np.zeros(0, np.int64)]
    for f in np.nonzero(topo.frag_kind == LIT)[0]:
        cell = int(topo.frag_polygon[f]) * k + int(topo.frag_light[f])
        for ring in topo.rings_of(int(f)):
            edges.append(np.stack([ring, np.roll(ring, -1)], axis=1))
            cells.append(np.full(len(ring), cell))
    arrays = AreaArrays(
        planes=plane_arrays(scene, topo, {}),
        edges=np.concatenate(edges).astype(np.int32),
        edge_cell=np.concatenate(cells).astype(np.int32),
        receiver_plane=np.asarray(topo.receiver_plane, np.int32),
        n_polygons=len(topo.receiver_plane),
        n_lights=k,
    )
    return to_jax(arrays, default_float(dtype))


@jax.jit
def lit_areas_at(arrays: AreaArrays, params: RenderParams) -> Float[Array, "N K"]:
    """Lit area (N, K) of every polygon for every light at ``params``, scene units²."""
    pl = arrays.planes
    n, o = plane_equations(pl, params.lights, params.camera, params.motions)
    x = solve_vertices(n, o, pl.vertex_planes, pl.origin) - pl.origin[None, :]
    e = arrays.edges
    twice = jnp.cross(x[e[:, 0]], x[e[:, 1]])  # (E, 3)
    normal = n[arrays.receiver_plane][arrays.edge_cell // max(arrays.n_lights, 1)]
    per_edge = 0.5 * jnp.sum(twice * normal, axis=-1)
    cells = arrays.n_polygons * arrays.n_lights
    total = jax.ops.segment_sum(per_edge, arrays.edge_cell, num_segments=cells)
    return total.reshape(arrays.n_polygons, arrays.n_lights)


class LitAreas:
    """The lit areas of one scene for one topology, as a differentiable function of params.

    ``LitAreas(scene)`` runs the exact clipper (shadows only) at ``params`` (default: the
    scene's values; with ``params.motions`` the objects are moved first) and ``areas(params)``
    gives the (N, K) lit areas anywhere that topology holds — differentiable in everything the
    geometry depends on: light positions and directions, and object motions
    (``params_from_scene(scene, motions=True)``). ``areas.holds(params)`` re-runs the clipper.
    """

    def __init__(self, scene: Scene, topology: Topology | None = None, *,
                 params: RenderParams | None = None, dtype=None):  # fmt: skip
        use_default_cache()  # before this process's first compile (JAX decides once)
        _no_area_lights(scene, "LitAreas")
        self.scene = scene
        self.params0 = params if params is not None else params_from_scene(scene, dtype)
        self.topology = topology if topology is not None else clip_at(
            scene, self.params0, camera=False)  # fmt: skip
        self.arrays = area_arrays(scene, self.topology, dtype)

    def __call__(self, params: RenderParams) -> Float[Array, "N K"]:
        return lit_areas_at(self.arrays, params)

    def holds(self, params: RenderParams) -> bool:
        """Whether the clipper at concrete ``params`` finds this topology's structure."""
        got = clip_at(self.scene, params, camera=False).signature()
        return got[5:] == self.topology.signature()[5:]


def _no_area_lights(scene: Scene, where: str) -> None:
    """Differentiable lit areas are for point and directional lights: an area light's lit
    area (the part that sees all of it, :func:`jaxshade.lit_areas`) has no derivative here."""
    from ..scene.model import AreaLight

    ks = [k for k, lt in enumerate(scene.lights) if isinstance(lt, AreaLight)]
    if ks:
        raise ValueError(f"{where}: light {ks[0]} is an area light: differentiable lit areas "
                         "are for point and directional lights (jaxshade.lit_areas gives an "
                         "area light's exact lit area, without derivatives)")


def differentiable_lit_areas(
    scene: Scene, params: RenderParams | None = None, *, topology: Topology | None = None
) -> Float[Array, "N K"]:
    """Every polygon's lit area per light (N, K), scene units², as a JAX function of
    ``params`` (default the scene's): one-shot :class:`LitAreas`. Differentiate with
    ``jax.jacfwd(lambda p: differentiable_lit_areas(scene, p, topology=topo))`` or, for
    repeated calls, build a :class:`LitAreas` once."""
    params = params if params is not None else params_from_scene(scene)
    return LitAreas(scene, topology, params=params)(params)


@jax.jit
def _source_jacobian(arrays: AreaArrays, params: RenderParams):
    """∂A_gk/∂(source of light k) (N, K, 3): positions of point lights, travel directions
    (as given, not normalised) of directional ones."""

    def areas_of(src):  # (K, 3)
        lights = tuple(
            lt.__class__(src[k], lt.irradiance) if isinstance(lt, DirectionalLightParams)
            else lt.__class__(src[k], lt.intensity) for k, lt in enumerate(params.lights))
        return lit_areas_at(arrays, eqx.tree_at(lambda p: p.lights, params, lights))

    src = jnp.stack([lt.direction if isinstance(lt, DirectionalLightParams) else lt.position
                     for lt in params.lights])  # fmt: skip
    jac = jax.jacfwd(areas_of)(src)  # (N, K, K, 3)
    k = jnp.arange(src.shape[0])
    return jac[:, k, k, :]


def lit_area_gradients(
    scene: Scene, topology: Topology | None = None
) -> tuple[Float[np.ndarray, "N K"], Float[np.ndarray, "N K 3"]]:
    """(lit areas (N, K), d_lit (N, K, 3)) at the scene's own values, float64 numpy:
    ``d_lit[g, k]`` is the derivative of polygon g's lit area for light k with respect to
    light k's position (point) or direction vector as written in the scene (directional) —
    what ``jaxshade areas --gradient`` prints. ``topology``: the scene's
    ``compute_shadows`` when already at hand. Needs JAX with float64 enabled."""
    if not jax.config.jax_enable_x64:
        raise RuntimeError("lit_area_gradients needs jax_enable_x64 (float64)")
    if not scene.lights:
        n = len(scene.flat_polygons())
        return np.zeros((n, 0)), np.zeros((n, 0, 3))
    la = LitAreas(scene, topology)
    params = la.params0
    lit = np.asarray(la(params), dtype=np.float64)
    d_lit = np.asarray(_source_jacobian(la.arrays, params), dtype=np.float64)
    return lit, d_lit
