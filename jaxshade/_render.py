"""The differentiable image: one entry point, :class:`Renderer` (and :func:`render`).

Pipeline for a fixed topology (``docs/conventions.md``, ``shared/spec/image-model.md``)::

    params ──geometry──▶ fragment vertices (3D) ──project──▶ image-space polygons
           ──raster────▶ exact coverage per layer ──shading──▶ image

Layers: layer 0 holds the VISIBLE fragments (ambient ρ·a, and the background where nothing is
visible); layer k + 1 holds the VISLIT fragments of light k (its diffuse and specular term).
Fragments within a layer never overlap, which is what lets the rasterizer report, per pixel,
either one interior fragment or an exact list of boundary coverages.

Static structure (the topology's integer arrays, padded to bucketed sizes) is passed to one
jitted function as traced arrays, so compilation happens once per *size bucket*, not once per
topology; the continuous parameters are a :class:`~jaxshade.params.RenderParams` pytree.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from . import raster
from .bump import bump_normal, filter_table
from .geometry import PlaneTable, light_sources, plane_equations, project, solve_vertices
from .params import (
    PointLightParams,
    RenderParams,
    bump_material_names,
    params_from_scene,
    scene_with_params,
)
from .raster import AbstractCoverage, ExactCoverage, SupersampledCoverage
from .scene import Scene
from .shading import SurfaceTable, pixel_points, shade_light, shading_normal, surface_arrays
from .topology.types import VISIBLE, VISLIT, Topology

SLOT_MARGIN = 1.5  # room for edges to lengthen during a fit before a re-bucket is needed


def bucket(n: int, minimum: int = 8) -> int:
    """Padded size for n items: the next power of two (≥ ``minimum``)."""
    n = max(int(n), minimum)
    return 1 << (n - 1).bit_length()


@dataclass(frozen=True)
class _BumpSpec:
    repeat: tuple[float, float]
    scale: float
    mode: str
    filter: float
    interpolant: str


@dataclass(frozen=True)
class _Spec:
    """Everything static about a render: the jit cache key."""

    height: int
    width: int
    n_planes: int
    n_vertices: int
    layers: tuple[tuple[int, int, int], ...]  # (edges, fragments, slots): visible, lights
    coverage: AbstractCoverage
    bumps: tuple[_BumpSpec, ...]
    shading_samples: int


def _layer_fragments(topo: Topology, n_lights: int) -> list[np.ndarray]:
    """Fragment indices of each layer: VISIBLE first, then VISLIT of each light."""
    return [topo.select(VISIBLE)] + [topo.select(VISLIT, k) for k in range(n_lights)]


def _layer_edges(topo: Topology, frags: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Directed edges (global vertex indices) of the given fragments, and their local fragment."""
    edges, owner = [], []
    for local, f in enumerate(frags):
        for ring in topo.rings_of(int(f)):
            if len(ring) < 3:
                continue
            edges.append(np.stack([ring, np.roll(ring, -1)], axis=1))
            owner.append(np.full(len(ring), local))
    if not edges:
        return np.zeros((0, 2), np.int32), np.zeros(0, np.int32)
    return np.concatenate(edges).astype(np.int32), np.concatenate(owner).astype(np.int32)


_SIZE_KEYS = ("polygons", "planes", "vertices", "edges", "fragments", "slots")


def _check_min_sizes(min_sizes) -> dict[str, int]:
    if min_sizes is None:
        return {}
    if not isinstance(min_sizes, dict):
        raise TypeError(f"Renderer(min_sizes=...) must be a dict, got {type(min_sizes).__name__}")
    for k, v in min_sizes.items():
        if k not in _SIZE_KEYS:
            raise ValueError(f"Renderer(min_sizes=...): unknown key {k!r} (one of {_SIZE_KEYS})")
        if isinstance(v, bool) or not isinstance(v, int) or v < 0:
            raise ValueError(f"Renderer(min_sizes=...): {k} must be an int >= 0, got {v!r}")
    return dict(min_sizes)


def _pad(a: np.ndarray, n: int, fill) -> np.ndarray:
    out = np.full((n, *a.shape[1:]), fill, dtype=a.dtype)
    out[: a.shape[0]] = a
    return out


class Renderer:
    """A compiled renderer of one scene for one topology.

    ``Renderer(scene)`` runs the exact clipper at the scene's own parameters;
    ``renderer(params)`` renders any parameters (valid while the topology is unchanged:
    :meth:`refresh` re-runs the clipper, :meth:`check` verifies). Images are float arrays of
    shape (height, width, 3), linear.

    Args:
        scene: the scene (camera size, materials, geometry).
        topology: a precomputed topology (``jaxshade.topology.compute_topology``); computed at
            ``params`` (or the scene's values) when omitted.
        params: the parameters the topology is computed at; defaults to the scene's.
        coverage: ``ExactCoverage()`` (default) or ``SupersampledCoverage(k)``.
        interpolant: bump-table interpolant, ``"bilinear"`` (Blinn's) or ``"bicubic"``.
        shading_samples: m ≥ 1; with m > 1 the light terms are the mean of the shading at
            m × m stratified points of each pixel instead of its centre — a named
            approximation against aliasing of bump maps finer than a pixel (Blinn §5); the
            default 1 is the image model exactly.
        dtype: float dtype of the computation (default: JAX's default float).
        slot_margin: head room of the rasterizer's slot buckets (edges lengthen in a fit).
        min_sizes: minimum padded sizes, a dict with any of the keys ``polygons``, ``planes``,
            ``vertices``, ``edges``, ``fragments``, ``slots`` (each rounded up to a power of
            two). Renderers of *different* small scenes with equal padded sizes, image size,
            light types and bump set share one compilation: a catalogue of test scenes
            compiles once instead of once per scene.
    """

    def __init__(
        self,
        scene: Scene,
        topology: Topology | None = None,
        *,
        params: RenderParams | None = None,
        coverage: AbstractCoverage | None = None,
        interpolant: str = "bilinear",
        shading_samples: int = 1,
        dtype=None,
        slot_margin: float = SLOT_MARGIN,
        min_sizes: dict[str, int] | None = None,
    ):
        from .topology import compute_topology

        self.scene = scene
        self.dtype = dtype or jnp.zeros(()).dtype
        self.params0 = params if params is not None else params_from_scene(scene, self.dtype)
        if topology is None:
            topology = compute_topology(scene_with_params(scene, self.params0))
        self.topology = topology
        self.coverage = coverage if coverage is not None else ExactCoverage()
        self.interpolant = interpolant
        if not isinstance(shading_samples, int) or shading_samples < 1:
            raise ValueError(
                f"Renderer(shading_samples=...) must be an integer >= 1, got {shading_samples!r}"
            )
        self.shading_samples = shading_samples
        self.slot_margin = slot_margin
        self.min_sizes = _check_min_sizes(min_sizes)
        self._surf = SurfaceTable.from_scene(scene)
        self._build()

    # -- static preparation ----------------------------------------------------------------
    def _build(self) -> None:
        scene, topo = self.scene, self.topology
        cam = scene.camera
        lo, hi = scene.bounding_box()
        origin = 0.5 * (lo + hi)
        table = PlaneTable.from_topology(topo, origin)
        least = self.min_sizes
        n_planes = bucket(len(topo.planes), max(8, least.get("planes", 0)))
        n_vertices = bucket(topo.vertex_planes.shape[0], max(8, least.get("vertices", 0)))
        arrays: dict[str, Any] = {
            "kind": _pad(table.kind, n_planes, 0),
            "light": _pad(table.light, n_planes, -1),
            "fixed": _pad(table.fixed_rel, n_planes, 0.0),
            "a": _pad(table.a_rel, n_planes, 0.0),
            "b": _pad(table.b_rel, n_planes, 0.0),
            # traced, not static: scenes of equal padded sizes share one compilation
            "origin": np.asarray(table.origin, dtype=np.float64),
            "near": np.asarray(table.near, dtype=np.float64),
        }
        # padding vertices: three copies of plane 0 would be singular; any valid vertex works
        vp = topo.vertex_planes.astype(np.int32)
        pad_row = vp[0] if len(vp) else np.zeros(3, np.int32)
        arrays["vertex_planes"] = np.concatenate(
            [vp, np.broadcast_to(pad_row, (n_vertices - len(vp), 3))]
        ).astype(np.int32)

        layers = _layer_fragments(topo, len(scene.lights))
        xy = self._xy_numpy()
        built = []
        for frags in layers:
            edges, owner = _layer_edges(topo, frags)
            if isinstance(self.coverage, SupersampledCoverage):
                need = raster.count_supersample_slots(
                    xy, edges, owner, cam.height, cam.width, self.coverage.k
                )
            else:
                need = raster.count_slots(xy, edges, owner, cam.height, cam.width)
            built.append((edges, owner, topo.frag_polygon[frags].astype(np.int32), need))
        # layer 0 (visible) on its own; the light layers share one padded size so that one
        # traced body serves every light (compile time independent of the number of lights)
        sizes = []
        for group in (built[:1], built[1:]):
            if not group:
                sizes.append((0, 0, 0))
                continue
            n_e = bucket(max(len(g[0]) for g in group), max(8, least.get("edges", 0)))
            n_f = bucket(max(len(g[2]) for g in group), max(8, least.get("fragments", 0)))
            n_s = bucket(int(np.ceil(max(g[3] for g in group) * self.slot_margin)),
                         max(8, least.get("slots", 0)))
            sizes.append((n_e, n_f, n_s))
        groups = (("vis", built[:1], sizes[0]), ("lit", built[1:], sizes[1]))
        for name, group, (n_e, n_f, _) in groups:
            if not group:
                continue
            arrays[f"edges_{name}"] = np.stack([_pad(g[0], n_e, 0) for g in group])
            arrays[f"owner_{name}"] = np.stack([_pad(g[1], n_e, -1) for g in group])
            arrays[f"fpoly_{name}"] = np.stack([_pad(g[2], n_f, 0) for g in group])
        bumps = []
        for name in bump_material_names(scene):
            b = scene.materials[name].bump
            bumps.append(
                _BumpSpec(
                    tuple(float(r) for r in b.repeat),
                    float(b.scale),
                    b.mode,
                    float(b.filter),
                    self.interpolant,
                )
            )
        self._spec = _Spec(
            height=cam.height,
            width=cam.width,
            n_planes=n_planes,
            n_vertices=n_vertices,
            layers=tuple(sizes),
            coverage=self.coverage,
            bumps=tuple(bumps),
            shading_samples=self.shading_samples,
        )
        self._arrays = {
            k: (jnp.asarray(v, self.dtype) if v.dtype.kind == "f" else jnp.asarray(v))
            for k, v in arrays.items()
        }
        n_poly = len(self._surf.normal)
        self._surf_arrays = surface_arrays(
            self._surf.padded(bucket(n_poly, max(1, least.get("polygons", 0)))
                              if "polygons" in least else n_poly),
            self.dtype,
        )

    def _xy_numpy(self) -> np.ndarray:
        """Image positions of the clipper's own vertices (for counting rasterizer slots)."""
        cam = self.scene.camera
        xyz = jnp.asarray(self.topology.vertex_xyz, dtype=jnp.float64 if jax.config.x64_enabled
                          else jnp.float32)
        xy, _ = project(xyz, self.params0.camera, cam.width, cam.height)
        return np.asarray(xy, dtype=np.float64)

    # -- the differentiable function ---------------------------------------------------------
    def __call__(self, params: RenderParams) -> Float[Array, "H W 3"]:
        return _render(self._spec, self._arrays, self._surf_arrays, params)

    image = __call__

    def split(self):
        """(static key, dynamic arrays, apply) with ``apply(arrays, params) == self(params)``.

        For callers that jit over renderers (the fits): renderers whose keys are equal share
        one compiled computation, with their topology passed in as arrays — a topology change
        inside the same size bucket costs no recompilation.
        """
        return self._spec, (self._arrays, self._surf_arrays), functools.partial(_apply, self._spec)

    def vertices(self, params: RenderParams) -> Float[Array, "V 3"]:
        """World positions of the topology's vertices at ``params`` (JAX, differentiable)."""
        n_v = self.topology.vertex_planes.shape[0]
        xyz = _vertices(self._arrays, params)
        return xyz[:n_v]

    # -- topology management (numpy, outside jit) --------------------------------------------
    @property
    def signature(self):
        return self.topology.signature()

    def refresh(self, params: RenderParams) -> Renderer:
        """Re-run the exact clipper at ``params``; ``self`` if the topology did not change."""
        from .topology import compute_topology

        topo = compute_topology(scene_with_params(self.scene, params))
        if topo.signature() == self.signature:
            return self
        return self.with_topology(topo, params)

    def with_topology(self, topo: Topology, params: RenderParams) -> Renderer:
        new = object.__new__(Renderer)
        new.__dict__.update(self.__dict__)
        new.topology, new.params0 = topo, params
        new._build()
        return new

    def check(self, params: RenderParams, rtol: float | None = None) -> None:
        """Raise ValueError unless the JAX geometry reproduces the clipper at ``params``.

        The clipper is re-run at ``params``; its topology must equal this renderer's, and the
        JAX vertices must match the clipper's to ``rtol`` × scene diagonal. Default ``rtol``:
        1e-9 in float64; in float32, 1e3 × its machine epsilon (1.2e-4) — a vertex solved
        from three planes carries a few ulps times the solve's condition number.
        """
        if rtol is None:
            rtol = max(1e-9, 1e3 * float(jnp.finfo(self.dtype).eps))
        from .topology import compute_topology

        topo = compute_topology(scene_with_params(self.scene, params))
        if topo.signature() != self.signature:
            raise ValueError("Renderer.check: the topology at these parameters differs")
        xyz = np.asarray(self.vertices(params), dtype=np.float64)
        err = float(np.max(np.abs(xyz - topo.vertex_xyz), initial=0.0))
        tol = rtol * self.scene.diagonal
        if not err <= tol:
            raise ValueError(
                f"Renderer.check: JAX geometry differs from the clipper by {err:.3e} "
                f"(tolerance {tol:.3e})"
            )


def _apply(spec: _Spec, dynamic, params: RenderParams):
    arrays, surf = dynamic
    return _render(spec, arrays, surf, params)


def _vertices(arrays, params: RenderParams):
    """World positions of all (padded) vertices at ``params``."""
    n, o = plane_equations(
        arrays["kind"],
        arrays["light"],
        arrays["fixed"],
        arrays["a"],
        arrays["b"],
        params.lights,
        params.camera,
        arrays["origin"],
        arrays["near"],
    )
    return solve_vertices(n, o, arrays["vertex_planes"], arrays["origin"])


TRACE_COUNT = [0]  # how many times _render was traced (compiled): observed by the tests


@functools.partial(jax.jit, static_argnums=0)
def _render(spec: _Spec, arrays, surf, params: RenderParams):
    TRACE_COUNT[0] += 1  # a Python side effect: runs at trace time only
    h, w = spec.height, spec.width
    xyz = _vertices(arrays, params)
    xy, _ = project(xyz, params.camera, w, h)
    tables = tuple(
        filter_table(t, b.filter) if b.filter > 0 else t
        for t, b in zip(params.bump_tables, spec.bumps, strict=True)
    )
    bump_fn = _make_bump_fn(spec.bumps, tables) if spec.bumps else None

    def ambient_values(poly, cols, rows):
        return surf["albedo"][poly] * params.ambient

    (ve, vf, vs), (le, lf, ls) = spec.layers
    image, covered = _layer_image(
        spec.coverage, xy, arrays["edges_vis"][0], arrays["owner_vis"][0],
        arrays["fpoly_vis"][0], vf, vs, h, w, ambient_values,
    )  # fmt: skip
    if params.lights:
        src, is_point = light_sources(params.lights)
        strength = jnp.stack(
            [lt.intensity if isinstance(lt, PointLightParams) else lt.irradiance
             for lt in params.lights]
        )  # fmt: skip
        lights = (src, jnp.asarray(is_point), strength)

        def one_light(inputs):
            k, edges, owner, fpoly = inputs

            light = (lights[0][k], lights[1][k], lights[2][k])

            def at(poly, cols, rows):
                x, view = pixel_points(params, surf, poly, cols, rows, w, h)
                normal = shading_normal(params, surf, poly, x, bump_fn)
                return shade_light(params, surf, light, poly, x, view, normal)

            def values(poly, cols, rows):
                m = spec.shading_samples
                if m == 1:  # the image model: shading at the pixel centre
                    return at(poly, cols, rows)

                # shading supersampling (an approximation against bump aliasing): the mean
                # of the shading at m x m stratified points of the pixel
                def one(s, acc):
                    dx = ((s % m) + 0.5) / m - 0.5
                    dy = ((s // m) + 0.5) / m - 0.5
                    return acc + at(poly, cols + dx, rows + dy)

                zero = jnp.zeros((*jnp.shape(cols), 3), xy.dtype)
                return jax.lax.fori_loop(0, m * m, one, zero) / (m * m)

            val, _ = _layer_image(spec.coverage, xy, edges, owner, fpoly, lf, ls, h, w, values)
            return val

        per_light = jax.lax.map(
            one_light,
            (jnp.arange(src.shape[0]), arrays["edges_lit"], arrays["owner_lit"],
             arrays["fpoly_lit"]),
        )  # fmt: skip
        image = image + per_light.sum(axis=0)
    return image + (1.0 - covered)[..., None] * params.background


def _layer_image(coverage, xy, edges, owner, fpoly, n_frag, n_slots, h, w, values):
    """Σ_f c_fp · values(f, p) over one layer, and Σ_f c_fp (both (H, W[, 3]))."""
    rows_c = jnp.arange(h, dtype=xy.dtype)[:, None] + 0.5
    cols_c = jnp.arange(w, dtype=xy.dtype)[None, :] + 0.5
    rows_c, cols_c = jnp.broadcast_arrays(rows_c, cols_c)
    if isinstance(coverage, SupersampledCoverage):
        k = coverage.k
        ids = raster.supersampled_ids(xy, edges, owner, n_frag, h, w, k, n_slots)  # (hk, wk)
        ids = ids.reshape(h, k, w, k).transpose(0, 2, 1, 3).reshape(h, w, k * k)

        def one_sample(s, carry):  # a loop, not unrolled: compile time independent of K
            img, cnt = carry
            idx = jax.lax.dynamic_index_in_dim(ids, s, axis=2, keepdims=False)
            hit = idx >= 0
            poly = fpoly[jnp.maximum(idx, 0)]
            img = img + jnp.where(hit[..., None], values(poly, cols_c, rows_c), 0.0)
            return img, cnt + hit

        zero = (jnp.zeros((h, w, 3), xy.dtype), jnp.zeros((h, w), xy.dtype))
        img, cnt = jax.lax.fori_loop(0, k * k, one_sample, zero)
        return img / (k * k), cnt / (k * k)
    lc = raster.exact_coverage(xy, edges, owner, n_frag, h, w, n_slots)
    # interior pixels: one fragment covers the whole pixel
    inside = lc.interior >= 0
    poly = fpoly[jnp.maximum(lc.interior, 0)]
    img = jnp.where(inside[..., None], values(poly, cols_c, rows_c), 0.0)
    cov = inside.astype(xy.dtype)
    # boundary entries: exact partial coverage of one fragment in one pixel
    used = lc.cell_frag >= 0
    bpoly = fpoly[jnp.maximum(lc.cell_frag, 0)]
    r = jnp.clip(lc.cell_row, 0, h - 1)
    c = jnp.clip(lc.cell_col, 0, w - 1)
    bval = values(bpoly, c.astype(xy.dtype) + 0.5, r.astype(xy.dtype) + 0.5)
    wgt = jnp.where(used, lc.cell_cov, 0.0)
    img = img.at[r, c].add(wgt[:, None] * bval)
    cov = cov.at[r, c].add(wgt)
    return img, cov


def _make_bump_fn(bumps, tables):
    def bump_fn(params, surf, poly, x, n):
        m = surf["bump"][poly]
        d = x - surf["p0"][poly]
        uv = jnp.einsum("...ij,...j->...i", surf["uv_grad"][poly], d) + surf["uv0"][poly]
        pu, pv = surf["pu"][poly], surf["pv"][poly]
        out = n
        for i, (b, t) in enumerate(zip(bumps, tables, strict=True)):
            nb = bump_normal(
                t, uv, n, pu, pv,
                repeat=b.repeat, scale=b.scale, mode=b.mode, interpolant=b.interpolant,
            )  # fmt: skip
            out = jnp.where((m == i)[..., None], nb, out)
        return out

    return bump_fn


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
    if isinstance(coverage, str):
        coverage = raster.parse_coverage(coverage)
    r = Renderer(scene, topology, params=params, coverage=coverage, dtype=dtype)
    return r(r.params0)


__all__ = ["Renderer", "bucket", "render"]
