"""The reference image: exact coverage x shading, fragment by fragment (numpy + shapely).

Implements ``docs/image-model.md`` literally, for explicit fragments:

    I(p) = Σ_R [ cov(VISIBLE R, p)·ρ_R·(a + Σ_area k E_k(x_Rp))
                 + Σ_k cov(VISLIT R k, p)·shade_Rk(x_Rp) ] + (1 − Σ_R cov(VISIBLE R, p))·background

where x_Rp is the point where pixel p's centre ray meets R's plane, shade_Rk is point or
directional light k's diffuse + specular term there (:mod:`.shading`) and E_k area light k's
irradiance (:mod:`.area_light`: the visible part of the emitter from x, exactly, integrated
by Lambert's formula; area lights split no fragment, so they shade VISIBLE ones). It is written
to be read, not to be fast: one loop over fragments, vectorised over the pixels each one touches.
It shares no code with the JAX renderer (only the scene model and the topology), so agreement
between the two means something.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np

from ..scene.model import AreaLight, DirectionalLight, Light, PointLight, Scene
from .area_light import area_irradiance
from .camera import pinhole_frame, pixel_centre_directions, project, ray_plane
from .coverage import image_polygon, pixel_coverage_many
from .shading import ambient_term, direct_term, facing, shading_normals

if TYPE_CHECKING:  # annotations only: strings, never evaluated (__future__)
    from jaxtyping import Float

FragmentKind = Literal["visible", "vislit"]


@dataclass(frozen=True, eq=False)
class Fragment:
    """A planar piece of polygon ``polygon`` (global index, ``Scene.flat_polygons`` order).

    ``kind``: ``"visible"`` (seen by the camera; contributes ambient and occupies the pixel) or
    ``"vislit"`` (seen and reached by light ``light``; contributes that light's term).
    ``rings``: outer ring first, then holes, each (k, 3) world points in the polygon's plane.
    """

    polygon: int
    kind: FragmentKind
    light: int
    rings: tuple[Float[np.ndarray, "k 3"], ...]

    def __post_init__(self) -> None:
        if self.kind not in ("visible", "vislit"):
            raise ValueError(f"Fragment(kind=...) must be 'visible' or 'vislit', got {self.kind!r}")
        if self.kind == "vislit" and self.light < 0:
            raise ValueError(f"Fragment(kind='vislit') needs a light index >= 0, got {self.light}")
        rings = tuple(np.asarray(r, dtype=np.float64) for r in self.rings)
        for k, r in enumerate(rings):
            if r.ndim != 2 or r.shape[1] != 3 or r.shape[0] < 3:
                raise ValueError(
                    f"Fragment(rings=...): ring {k} must have shape (n >= 3, 3), got {r.shape}"
                )
        if not rings:
            raise ValueError("Fragment(rings=...) needs at least the outer ring, got none")
        object.__setattr__(self, "rings", rings)


def render_fragments(
    scene: Scene,
    fragments: Sequence[Fragment],
    *,
    eye: Float[np.ndarray, " 3"] | None = None,
    lights: Sequence[Light] | None = None,
) -> Float[np.ndarray, "H W 3"]:
    """The image of ``fragments`` seen by ``scene.camera`` (with ``eye`` moved if given).

    ``lights`` replaces ``scene.lights`` (same indexing as the fragments' ``light``). The
    fragments must already be the hidden-surface-removed, shadow-split pieces: VISIBLE pieces
    of different polygons must not overlap (nothing here resolves depth). Returns a float64
    array of shape (camera.height, camera.width, 3), linear values, not clipped.
    """
    cam = scene.camera
    frame = pinhole_frame(cam, eye)
    lights = tuple(scene.lights if lights is None else lights)
    flat = scene.flat_polygons()
    image = np.zeros((cam.height, cam.width, 3))
    covered = np.zeros((cam.height, cam.width))
    areas = [k for k, lt in enumerate(lights) if isinstance(lt, AreaLight)]

    for f in fragments:
        if not 0 <= f.polygon < len(flat):
            raise ValueError(f"render_fragments: fragment polygon {f.polygon} is not in the scene")
    blocks = pixel_coverage_many(
        [image_polygon([project(frame, ring) for ring in f.rings]) for f in fragments],
        cam.width, cam.height)
    for f, block in zip(fragments, blocks, strict=True):
        _, _, poly, material = flat[f.polygon]
        if block.values.size == 0:
            continue
        if f.kind == "visible":
            image[block.rows, block.cols] += block.values[:, None] * ambient_term(
                material.albedo, scene.ambient
            )
            covered[block.rows, block.cols] += block.values
            if areas:
                image[block.rows, block.cols] += block.values[:, None] * _area_terms(
                    scene, lights, areas, f.polygon, poly, material, frame, block)
            continue
        if f.light >= len(lights):
            raise ValueError(f"render_fragments: fragment light {f.light} but {len(lights)} lights")
        face = facing(poly, frame.eye)
        # x_fp: the pixel centre's ray meets the plane of the fragment (its polygon's plane)
        x = ray_plane(
            frame.eye, pixel_centre_directions(frame, block.cols, block.rows), face.normal,
            face.offset,
        )
        n_shade = shading_normals(poly, material, face, x)
        term = direct_term(x, n_shade, face, material, lights[f.light], frame.eye)
        image[block.rows, block.cols] += block.values[:, None] * term

    image += (1.0 - covered)[:, :, None] * float(scene.background)
    return image


def _area_terms(scene, lights, areas, g, poly, material, frame, block):
    """ρ · Σ_k E_k(x) (RGB, one row per pixel of ``block``) for the area lights ``areas`` on a
    VISIBLE fragment of polygon ``g``: zero for a one-sided polygon seen from its back."""
    face = facing(poly, frame.eye)
    if not face.shaded:
        return np.zeros((block.values.size, 3))
    x = ray_plane(frame.eye, pixel_centre_directions(frame, block.cols, block.rows),
                  face.normal, face.offset)  # fmt: skip
    n_shade = shading_normals(poly, material, face, x)
    lit = dataclasses.replace(scene, lights=tuple(lights))
    on = np.full(x.shape[0], g)
    e = sum(area_irradiance(lit, k, x, on, n_shade) for k in areas)
    return e[:, None] * np.asarray(material.albedo, dtype=np.float64)[None, :]


def fragments_from_topology(topo, vertices: Float[np.ndarray, "V 3"]) -> list[Fragment]:
    """The VISIBLE and VISLIT fragments of a topology, with vertex coordinates ``vertices``.

    ``vertices`` (V, 3) are the fragment vertices in world coordinates, e.g. from
    ``jaxshade.topology.recompute_vertices`` (or ``topo.vertex_xyz``, the clipper's own).
    LIT fragments (camera independent) are not part of the image and are skipped.
    """
    from ..topology.types import VISIBLE, VISLIT

    out = []
    for f in range(topo.n_fragments):
        kind = int(topo.frag_kind[f])
        if kind not in (VISIBLE, VISLIT):
            continue
        rings = tuple(vertices[idx] for idx in topo.rings_of(f))
        out.append(
            Fragment(
                polygon=int(topo.frag_polygon[f]),
                kind="visible" if kind == VISIBLE else "vislit",
                light=int(topo.frag_light[f]),
                rings=rings,
            )
        )
    return out


def resolve_lights(scene: Scene, lights=None) -> tuple[Light, ...]:
    """The scene's lights with overrides applied.

    ``lights``: None, or a sequence with one entry per scene light, or a mapping
    {light index: entry}. An entry is None (keep), a light of the same type as the scene's
    (replaces it), or a (3,) array: the new position of a point light / travel direction of a
    directional light, other fields kept.
    """
    out = list(scene.lights)
    if lights is None:
        return tuple(out)
    items = lights.items() if isinstance(lights, Mapping) else enumerate(lights)
    for k, val in items:
        if not 0 <= int(k) < len(out):
            raise ValueError(f"lights override: no light {k!r} in the scene ({len(out)} lights)")
        old = out[int(k)]
        if val is None:
            continue
        if isinstance(val, PointLight | DirectionalLight | AreaLight):
            if type(val) is not type(old):
                raise TypeError(
                    f"lights override {k}: a {type(val).__name__} cannot replace the scene's "
                    f"{type(old).__name__} at fixed topology"
                )
            out[int(k)] = val
            continue
        arr = np.asarray(val, dtype=np.float64)
        if arr.shape != (3,) or not np.all(np.isfinite(arr)):
            raise ValueError(f"lights override {k}: expected 3 finite numbers, got {val!r}")
        if isinstance(old, PointLight):
            out[int(k)] = PointLight(position=arr, intensity=old.intensity)
        else:
            out[int(k)] = DirectionalLight(direction=arr, irradiance=old.irradiance)
    return tuple(out)


def render_reference(
    scene: Scene,
    topo=None,
    *,
    lights=None,
    eye: Float[np.ndarray, " 3"] | None = None,
) -> Float[np.ndarray, "H W 3"]:
    """The reference image of ``scene`` (``image-model.md``), float64, shape (H, W, 3).

    ``topo``: a ``jaxshade.topology.types.Topology`` of ``scene``; computed with
    ``jaxshade.topology.compute_topology`` when not given. ``lights`` / ``eye`` override the
    scene's lights (see :func:`resolve_lights`) / camera eye *at fixed topology*: the fragment
    vertices are recomputed from their plane labels (``recompute_vertices``), which is what
    finite differences of the image with respect to a light or the eye need. Valid while the
    overrides stay close enough that the topology does not change.
    """
    from ..topology import compute_topology
    from ..topology.recompute import recompute_vertices

    if topo is None:
        topo = compute_topology(scene)
    resolved = resolve_lights(scene, lights)
    if lights is None and eye is None:
        vertices = topo.vertex_xyz
    else:
        moved = [lt.position if isinstance(lt, PointLight) else
                 lt.direction if isinstance(lt, DirectionalLight) else None
                 for lt in resolved]  # fmt: skip
        vertices = recompute_vertices(topo, scene, lights=moved, eye=eye)
    return render_fragments(
        scene, fragments_from_topology(topo, vertices), eye=eye, lights=resolved
    )
