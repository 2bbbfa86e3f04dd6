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
topology (an *event*: a box resting on the floor, a face flush with a wall,
:mod:`jaxshade.topology.events`) the area is continuous but its derivative may jump (a kink).
:class:`LitAreas` warns when built on one, :meth:`LitAreas.one_sided` gives the derivative
from each side (the clipper at the parameters nudged past the event, then the exact
derivative on that side's topology) and :func:`lit_area_derivatives` does so for every light
and object parameter an event touches.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import TYPE_CHECKING

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..compilation.cache import use_default_cache
from ..scene.model import Scene
from ..topology.events import SIDE_TOL, OneSidedDerivative, TopologyEvent, detect_events
from ..topology.types import LIT, Topology
from .events import events_at, nudged, richardson_side, value_jump, warn_on_event
from .geometry import PlaneArrays, plane_equations, solve_vertices
from .params import DirectionalLightParams, RenderParams, default_float, params_from_scene
from .prepare import plane_arrays, to_jax
from .raster import bucket_size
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


def area_arrays(scene: Scene, topo: Topology, dtype=None,
                least: dict[str, int] | None = None) -> AreaArrays:  # fmt: skip
    """The :class:`AreaArrays` of ``topo``'s LIT fragments (numpy work, then one transfer),
    padded to at least ``least`` (keys ``planes``, ``vertices``, ``edges``) so that several
    topologies share one compilation."""
    least = least or {}
    k = len(scene.lights)
    edges, cells = [np.zeros((0, 2), np.int64)], [np.zeros(0, np.int64)]
    for f in np.nonzero(topo.frag_kind == LIT)[0]:
        cell = int(topo.frag_polygon[f]) * k + int(topo.frag_light[f])
        for ring in topo.rings_of(int(f)):
            edges.append(np.stack([ring, np.roll(ring, -1)], axis=1))
            cells.append(np.full(len(ring), cell))
    # padded onto the bucket ladder, so that nearby topologies share one compilation; a
    # padding edge (v0, v0) adds x0 × x0 = 0 to cell 0
    edges, cells = np.concatenate(edges), np.concatenate(cells)
    pad = bucket_size(max(len(edges), least.get("edges", 0))) - len(edges)
    arrays = AreaArrays(
        planes=plane_arrays(scene, topo, least),
        edges=np.concatenate([edges, np.zeros((pad, 2), np.int64)]).astype(np.int32),
        edge_cell=np.concatenate([cells, np.zeros(pad, np.int64)]).astype(np.int32),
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

    ``areas.events``: the topology events the parameters sit on (:mod:`jaxshade.topology.events`;
    contacts of every object, as any may be moved); when one may make derivatives one-sided,
    building warns once (:class:`~jaxshade.topology.events.TopologyEventWarning`) and
    :meth:`one_sided` gives both sides. ``events``: precomputed events (skips the detection
    and its warning).
    """

    def __init__(self, scene: Scene, topology: Topology | None = None, *,
                 params: RenderParams | None = None, dtype=None,
                 events: tuple[TopologyEvent, ...] | None = None):  # fmt: skip
        use_default_cache()  # before this process's first compile (JAX decides once)
        _no_area_lights(scene, "LitAreas")
        self.scene = scene
        self.dtype = dtype
        self.params0 = params if params is not None else params_from_scene(scene, dtype)
        self.topology = topology if topology is not None else clip_at(
            scene, self.params0, camera=False)  # fmt: skip
        self.arrays = area_arrays(scene, self.topology, dtype)
        if events is None:  # contacts count even without motions in params0: the documented
            # recipe builds LitAreas(scene), then differentiates params with motions
            events = events_at(scene, self.params0, objects_move=True)
            warn_on_event(events, "LitAreas")
        self.events = events

    def __call__(self, params: RenderParams) -> Float[Array, "N K"]:
        return lit_areas_at(self.arrays, params)

    @property
    def on_event(self) -> bool:
        """Whether ``params0`` sits on a topology event (any kind)."""
        return bool(self.events)

    def holds(self, params: RenderParams) -> bool:
        """Whether the clipper at concrete ``params`` finds this topology's structure."""
        got = clip_at(self.scene, params, camera=False).signature()
        return got[5:] == self.topology.signature()[5:]

    def one_sided(
        self, tangent: RenderParams, step: float
    ) -> tuple[Float[np.ndarray, "N K"], Float[np.ndarray, "N K"], Float[np.ndarray, "N K"]]:
        """(left, right, jump): the one-sided derivatives (N, K) of the lit areas at
        ``params0`` along ``tangent`` (a pytree like the params: the direction, e.g. zeros
        but 1 on one translation component), and where the area itself differs on the two
        sides (right − left value; 0 where continuous), float64 numpy.

        Each side is the exact derivative on the clipper's topology at ``params0 ∓ step ·
        tangent`` (step in the tangent's units: far enough past the event to clear the
        clipper's tolerance, 1e-9 × the scene diagonal, near enough to cross no other event),
        taken at step and 2 step and extrapolated to ``params0`` (Richardson, error O(step²)):
        at ``params0`` itself a side's vertices may be singular (the cut of a face coplanar
        with the floor there exists only off the event).
        """
        return self.one_sided_many([(tangent, step)])[0][0]

    def one_sided_many(
        self, directions: list[tuple[RenderParams, float]], least: dict[str, int] | None = None
    ) -> tuple[list[tuple], dict[str, int]]:
        """:meth:`one_sided` for many (tangent, step) pairs, and the array sizes used: every
        side's topology first, then their arrays padded to one size (at least ``least``), so
        that one compilation serves them all."""
        p0 = self.params0
        topos = [clip_at(self.scene, nudged(p0, t, sign * h), camera=False)
                 for t, h in directions for sign in (-1.0, 1.0)]  # fmt: skip
        least = _sizes(topos, least)
        out = []
        for i, (t, h) in enumerate(directions):
            sides = []
            for j, sign in enumerate((-1.0, 1.0)):
                arrays = area_arrays(self.scene, topos[2 * i + j], self.dtype, least)
                sides.append(richardson_side(functools.partial(_jvp_areas, arrays), p0, t, h,
                                             sign))  # fmt: skip
            (v_lo, left), (v_hi, right) = sides
            out.append((left, right, value_jump(v_lo, v_hi)))
        return out, least


def _sizes(topos: list[Topology], least: dict[str, int] | None) -> dict[str, int]:
    """The largest plane, vertex and ring-edge counts of ``topos`` (and ``least``)."""
    least = dict(least or {})
    for key, size in (("planes", lambda tp: len(tp.planes)),
                      ("vertices", lambda tp: len(tp.vertex_planes)),
                      ("edges", lambda tp: int(tp.ring_start[-1]))):  # fmt: skip
        least[key] = max([least.get(key, 0), *map(size, topos)])
    return least


def _jvp_areas(arrays: AreaArrays, params: RenderParams, tangent: RenderParams):
    """(areas, directional derivative along ``tangent``) at ``params``, float64 numpy."""
    value, deriv = _jvp_jit(arrays, params, tangent)
    return np.asarray(value, np.float64), np.asarray(deriv, np.float64)


@jax.jit
def _jvp_jit(arrays: AreaArrays, params: RenderParams, tangent: RenderParams):
    return jax.jvp(lambda p: lit_areas_at(arrays, p), (params,), (tangent,))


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
    # light derivatives only: a contact does not move with the lights (no warning for it)
    la = LitAreas(scene, topology, events=detect_events(scene, moving=()))
    warn_on_event(la.events, "lit_area_gradients")
    params = la.params0
    lit = np.asarray(la(params), dtype=np.float64)
    d_lit = np.asarray(_source_jacobian(la.arrays, params), dtype=np.float64)
    return lit, d_lit


STEP = 1e-7  # how far past an event the clipper runs, × scene diagonal (its tolerance: 1e-9 ×)
MOTION_AXES = ("tx", "ty", "tz", "rx", "ry", "rz")


@dataclass(frozen=True)
class LitAreaDerivatives:
    """Lit areas and their derivatives at a scene's own values, with both sides at events.

    ``lit`` (N, K), scene units²; ``d_lit`` (N, K, 3): ∂A_gk/∂(light k's position, or its
    direction vector as written); ``d_object`` (N, K, 6): ∂A_gk/∂(translation x, y, z; rotation
    vector x, y, z, radians) of the object ``object`` (None without one) — all float64 numpy,
    each the derivative plain ``jax.jacfwd`` gives (the clipper's topology at the point).
    ``events``: the topology events the scene sits on (contacts of ``object`` only);
    ``one_sided``: every entry of ``d_lit`` / ``d_object`` an event makes one-sided, with its
    left and right values; everywhere else the entry *is* the derivative.
    """

    lit: Float[np.ndarray, "N K"]
    d_lit: Float[np.ndarray, "N K 3"]
    d_object: Float[np.ndarray, "N K 6"] | None
    object: str | None
    events: tuple[TopologyEvent, ...]
    one_sided: tuple[OneSidedDerivative, ...]

    @property
    def on_event(self) -> bool:
        """Whether the scene sits on a topology event (the flag; see ``one_sided``)."""
        return bool(self.events)


def lit_area_derivatives(
    scene: Scene, *, obj: str | None = None, topology: Topology | None = None
) -> LitAreaDerivatives:
    """:class:`LitAreaDerivatives` at the scene's own values: the lit areas, their derivatives
    with respect to every light and, with ``obj`` (an object's name), that object's
    translation and rotation — and, at a topology event, both one-sided values of each
    derivative it touches (:meth:`LitAreas.one_sided`). Away from events this costs what
    :func:`lit_area_gradients` costs. Needs JAX with float64 enabled; ``ValueError`` naming
    ``obj`` when the scene has no such object."""
    if not jax.config.jax_enable_x64:
        raise RuntimeError("lit_area_derivatives needs jax_enable_x64 (float64)")
    names = [o.name for o in scene.objects]
    if obj is not None and obj not in names:
        raise ValueError(f"lit_area_derivatives(obj={obj!r}): the scene has no such object "
                         f"(objects: {', '.join(names)})")  # fmt: skip
    oi = None if obj is None else names.index(obj)
    events = detect_events(scene, moving=() if oi is None else (oi,))
    la = LitAreas(scene, topology, params=params_from_scene(scene, motions=oi is not None),
                  events=events)  # fmt: skip
    p = la.params0
    dirs = list(_directions(la, oi))
    sided = [d for d in dirs if d[5]]  # the directions an event touches
    sides, least = la.one_sided_many([(d[3], d[4]) for d in sided], _sizes([la.topology], None))
    # every derivative as one JVP column, on arrays of the sides' size: one compilation
    arrays = area_arrays(scene, la.topology, la.dtype, least)
    cols = {d[:3]: _jvp_areas(arrays, p, d[3]) for d in dirs}
    n, k = len(la.topology.receiver_plane), len(scene.lights)
    lit = next(iter(cols.values()))[0] if cols else np.asarray(la(p), np.float64)
    d_lit = np.zeros((n, k, 3))
    d_obj = None if oi is None else np.zeros((n, k, 6))
    for (wrt, idx, a), (_, col) in cols.items():
        if wrt == "light":
            d_lit[:, idx, a] = col[:, idx]  # light k moves only its own column
        else:
            d_obj[:, :, a] = col
    entries = _one_sided_entries(sided, sides, d_lit, d_obj)
    return LitAreaDerivatives(lit, d_lit, d_obj, obj, events, entries)


def _directions(la: LitAreas, oi: int | None):
    """(wrt, light or object index, axis index, tangent, step, the events it moves) for every
    parameter direction: light k's three components (moving the events of light k), then the
    object's six motion components (moving the events that name it)."""
    p, diag = la.params0, la.scene.diagonal
    zero = jax.tree.map(jnp.zeros_like, p)
    name = None if oi is None else la.scene.objects[oi].name
    for k, lt in enumerate(p.lights):
        evs = tuple(i for i, ev in enumerate(la.events) if ev.light == k)
        is_dir = isinstance(lt, DirectionalLightParams)
        leaf = (lambda q, k=k: q.lights[k].direction) if is_dir else (
            lambda q, k=k: q.lights[k].position)  # fmt: skip
        step = STEP * (float(np.linalg.norm(np.asarray(lt.direction))) if is_dir else diag)
        for a in range(3):
            yield "light", k, a, eqx.tree_at(leaf, zero, jnp.eye(3)[a]), step, evs
    if oi is None:
        return
    evs = tuple(i for i, ev in enumerate(la.events) if name in ev.objects)
    verts = np.concatenate([pl.vertices for pl in la.scene.objects[oi].polygons])
    radius = float(np.max(np.linalg.norm(verts - np.asarray(p.motions[oi].centre), axis=1)))
    for a in range(6):
        leaf = (lambda q: q.motions[oi].translation) if a < 3 else (
            lambda q: q.motions[oi].rotation)  # fmt: skip
        step = STEP * diag / (1.0 if a < 3 else max(radius, 1e-12 * diag))
        yield "object", oi, a, eqx.tree_at(leaf, zero, jnp.eye(3)[a % 3]), step, evs


def _one_sided_entries(dirs: list, sides: list, d_lit: np.ndarray,
                       d_obj: np.ndarray | None) -> tuple[OneSidedDerivative, ...]:  # fmt: skip
    """The derivatives whose two sides differ (or whose area jumps), direction by direction
    (``dirs`` from :func:`_directions`, ``sides`` from :meth:`LitAreas.one_sided_many`)."""
    out = []
    for (wrt, idx, a, _, _, evs), (left, right, jump) in zip(dirs, sides, strict=True):
        plain = d_lit[:, :, a] if wrt == "light" else d_obj[:, :, a]
        tol = SIDE_TOL * max(1.0, float(np.max(np.abs(plain), initial=0.0)))
        for g, k in zip(*np.nonzero((np.abs(left - right) > tol) | (jump != 0)), strict=True):
            if wrt == "light" and k != idx:
                continue  # light k's parameters move only its own column
            out.append(OneSidedDerivative(
                polygon=int(g), light=int(k), wrt=wrt,
                axis="xyz"[a] if wrt == "light" else MOTION_AXES[a],
                left=float(left[g, k]), right=float(right[g, k]), plain=float(plain[g, k]),
                jump=bool(jump[g, k] != 0), events=evs))  # fmt: skip
    return tuple(out)
