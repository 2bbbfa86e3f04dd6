"""The differentiable image: one entry point, :class:`Renderer` (and :func:`render`).

Pipeline for a fixed topology (``docs/conventions.md``, ``docs/image-model.md``)::

    params ──geometry──▶ fragment vertices (3D) ──project──▶ image-space polygons
           ──raster────▶ coverage per layer ──shading──▶ image

The static structure is prepared once in numpy (:mod:`.prepare`: the topology's arrays padded
to bucketed sizes, the jit key); ``renderer(params)`` is one compiled program per size bucket
(:func:`.image.render_image`), with the topology passed in as traced arrays.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import TYPE_CHECKING

import jax
import jax.numpy as jnp
import numpy as np

from ..compilation import store as program_store
from ..compilation.cache import use_default_cache
from ..compilation.options import jit as xla_jit
from ..errors import TopologyError
from ..scene.model import Scene
from ..topology.types import Topology
from .area import AreaTopology, area_lights, area_topology
from .events import events_at, nudged, richardson_side, value_jump, warn_on_event
from .image import (
    Validity,
    eye_inputs,
    render_eye_flagged,
    render_image,
    render_image_flagged,
    render_over_eye,
    slot_overflow,
    validity,
    vertices,
)
from .params import (
    AreaLightParams,
    DirectionalLightParams,
    RenderParams,
    default_float,
    params_from_scene,
    scene_with_params,
)
from .prepare import check_min_sizes, prepare
from .raster import AbstractCoverage, ExactCoverage, Layer, parse_coverage
from .shading import SurfaceTable

if TYPE_CHECKING:  # annotations only: strings, never evaluated (__future__)
    from jaxtyping import Array, Float

SLOT_MARGIN = 1.5  # room for edges to lengthen during a fit before a re-bucket is needed
_HELD_CACHE = 8  # parameter values an eager call has verified, remembered per renderer

_vertices = xla_jit(vertices)
_validity = xla_jit(validity, static_argnums=0)


class Renderer:
    """A compiled renderer of one scene for one topology.

    ``Renderer(scene)`` runs the exact clipper at the scene's own parameters;
    ``renderer(params)`` renders any parameters where that topology holds. Images are float
    arrays of shape (height, width, 3), linear.

    Stale topologies: an *eager* call (concrete ``params``, not under a JAX transformation) at
    parameters other than the ones the topology was made at re-runs the clipper there (numpy, no
    compilation) and raises :class:`~jaxshade.errors.TopologyError` when the topology found
    differs — never a silent wrong image; when it holds but an edge outgrew its slot bucket the
    call renders with a re-bucketed copy. Verified parameter values are remembered (light
    positions / directions and camera only: intensities, ambient, background and bump tables
    change no topology), so repeated eager calls pay once. Traced calls (jit, grad, vmap, the
    fits) do no check and cost nothing extra; traced code asks :meth:`validity` instead.

    Topology events: ``renderer.events`` lists the events the parameters sit on
    (:mod:`jaxshade.topology.events`; contacts when ``params`` carries motions), and building
    on one that may make derivatives one-sided warns once
    (:class:`~jaxshade.topology.events.TopologyEventWarning`): the image's derivatives there
    are those of the clipper's topology at the point (for a resting box's height, neither
    side); :meth:`one_sided` gives both sides, :attr:`on_event` is the flag.

    Args:
        scene: the scene (camera size, materials, geometry).
        topology: a precomputed topology (``jaxshade.topology.compute_topology``); computed at
            ``params`` (or the scene's values) when omitted.
        params: the parameters the topology is computed at; defaults to the scene's.
        coverage: ``ExactCoverage()`` (default) or ``SupersampledCoverage(k)`` (or its name,
            ``"exact"`` / ``"ssK"``); its ``throw=False`` turns slot overflow into a value
            (:meth:`validity`) instead of a runtime error.
        interpolant: bump-table interpolant, ``"bilinear"`` (Blinn's) or ``"bicubic"``, or the
            strategy object (``jaxshade.rendering.bump.Bilinear()`` / ``Bicubic()``).
        shading_samples: m ≥ 1; with m > 1 the light terms are the mean of the shading at
            m × m stratified points of each pixel instead of its centre — a named
            approximation against aliasing of bump maps finer than a pixel (Blinn §5); the
            default 1 is the image model exactly.
        dtype: float dtype of the computation (default: JAX's default float).
        slot_margin: head room of the rasterizer's slot buckets (edges lengthen in a fit).
        min_sizes: minimum padded sizes, a dict with any of the keys ``polygons``, ``planes``,
            ``vertices``, ``edges``, ``fragments``, ``slots`` (each rounded up onto the bucket
            ladder, ``jaxshade.rendering.raster.bucket_size``). Renderers of *different* small
            scenes with equal padded sizes, image size, light types and bump set share one
            compilation: a catalogue of test scenes compiles once instead of once per scene.
        stale_check: the eager stale-topology check above (default on).
    """

    def __init__(
        self,
        scene: Scene,
        topology: Topology | None = None,
        *,
        params: RenderParams | None = None,
        coverage: AbstractCoverage | str | None = None,
        interpolant="bilinear",
        shading_samples: int = 1,
        dtype=None,
        slot_margin: float = SLOT_MARGIN,
        min_sizes: dict[str, int] | None = None,
        stale_check: bool = True,
    ):
        use_default_cache()  # before this process's first compile (JAX decides once)
        self.scene = scene
        self.dtype = default_float(dtype)
        self.params0 = params if params is not None else params_from_scene(scene, self.dtype)
        if topology is None:
            topology = clip_at(scene, self.params0)
        self.topology = topology
        # the events the parameters sit on (images' derivatives there are one-sided too)
        self.events = events_at(scene, self.params0)
        warn_on_event(self.events, "Renderer")
        self.areas = area_topologies(scene, self.params0, topology)
        if isinstance(coverage, str):
            coverage = parse_coverage(coverage)
        self.coverage = coverage if coverage is not None else ExactCoverage()
        self.interpolant = interpolant
        if not isinstance(shading_samples, int) or shading_samples < 1:
            raise ValueError(
                f"Renderer(shading_samples=...) must be an integer >= 1, got {shading_samples!r}"
            )
        if self.areas and shading_samples != 1:
            raise ValueError("Renderer(shading_samples=...) must be 1 for a scene with area "
                             f"lights (their soft shadows are exact at the pixel centre), got "
                             f"{shading_samples!r}")  # fmt: skip
        self.shading_samples = shading_samples
        self.slot_margin = slot_margin
        self.min_sizes = check_min_sizes(min_sizes)
        self.stale_check = bool(stale_check)
        self._surface_table = SurfaceTable.from_scene(scene)
        self._floor = None  # a spec whose buckets _build keeps (set by refresh)
        self._build(self.topology.vertex_xyz)

    # -- static preparation ----------------------------------------------------------------
    def _build(self, xyz: np.ndarray, params: RenderParams | None = None) -> None:
        """Prepare the arrays and the jit key, slot buckets counted at vertices ``xyz``."""
        self._spec, self._arrays, self._surface = prepare(
            self.scene, self.topology, self.params0 if params is None else params, xyz,
            coverage=self.coverage, interpolant=self.interpolant,
            shading_samples=self.shading_samples, slot_margin=self.slot_margin,
            least=self.min_sizes, surface=self._surface_table, dtype=self.dtype,
            floor=self._floor, areas=self.areas,
        )  # fmt: skip
        self._held = [_leaf_key(self.params0)]

    def _copy(self, **changes) -> Renderer:
        new = object.__new__(Renderer)
        new.__dict__.update(self.__dict__)
        new.__dict__.update(changes)
        return new

    # -- the differentiable function ---------------------------------------------------------
    def __call__(self, params: RenderParams) -> Float[Array, "H W 3"]:
        """The image at ``params``; eager calls check the topology first (see the class)."""
        if self.stale_check and not _is_traced(params):
            return self._verified(params)._eager_image(params)
        return render_image(self._spec, self._arrays, self._surface, params)

    def _eager_image(self, params: RenderParams) -> Float[Array, "H W 3"]:
        """The image of a verified eager call. Its program returns the slot overflow as a
        flag instead of raising inside (``eqx.error_if`` is a host callback, and JAX keeps no
        program with one in the persistent compilation cache); an overflow — an edge whose
        slot count differs from the clipper's by rounding — re-buckets at the JAX vertices."""
        image, overflow = self._flagged_image(params)
        if not bool(overflow):
            return image
        image, overflow = self.rebucketed(params)._flagged_image(params)
        if bool(overflow):
            raise TopologyError("Renderer: a layer needs more slots than its bucket even after "
                                "re-bucketing at these parameters (a bug: please report it)")
        return image

    image = __call__

    def _flagged_image(self, params: RenderParams):
        """(image, overflow) by the quiet program: from the program store when it is on
        (``jaxshade.compilation.store``: no tracing in a later process), else jitted here."""
        quiet = dataclasses.replace(self._spec, coverage=self.coverage.quiet())
        dyn = (self._arrays, self._surface, params)
        call = program_store.stored("render", functools.partial(render_image_flagged, quiet),
                                    quiet, dyn)  # fmt: skip
        if call is None:
            return render_image_flagged(quiet, *dyn)
        return call(*dyn)

    def split(self):
        """(static key, dynamic arrays, apply) with ``apply(arrays, params) == self(params)``.

        For callers that jit over renderers (the fits): renderers whose keys are equal share
        one compiled computation, with their topology passed in as arrays — a topology change
        inside the same size bucket costs no recompilation. ``apply`` does no stale check.
        """
        return self._spec, (self._arrays, self._surface), functools.partial(_apply, self._spec)

    def split_flagged(self):
        """(static key, dynamic arrays, apply, overflow): :meth:`split` for a compiled step
        that must hold no host callback (JAX's persistent compilation cache keeps no program
        with one, ``jaxshade.compilation.cache``). ``apply(arrays, params)`` renders with the
        quiet coverage (a layer that outgrew its slots drops coverage instead of raising);
        ``overflow(arrays, params)`` (traced, a bool scalar) says whether any layer did, for
        the caller to act on (the fits re-bucket with :meth:`widened` and solve again)."""
        quiet = dataclasses.replace(self._spec, coverage=self.coverage.quiet())
        return (quiet, (self._arrays, self._surface), functools.partial(_apply, quiet),
                functools.partial(_overflow, quiet))  # fmt: skip

    def split_over_eye(self):
        """(static key, dynamic arrays, eye, apply, overflow): :meth:`split_flagged` for a
        fit whose unknowns reach no input of the eye's layer (the camera, object motions,
        ambient, background: a light or bump-table fit). ``eye(arrays, params)`` computes
        that layer's image once, eagerly (from the program store when it is on), as
        ``(image, overflow)``; ``apply(arrays, eye_image, params)`` (traced) adds the lights'
        layers to it, the image of ``apply`` of :meth:`split_flagged` to rounding. The fit's
        compiled step then holds, and runs, no coverage of the eye's layer (on the
        cube-on-floor image and its Jacobian: 8,313 HLO instructions instead of 12,012)."""
        quiet = dataclasses.replace(self._spec, coverage=self.coverage.quiet())
        return (quiet, (self._arrays, self._surface), functools.partial(_eye, quiet),
                functools.partial(_apply_over_eye, quiet),
                functools.partial(_overflow, quiet))  # fmt: skip

    @staticmethod
    def eye_inputs(params: RenderParams) -> tuple:
        """The parts of ``params`` the eye's layer reads (:meth:`split_over_eye` is for fits
        whose unknowns lie outside them; :func:`~jaxshade.rendering.image.eye_inputs`)."""
        return eye_inputs(params)

    @property
    def image_shape(self) -> tuple[int, int, int]:
        """(height, width, 3): the shape of every image this renderer makes (no tracing)."""
        return (self._spec.height, self._spec.width, 3)

    @property
    def image_dtype(self) -> np.dtype:
        """The dtype of every image this renderer makes at its own parameters' dtype."""
        return self.dtype

    def vertices(self, params: RenderParams) -> Float[Array, "V 3"]:
        """World positions of the topology's vertices at ``params`` (JAX, differentiable)."""
        n_v = self.topology.vertex_planes.shape[0]
        return _vertices(self._arrays.planes, params)[:n_v]

    def _host_vertices(self, params: RenderParams) -> np.ndarray:
        """:meth:`vertices` as a float64 NumPy array (V, 3), sliced on the host: the slice of
        a JAX array would compile a small program of its own in every process."""
        n_v = self.topology.vertex_planes.shape[0]
        return np.asarray(_vertices(self._arrays.planes, params), dtype=np.float64)[:n_v]

    def validity(self, params: RenderParams) -> Validity:
        """Cheap necessary conditions for this renderer to hold at ``params``, as traced
        values (:class:`~jaxshade.rendering.image.Validity`: per-layer slot need and overflow,
        fragment orientation, finiteness; ``.ok``). Usable inside jit / a solver step."""
        return _validity(self._spec, self._arrays, params)

    def layers(self) -> list[Layer]:
        """The rasterizer's layers as this renderer passes them (padded, slot-sized): the
        VISIBLE layer, then each light's VISLIT layer (for benchmarks and tests)."""
        groups = [g for g in (self._arrays.visible, self._arrays.lit) if g is not None]
        return [g.layer(g.edges[i], g.edge_frag[i]) for g in groups for i in range(len(g.edges))]

    # -- one-sided derivatives at topology events (numpy clipper, then exact JVPs) ----------
    @property
    def on_event(self) -> bool:
        """Whether ``params0`` sits on a topology event (any kind; :attr:`events` names them)."""
        return bool(self.events)

    def one_sided(
        self, tangent: RenderParams, step: float, *, params: RenderParams | None = None
    ) -> tuple[Float[np.ndarray, "H W 3"], Float[np.ndarray, "H W 3"], Float[np.ndarray, "H W 3"]]:
        """(left, right, jump): the one-sided derivatives (H, W, 3) of the image at ``params``
        (default ``params0``) along ``tangent`` (a pytree like the params: the direction, e.g.
        zeros but 1 on one translation component of ``params.motions``), and where the image
        itself differs on the two sides (right − left value; 0 where continuous), float64.

        Each side is the exact JVP of the image on the clipper's topology (camera view and
        shadows) at ``params ∓ step · tangent`` (step in the tangent's units: past the
        clipper's tolerance, 1e-9 × the scene diagonal, short of any other event), taken at
        step and 2 step and extrapolated to ``params`` (Richardson, error O(step²)), as
        :meth:`~jaxshade.rendering.lit_area.LitAreas.one_sided` does for lit areas. Both
        sides' renderers share padded sizes (at least this one's): one compilation serves
        both. Away from an event left = right = the plain JVP (to the extrapolation's
        O(step²)); at a contact the plain JVP may be neither side (bottom corners labelled by
        a plane the two objects share slide instead of rising). After a fit:
        :meth:`jaxshade.fitting.FitResult.one_sided`. ``ValueError`` for a tangent unlike the
        params or a step that is not > 0.
        """
        return self.one_sided_many([(tangent, step)], params=params)[0]

    def one_sided_many(
        self, directions: list[tuple[RenderParams, float]], *, params: RenderParams | None = None
    ) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """:meth:`one_sided` for many (tangent, step) pairs: every side's topology first, then
        their renderers padded to one size, so that one compilation serves them all."""
        p0 = self.params0 if params is None else params
        for t, h in directions:
            _check_direction(p0, t, h)
        points = [nudged(p0, t, sign * h) for t, h in directions for sign in (-1.0, 1.0)]
        sides = self._shared_sides([(*self._clip(p), p) for p in points])
        out = []
        for i, (t, h) in enumerate(directions):
            (v_lo, left), (v_hi, right) = (
                richardson_side(sides[2 * i + j]._image_jvp, p0, t, h, sign)
                for j, sign in enumerate((-1.0, 1.0)))  # fmt: skip
            out.append((left, right, value_jump(v_lo, v_hi)))
        return out

    def _shared_sides(self, clips: list[tuple]) -> list[Renderer]:
        """Renderers of ``clips`` ((topology, area topologies, params) each) whose padded
        sizes are one set, at least this renderer's: a chain of ``keep_buckets`` renderers
        (sizes only grow), then each rebuilt on the last one's sizes where they differ."""
        chain, r = [], self
        for topo, areas, p in clips:
            r = r.with_topology(topo, p, keep_buckets=True, areas=areas)
            chain.append(r)
        return [s if s._spec == r._spec else
                r.with_topology(s.topology, s.params0, keep_buckets=True, areas=s.areas)
                for s in chain]  # fmt: skip

    def _image_jvp(self, params: RenderParams, tangent: RenderParams):
        """(image, its JVP along ``tangent``) (H, W, 3) at ``params`` on this topology,
        float64 numpy (no stale check: a side's topology is used just past its event)."""
        image, deriv = _jvp_image(self._spec, (self._arrays, self._surface), params, tangent)
        return np.asarray(image, np.float64), np.asarray(deriv, np.float64)

    # -- topology management (numpy, outside jit) --------------------------------------------
    @property
    def signature(self):
        """The topology's signature, with each area light's samples and visible parts'."""
        return _signature(self.topology, self.areas)

    def holds(self, params: RenderParams) -> bool:
        """Whether the clipper at concrete ``params`` finds this renderer's topology."""
        return _signature(*self._clip(params)) == self.signature

    def _clip(self, params: RenderParams) -> tuple[Topology, tuple[AreaTopology, ...]]:
        topo = clip_at(self.scene, params)
        return topo, area_topologies(self.scene, params, topo)

    def _verified(self, params: RenderParams) -> Renderer:
        """``self`` (or a re-bucketed copy) after checking the topology holds at ``params``."""
        key = _leaf_key(params)
        if any(_same(key, k) for k in self._held):
            return self
        topo, areas = self._clip(params)
        if _signature(topo, areas) != self.signature:
            raise TopologyError(
                "Renderer: the topology does not hold at these parameters (the clipper finds "
                "another one there); use renderer.refresh(params) for a renderer of that "
                "topology, or Renderer(..., stale_check=False) for the smooth extension"
            )
        r = self._fitting(topo.vertex_xyz, params)
        if r is self:
            self._held = [key, *self._held[: _HELD_CACHE - 1]]
        return r

    def _fitting(self, xyz: np.ndarray, params: RenderParams) -> Renderer:
        """``self`` if every layer's slots suffice at vertices ``xyz``, else a copy whose slot
        buckets are counted there (with ``slot_margin``)."""
        tight = self._copy(slot_margin=1.0, _floor=None)
        tight._build(xyz, params)
        fits = all(new[2] <= old[2] for new, old in zip(tight._spec.layers, self._spec.layers))
        if fits:
            return self
        new = self._copy()
        new._build(xyz, params)
        return new

    def rebucketed(self, params: RenderParams) -> Renderer:
        """This topology with slot buckets re-counted at concrete ``params`` (the JAX vertices
        there, ``slot_margin`` head room): ``self`` when every layer still fits, else a new
        renderer of equal :attr:`signature` (its :meth:`split` key differs: one compilation for
        the new bucket). No clipper run: pair it with :meth:`refresh` / :meth:`holds`."""
        xyz = self._host_vertices(params)
        return self._fitting(xyz, params)

    def widened(self, params: RenderParams, factor: float = 2.0) -> Renderer:
        """This topology with ``factor`` × the slot head room (``slot_margin``), its buckets
        counted at concrete ``params``: for a fit whose *trial* step outgrew a slot bucket
        mid-solve (the overflow shows only at the trial point, so :meth:`rebucketed` at the
        accepted estimate would find the old buckets sufficient). Same :attr:`signature`, a
        new :meth:`split` key (one compilation); later refreshes keep the wider margin."""
        if not factor > 1:
            raise ValueError(f"Renderer.widened(factor=...) must be > 1, got {factor!r}")
        new = self._copy(slot_margin=self.slot_margin * factor)
        new._build(np.asarray(self.vertices(params), dtype=np.float64), params)
        return new

    def refresh(self, params: RenderParams) -> Renderer:
        """Re-run the exact clipper at ``params``: a renderer for the topology there — ``self``
        if it is unchanged and its slots suffice, a re-bucketed copy (same signature) if it is
        unchanged but an edge outgrew its slots. A new topology keeps at least this
        renderer's padded sizes (``with_topology(keep_buckets=True)``): a fit's outer loop
        then compiles its step once, not once per bucket its topologies pass through."""
        topo, areas = self._clip(params)
        if _signature(topo, areas) == self.signature:
            return self._fitting(topo.vertex_xyz, params)
        return self.with_topology(topo, params, keep_buckets=True, areas=areas)

    def with_topology(self, topo: Topology, params: RenderParams, *,
                      keep_buckets: bool = False, areas=None) -> Renderer:
        """A renderer of ``topo`` (made at ``params``) with this one's settings; with
        ``keep_buckets`` its padded sizes are at least this renderer's (never smaller).
        ``areas``: the area lights' samples at ``params`` (computed when not given)."""
        if areas is None:
            areas = area_topologies(self.scene, params, topo)
        new = self._copy(topology=topo, params0=params, areas=areas,
                         _floor=self._spec if keep_buckets else None)  # fmt: skip
        new._build(topo.vertex_xyz)
        return new

    def check(self, params: RenderParams, rtol: float | None = None) -> None:
        """Raise :class:`~jaxshade.errors.TopologyError` unless the JAX geometry reproduces the
        clipper at ``params``.

        The clipper is re-run at ``params``; its topology must equal this renderer's, and the
        JAX vertices must match the clipper's to ``rtol`` × scene diagonal. Default ``rtol``:
        1e-9 in float64; in float32, 1e3 × its machine epsilon (1.2e-4) — a vertex solved
        from three planes carries a few ulps times the solve's condition number.
        """
        if rtol is None:
            rtol = max(1e-9, 1e3 * float(jnp.finfo(self.dtype).eps))
        topo, areas = self._clip(params)
        if _signature(topo, areas) != self.signature:
            raise TopologyError("Renderer.check: the topology at these parameters differs")
        xyz = self._host_vertices(params)
        err = float(np.max(np.abs(xyz - topo.vertex_xyz), initial=0.0))
        tol = rtol * self.scene.diagonal
        if not err <= tol:
            raise TopologyError(
                f"Renderer.check: JAX geometry differs from the clipper by {err:.3e} "
                f"(tolerance {tol:.3e})"
            )


def _signature(topo: Topology, areas: tuple[AreaTopology, ...]) -> tuple:
    return (topo.signature(), tuple(a.signature() for a in areas))


def area_topologies(scene: Scene, params: RenderParams, topo: Topology) -> tuple[AreaTopology, ...]:
    """Each area light's samples and visible parts for the camera view of ``topo`` (made at
    ``params``): :func:`jaxshade.rendering.area.area_topology` on the scene at ``params``."""
    ks = area_lights(scene)
    if not ks:
        return ()
    at = scene_with_params(scene, params)
    return tuple(area_topology(at, topo, k) for k in ks)


def clip_at(scene: Scene, params: RenderParams, *, camera: bool = True) -> Topology:
    """The exact clipper's topology of ``scene`` at ``params``: lights and camera from
    ``params``, objects moved by ``params.motions`` (the plane table then in the unmoved
    scene's coordinates, which the motions act on: ``compute_topology(base=...)``)."""
    from ..topology import compute_topology

    moved = scene_with_params(scene, params)
    return compute_topology(moved, camera=camera, base=scene if params.motions else None)


def _apply(spec, dynamic, params: RenderParams):
    arrays, surf = dynamic
    return render_image(spec, arrays, surf, params)


def _eye(spec, dynamic, params: RenderParams):
    arrays, surf = dynamic
    dyn = (arrays, surf, params)
    call = program_store.stored("render-eye", functools.partial(render_eye_flagged, spec), spec,
                                dyn)  # fmt: skip
    return render_eye_flagged(spec, *dyn) if call is None else call(*dyn)


def _apply_over_eye(spec, dynamic, eye, params: RenderParams):
    arrays, surf = dynamic
    return render_over_eye(spec, arrays, surf, params, eye)


def _overflow(spec, dynamic, params: RenderParams):
    return slot_overflow(spec, dynamic[0], params)


@functools.partial(xla_jit, static_argnums=0)
def _jvp_image(spec, dynamic, params: RenderParams, tangent: RenderParams):
    return jax.jvp(functools.partial(_apply, spec, dynamic), (params,), (tangent,))


def _check_direction(params: RenderParams, tangent: RenderParams, step: float) -> None:
    """``ValueError`` unless ``tangent`` is a pytree like ``params`` and ``step`` > 0."""
    if jax.tree.structure(tangent) != jax.tree.structure(params):
        raise ValueError("Renderer.one_sided: the tangent must be a pytree like the params "
                         "(jax.tree.map(jnp.zeros_like, params), then the direction set; with "
                         "object motions, params_from_scene(scene, motions=True))")  # fmt: skip
    if not (np.isfinite(step) and step > 0):
        raise ValueError(f"Renderer.one_sided: step must be finite and > 0, got {step!r}")


def _is_traced(tree) -> bool:
    return any(isinstance(x, jax.core.Tracer) for x in jax.tree.leaves(tree))


def _leaf_key(params: RenderParams) -> tuple:
    """The values the topology and the slot counts depend on: light positions / directions,
    area lights' geometry, the camera and the object motions (intensities, radiances, ambient,
    background and bump tables change neither: an area light's horizon is cut in JAX)."""
    where = [lt.direction if isinstance(lt, DirectionalLightParams) else
             (lt.vertices, lt.translation, lt.rotation, lt.log_scale, lt.centre)
             if isinstance(lt, AreaLightParams) else lt.position
             for lt in params.lights]  # fmt: skip
    moves = [(m.translation, m.rotation, m.log_scale) for m in params.motions]
    return tuple(np.asarray(x) for x in jax.tree.leaves((where, params.camera, moves)))


def _same(a: tuple, b: tuple) -> bool:
    return len(a) == len(b) and all(
        x.shape == y.shape and np.array_equal(x, y) for x, y in zip(a, b, strict=True)
    )


def render(
    scene: Scene,
    params: RenderParams | None = None,
    *,
    coverage: AbstractCoverage | str = "exact",
    topology: Topology | None = None,
    dtype=None,
) -> Float[Array, "H W 3"]:
    """Render ``scene`` (at ``params``, default the scene's own values): a one-shot convenience.

    For repeated renders (fits, gradients, batches) build a :class:`Renderer` once.
    """
    r = Renderer(scene, topology, params=params, coverage=coverage, dtype=dtype)
    return r(r.params0)
