"""The topology contract: fragments whose vertices are named by planes.

This is the seam between the exact discrete clipper (numpy + shapely, never differentiated) and
the continuous geometry (JAX, :mod:`jaxshade.rendering.geometry`; numpy,
:func:`recompute_vertices`). See ``docs/topology.md`` for the narrative
and the why.

Planes
------
Every plane is a row of the planes table; ``kind`` says how to build it from the parameters:

=========  ==================================================================================
FIXED      ``fixed[p] = (nx, ny, nz, o)``: the plane {x : n·x = o}. Receiver planes, receiver
           edge planes (through the edge, normal n_R × edge direction), and other polygons'
           planes (where an occluder is cut by the receiver's plane).
SHADOW     through light ``light[p]`` and the occluder edge ``a[p] -> b[p]``:
           point light L: n = (a − L) × (b − L);  directional light travelling along d:
           n = (b − a) × d;  in both cases o = n·a.
SIGHT      through the eye E and the occluder edge a -> b: n = (a − E) × (b − E), o = n·a.
NEAR       the camera's near plane: n = (target − eye)/|target − eye|, o = n·eye + fixed[p, 3];
           fixed[p, :3] = 0 (n comes from the camera: the signature is eye-independent).
=========  ==================================================================================

A vertex is the intersection of three planes ``vertex_planes[v] = (receiver, p, q)``; the first
is always the fragment's receiver plane. Normals need not be unit length; the solution does not
depend on their scale.

Fragments
---------
``frag_kind`` is one of

* ``LIT``: the part of the receiver's face that light ``frag_light`` reaches (front face of a
  one-sided polygon, the side facing the light of a two-sided one). Camera independent: this is
  the paper's "lighted detail" polygon of the shadowed scene.
* ``VISIBLE``: the part of the receiver that the camera sees (in front of the near plane, not
  hidden by anything nearer the eye).
* ``VISLIT``: VISIBLE ∩ LIT for light ``frag_light``, present only when the eye and the light
  are on the same lit side of the receiver (image-model.md: otherwise the light adds nothing).

A fragment has one outer ring and zero or more holes. Within a kind (and light), fragments of
different receivers never overlap; one receiver may have several fragments of the same kind.
Ring orientation: outer rings are counter-clockwise seen from the receiver's front, holes
clockwise (the same convention as the scene).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from ..errors import TopologyError as TopologyError  # re-exported

if TYPE_CHECKING:  # annotations only: strings, never evaluated (__future__)
    from jaxtyping import Float, Int

FIXED, SHADOW, SIGHT, NEAR = 0, 1, 2, 3
SHARED_OBJ = -2  # Planes.obj of a row that planes of two objects share (coincident planes)
LIT, VISIBLE, VISLIT = 0, 1, 2

PLANE_KIND_NAMES = {FIXED: "fixed", SHADOW: "shadow", SIGHT: "sight", NEAR: "near"}
FRAGMENT_KIND_NAMES = {LIT: "lit", VISIBLE: "visible", VISLIT: "vislit"}


@dataclass(frozen=True, eq=False)
class Planes:
    kind: Int[np.ndarray, " P"]
    light: Int[np.ndarray, " P"]  # light index for SHADOW, -1 otherwise
    fixed: Float[np.ndarray, "P 4"]  # (n, o) for FIXED; fixed[:, 3] = near distance for NEAR
    a: Float[np.ndarray, "P 3"]  # edge start for SHADOW / SIGHT (zeros otherwise)
    b: Float[np.ndarray, "P 3"]  # edge end for SHADOW / SIGHT
    # provenance: index of the object whose motion moves the plane (FIXED: the polygon's
    # object; SHADOW/SIGHT: the occluder edge's), -1 for none (NEAR), SHARED_OBJ for a row
    # two objects share; None when unknown (a table built by hand). Not in the signature.
    obj: Int[np.ndarray, " P"] | None = None

    def __len__(self) -> int:
        return int(self.kind.shape[0])


@dataclass(frozen=True, eq=False)
class Topology:
    """Plane-labelled fragments of every polygon of a scene, for fixed discrete structure.

    Ragged arrays use offsets: fragment f owns rings ``frag_ring_start[f]:frag_ring_start[f+1]``
    (the first is the outer ring), ring r owns vertices ``ring_start[r]:ring_start[r+1]``.
    """

    planes: Planes
    receiver_plane: Int[np.ndarray, " N"]  # plane index of each polygon's own plane (FIXED)
    frag_polygon: Int[np.ndarray, " F"]  # global polygon index (Scene.flat_polygons order)
    frag_kind: Int[np.ndarray, " F"]  # LIT | VISIBLE | VISLIT
    frag_light: Int[np.ndarray, " F"]  # light index, -1 for VISIBLE
    frag_ring_start: Int[np.ndarray, " F+1"]
    ring_start: Int[np.ndarray, " R+1"]
    vertex_planes: Int[np.ndarray, "V 3"]
    # The exact vertices: recomputed from the labels at the scene's parameters (the same
    # numbers recompute_vertices(topo, scene) returns). The clipper's own snapped coordinates
    # are kept in vertex_snapped; the two agree within a few grid units / sin(angle).
    vertex_xyz: Float[np.ndarray, "V 3"]
    near: float = 0.0  # the camera near distance used (0 when no camera fragments)
    # reference point for solving the 3x3 systems (scene bounding-box centre): precision only
    origin: Float[np.ndarray, "3"] = field(default_factory=lambda: np.zeros(3))
    # the clipper's snapped coordinates in 3D, and the snap grid of each vertex's receiver
    vertex_snapped: Float[np.ndarray, "V 3"] | None = None
    vertex_grid: Float[np.ndarray, " V"] | None = None

    @property
    def n_fragments(self) -> int:
        return int(self.frag_polygon.shape[0])

    def rings_of(self, f: int) -> list[Int[np.ndarray, " k"]]:
        """Vertex indices of each ring of fragment f (outer first)."""
        r0, r1 = self.frag_ring_start[f], self.frag_ring_start[f + 1]
        return [np.arange(self.ring_start[r], self.ring_start[r + 1]) for r in range(r0, r1)]

    def select(self, kind: int, light: int = -1) -> Int[np.ndarray, " k"]:
        """Indices of the fragments of one kind (and light)."""
        m = self.frag_kind == kind
        if kind != VISIBLE:
            m &= self.frag_light == light
        return np.nonzero(m)[0]

    def signature(self) -> tuple:
        """A hashable summary of the discrete structure: equal signatures mean the same topology.

        Two topologies with equal signatures have the same fragments and vertex labels, so a
        geometry compiled for one serves the other.
        """
        p = self.planes
        return (
            p.kind.tobytes(),
            p.light.tobytes(),
            p.fixed.tobytes(),
            p.a.tobytes(),
            p.b.tobytes(),
            self.frag_polygon.tobytes(),
            self.frag_kind.tobytes(),
            self.frag_light.tobytes(),
            self.frag_ring_start.tobytes(),
            self.ring_start.tobytes(),
            self.vertex_planes.tobytes(),
        )
