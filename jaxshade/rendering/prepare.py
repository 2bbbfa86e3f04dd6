"""Static preparation of a render (numpy, outside any trace): topology → padded typed arrays
and the jit key.

Every size is padded with the one bucket ladder (:func:`jaxshade.rendering.raster.bucket_size`), so
a topology change inside a size bucket reuses the compiled image. The rasterizer's slot buckets are
counted here, at given vertex positions, by the coverage strategy itself (``coverage.sized``), with
head room ``slot_margin`` for edges that lengthen in a fit. """

from __future__ import annotations

import dataclasses
import math

import jax
import numpy as np

from ..scene.model import Scene
from ..topology.types import VISIBLE, VISLIT, Topology
from .area import AreaTopology, area_arrays
from .arrays import BumpSpec, LayerGroup, RenderArrays, RenderSpec
from .bump import as_bump_mode, as_interpolant
from .camera import project_numpy
from .geometry import PlaneArrays
from .params import RenderParams, bump_material_names
from .raster import AbstractCoverage, Layer, bucket_size, layer_from_rings
from .shading import Surface, SurfaceTable

SIZE_KEYS = ("polygons", "planes", "vertices", "edges", "fragments", "slots")
_MIN = 8  # smallest padded size of planes, vertices, edges, fragments, slots


def check_min_sizes(min_sizes) -> dict[str, int]:
    """``Renderer(min_sizes=...)`` checked: a dict of the :data:`SIZE_KEYS` to ints >= 0."""
    if min_sizes is None:
        return {}
    if not isinstance(min_sizes, dict):
        raise TypeError(f"Renderer(min_sizes=...) must be a dict, got {type(min_sizes).__name__}")
    for k, v in min_sizes.items():
        if k not in SIZE_KEYS:
            raise ValueError(f"Renderer(min_sizes=...): unknown key {k!r} (one of {SIZE_KEYS})")
        if isinstance(v, bool) or not isinstance(v, int) or v < 0:
            raise ValueError(f"Renderer(min_sizes=...): {k} must be an int >= 0, got {v!r}")
    return dict(min_sizes)


def layer_fragments(topo: Topology, n_lights: int) -> list[np.ndarray]:
    """Fragment indices of each layer: VISIBLE first, then VISLIT of each light."""
    return [topo.select(VISIBLE)] + [topo.select(VISLIT, k) for k in range(n_lights)]


def _pad(a: np.ndarray, n: int, fill) -> np.ndarray:
    out = np.full((n, *a.shape[1:]), fill, dtype=a.dtype)
    out[: a.shape[0]] = a
    return out


def _size(n: int, least: dict[str, int], key: str) -> int:
    return bucket_size(n, max(_MIN, least.get(key, 0)))


def floor_sizes(least: dict[str, int], floor: RenderSpec | None,
                group: int | None = None) -> dict[str, int]:
    """``least`` raised to the padded sizes of ``floor``: its planes and vertices, and with
    ``group`` (0 = the visible layer, 1 = the light layers) that group's edges, fragments and
    slots. A fit's renderer for a new topology keeps the buckets of the one before, so the
    outer loop's solves share one compiled step instead of one per bucket they pass."""
    if floor is None:
        return least
    out = dict(least)
    sizes = {"planes": floor.n_planes, "vertices": floor.n_vertices}
    if group is not None and group < len(floor.layers):
        sizes.update(zip(("edges", "fragments", "slots"), floor.layers[group], strict=True))
    for k, v in sizes.items():
        out[k] = max(out.get(k, 0), int(v))
    return out


def plane_arrays(scene: Scene, topo: Topology, least: dict[str, int]) -> PlaneArrays:
    """The plane table relative to the scene centre, and the vertex labels, padded (numpy)."""
    lo, hi = scene.bounding_box()
    table = PlaneArrays.from_topology(topo, 0.5 * (lo + hi))
    n_planes = _size(len(topo.planes), least, "planes")
    vp = table.vertex_planes
    n_vertices = _size(vp.shape[0], least, "vertices")
    # padding vertices: three copies of plane 0 would be singular; any valid vertex works
    pad_row = vp[0] if len(vp) else np.zeros(3, np.int32)
    # origin and near stay traced, not static: scenes of equal padded sizes share one compilation
    return dataclasses.replace(
        table,
        kind=_pad(table.kind, n_planes, 0),
        light=_pad(table.light, n_planes, -1),
        obj=_pad(table.obj, n_planes, -1),
        fixed=_pad(table.fixed, n_planes, 0.0),
        a=_pad(table.a, n_planes, 0.0),
        b=_pad(table.b, n_planes, 0.0),
        vertex_planes=np.concatenate([vp, np.broadcast_to(pad_row, (n_vertices - len(vp), 3))]),
    )


def fragment_area_signs(layer: Layer, xy: np.ndarray) -> np.ndarray:
    """Sign (+1, -1, 0) of each fragment's shoelace area at ``xy`` (numpy)."""
    edges, frag = np.asarray(layer.edges), np.asarray(layer.edge_frag)
    live = frag >= 0
    p0, p1 = xy[edges[live, 0]], xy[edges[live, 1]]
    area2 = np.zeros(layer.n_frag)
    np.add.at(area2, frag[live], p0[:, 0] * p1[:, 1] - p1[:, 0] * p0[:, 1])
    scale = max(float(np.max(np.abs(xy), initial=1.0)), 1.0) ** 2
    return np.where(np.abs(area2) > 1e-6 * scale, np.sign(area2), 0).astype(np.int32)


def layer_group(
    topo: Topology,
    frag_lists: list[np.ndarray],
    xy: np.ndarray,
    coverage: AbstractCoverage,
    shape: tuple[int, int],
    least: dict[str, int],
    slot_margin: float,
) -> LayerGroup:
    """The layers of the given fragment lists, padded to one shared size and stacked."""
    h, w = shape
    members = []
    for frags in frag_lists:
        rings = [[r for r in topo.rings_of(int(f)) if len(r) >= 3] for f in frags]
        n_edges = sum(len(r) for rs in rings for r in rs)
        lay = layer_from_rings(rings, h, w, pad_to=max(n_edges, 1))
        need = coverage.slots_needed(lay, xy)
        members.append((lay, topo.frag_polygon[frags].astype(np.int32), need, n_edges))
    n_e = _size(max(m[3] for m in members), least, "edges")
    n_f = _size(max(len(m[1]) for m in members), least, "fragments")
    n_s = _size(math.ceil(max(m[2] for m in members) * slot_margin), least, "slots")
    return LayerGroup(
        edges=np.stack([_pad(np.asarray(m[0].edges), n_e, 0) for m in members]),
        edge_frag=np.stack([_pad(np.asarray(m[0].edge_frag), n_e, -1) for m in members]),
        frag_polygon=np.stack([_pad(m[1], n_f, 0) for m in members]),
        area_sign=np.stack([_pad(fragment_area_signs(m[0], xy), n_f, 0) for m in members]),
        n_frag=n_f,
        height=h,
        width=w,
        n_slots=n_s,
    )


def bump_specs(scene: Scene, interpolant) -> tuple[BumpSpec, ...]:
    """The static description of each bump-mapped material; the scene's mode strings become
    strategy objects here."""
    out = []
    for name in bump_material_names(scene):
        b = scene.materials[name].bump
        out.append(BumpSpec(tuple(float(r) for r in b.repeat), float(b.scale),
                            as_bump_mode(b.mode, "scene bump"), float(b.filter),
                            as_interpolant(interpolant, "Renderer")))  # fmt: skip
    return tuple(out)


def to_jax(tree, dtype):
    """numpy leaves → JAX arrays (floats in ``dtype``, integers int32, booleans as they are).

    Cast in numpy and moved with ``jax.device_put``, which compiles nothing (``jnp.asarray``
    of a numpy array compiles a small conversion program per shape and dtype)."""

    def one(v):
        v = np.asarray(v)
        if v.dtype.kind == "f":
            return v.astype(np.dtype(dtype))
        return v.astype(np.int32) if v.dtype.kind in "iu" else v

    return jax.device_put(jax.tree.map(one, tree))


def prepare(
    scene: Scene,
    topo: Topology,
    params: RenderParams,
    xyz: np.ndarray,
    *,
    coverage: AbstractCoverage,
    interpolant,
    shading_samples: int,
    slot_margin: float,
    least: dict[str, int],
    surface: SurfaceTable,
    dtype,
    floor: RenderSpec | None = None,
    areas: tuple[AreaTopology, ...] = (),
) -> tuple[RenderSpec, RenderArrays, Surface]:
    """The jit key and the typed arrays of a render of ``topo``.

    ``xyz`` (V, 3): the topology's vertices at ``params`` (the clipper's own, or the JAX
    solve's when re-bucketing at other parameters); the slot buckets are counted at their
    image positions under ``params.camera``. ``floor``: a spec whose padded sizes are not to
    be undercut (per layer group; see :func:`floor_sizes`). ``areas``: the area lights'
    samples and visible parts (:func:`jaxshade.rendering.area.area_topology`).
    """
    cam = scene.camera
    xy = project_numpy(xyz, params.camera, cam.width, cam.height)
    planes = plane_arrays(scene, topo, floor_sizes(least, floor))
    layers = layer_fragments(topo, len(scene.lights))
    shape = (cam.height, cam.width)
    visible = layer_group(topo, layers[:1], xy, coverage, shape, floor_sizes(least, floor, 0),
                          slot_margin)  # fmt: skip
    lit = (layer_group(topo, layers[1:], xy, coverage, shape, floor_sizes(least, floor, 1),
                       slot_margin) if len(layers) > 1 else None)  # fmt: skip
    sizes = [(g.edges.shape[1], g.n_frag, g.n_slots) if g is not None else (0, 0, 0)
             for g in (visible, lit)]  # fmt: skip
    spec = RenderSpec(
        height=cam.height,
        width=cam.width,
        n_planes=planes.kind.shape[0],
        n_vertices=planes.vertex_planes.shape[0],
        layers=tuple(sizes),
        coverage=coverage,
        bumps=bump_specs(scene, interpolant),
        shading_samples=shading_samples,
    )
    n_poly = len(surface.normal)
    rows = bucket_size(n_poly, least["polygons"]) if "polygons" in least else n_poly
    area = tuple(area_arrays(scene, a) for a in areas)
    arrays = to_jax(RenderArrays(planes, visible, lit, area), dtype)
    return spec, arrays, to_jax(surface.padded(rows).to_jax(), dtype)
