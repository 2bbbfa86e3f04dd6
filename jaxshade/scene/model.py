"""The scene model of `jaxshade.scene/1` documents (``docs/scene-format.md``).

Everything here is plain numpy (float64) and immutable. A scene read from a file
(:func:`jaxshade.scene.document.load_scene`) or built in code (:mod:`jaxshade.scene.generators`)
is validated (:func:`jaxshade.scene.validate.validate_scene`) before it is used; constructing
these classes directly checks nothing, so call ``validate_scene`` on a scene you assemble by
hand. The JAX side never sees these classes: it reads the arrays it needs into its own
parameter pytrees (:mod:`jaxshade.rendering.params`).

Conventions
-----------
* Lengths are in scene units, angles in degrees where the format says ``_deg``.
* A polygon's outer ring is counter-clockwise seen from its front; its front normal follows the
  right-hand rule (Newell's method). Holes are stored clockwise seen from the front (normalised
  on load, whatever their orientation in the file).
* ``PointLight.position`` is where the light is; ``DirectionalLight.direction`` is the way the
  light *travels* (from the light toward the scene), not necessarily unit length.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import SceneError as SceneError  # re-exported: its old home

if TYPE_CHECKING:  # annotations only: strings, never evaluated (__future__)
    from jaxtyping import Float

FORMAT = "jaxshade.scene/1"


@dataclass(frozen=True, eq=False)
class Bump:
    """A Blinn bump table attached to a material (scene-format "materials[*].bump").

    ``table[r, c]`` is F at (u, v) = (c / w, r / h) in table units; one period.
    ``source`` keeps the JSON value of ``table`` (path, inline rows or pattern spec) so that
    saving a loaded scene writes back what was read.
    """

    table: Float[np.ndarray, "h w"]
    repeat: tuple[float, float] = (1.0, 1.0)
    scale: float = 1.0
    mode: str = "blinn"  # "blinn" | "scale_invariant"
    filter: float = 0.0  # smoothing width in table cells (Blinn section 5)
    source: Any = None


@dataclass(frozen=True, eq=False)
class Material:
    """How a surface reflects (``docs/image-model.md``).

    ``albedo``: (3,) diffuse reflectance per channel (RGB, each in [0, 1]); ``specular``: the
    Phong coefficient k_s ≥ 0 (0: no highlight); ``shininess``: the Phong exponent > 0;
    ``bump``: an optional :class:`Bump` table that perturbs the shading normal.
    """

    albedo: Float[np.ndarray, "3"]
    specular: float = 0.0
    shininess: float = 1.0
    bump: Bump | None = None


@dataclass(frozen=True, eq=False)
class LitRegion:
    """Part of a polygon's lit detail for one light: polygons in the parent polygon's plane."""

    light: int
    # each entry: (outer ring (n, 3), tuple of hole rings (m, 3))
    polygons: tuple[tuple[Float[np.ndarray, "n 3"], tuple[Float[np.ndarray, "m 3"], ...]], ...]


@dataclass(frozen=True, eq=False)
class Polygon:
    """A planar polygon, possibly with holes: the unit of geometry the clipper works on.

    ``vertices``: (n, 3) the outer ring, n ≥ 3, counter-clockwise seen from the front (the
    front normal follows the right-hand rule), not repeating its first vertex; ``holes``:
    rings (m, 3) inside it, in its plane (stored clockwise seen from the front); ``uv``:
    optional (n, 2) texture coordinates of the outer ring (an affine map of the plane, needed
    for a bump table), ``holes_uv`` the same for each hole; ``normals``: optional (n, 3) vertex
    normals for smooth shading (interpolated across the polygon); ``two_sided``: lit and
    shaded on both faces (else seen from the back it shows only ambient light, and it is lit
    on its front only); ``lit``: the lit regions per light,
    present only in a shadowed scene (``jaxshade shadows``). Scene units.
    """

    vertices: Float[np.ndarray, "n 3"]
    holes: tuple[Float[np.ndarray, "m 3"], ...] = ()
    uv: Float[np.ndarray, "n 2"] | None = None
    holes_uv: tuple[Float[np.ndarray, "m 2"], ...] | None = None
    normals: Float[np.ndarray, "n 3"] | None = None
    two_sided: bool = False
    lit: tuple[LitRegion, ...] | None = None  # present in a shadowed scene only

    @property
    def rings(self) -> tuple[Float[np.ndarray, "k 3"], ...]:
        """Outer ring first, then the holes."""
        return (self.vertices, *self.holes)


@dataclass(frozen=True, eq=False)
class SceneObject:
    """A named group of polygons with one material: what moves together
    (:meth:`Scene.with_motion`, ``ObjectMotion``) and what ``fit-object`` recovers.

    ``name``: unique in the scene; ``material``: a key of ``Scene.materials``;
    ``polygons``: its :class:`Polygon` s.
    """

    name: str
    material: str
    polygons: tuple[Polygon, ...]


@dataclass(frozen=True, eq=False)
class PointLight:
    """A point light: ``position`` (3,) in scene units, ``intensity`` I > 0; the irradiance
    at distance r is I / r² times the cosine of incidence."""

    position: Float[np.ndarray, "3"]
    intensity: float

    type = "point"


@dataclass(frozen=True, eq=False)
class DirectionalLight:
    """A light at infinity (the sun): ``direction`` (3,) the way the light *travels* (from the
    light toward the scene), any non-zero length; ``irradiance`` E > 0 on a surface facing it."""

    direction: Float[np.ndarray, "3"]
    irradiance: float

    type = "directional"


@dataclass(frozen=True, eq=False)
class AreaLight:
    """A polygonal Lambertian emitter: soft shadows (``docs/area-lights.md``).

    ``vertices``: (n, 3) its outer ring, n ≥ 3, planar, counter-clockwise seen from its
    *front*, the emitting face (the right-hand rule gives the front normal); ``holes``: rings
    (m, 3) in its plane (stored clockwise seen from the front); ``radiance`` L ≥ 0: the
    radiance leaving the front face, the same in every direction and channel; ``two_sided``:
    it emits from both faces. A light, not geometry: it casts no shadow and the camera does not
    see it; scene polygons occlude it. Its irradiance at x is L times the projected solid
    angle of the part of it that x sees (Lambert's formula; ``docs/image-model.md``).
    """

    vertices: Float[np.ndarray, "n 3"]
    radiance: float
    holes: tuple[Float[np.ndarray, "m 3"], ...] = ()
    two_sided: bool = False

    type = "area"

    @property
    def rings(self) -> tuple[Float[np.ndarray, "k 3"], ...]:
        """Outer ring first, then the holes."""
        return (self.vertices, *self.holes)


Light = PointLight | DirectionalLight | AreaLight


@dataclass(frozen=True, eq=False)
class Camera:
    """A pinhole camera (``docs/conventions.md``): ``eye`` (3,) where it is, ``target`` (3,)
    the point it looks at, ``up`` (3,) the image's up direction (not parallel to the view),
    ``fov_y_deg`` the vertical field of view in degrees (0, 180), and the image size
    ``width`` × ``height`` in pixels."""

    eye: Float[np.ndarray, "3"]
    target: Float[np.ndarray, "3"]
    up: Float[np.ndarray, "3"]
    fov_y_deg: float
    width: int
    height: int


@dataclass(frozen=True, eq=False)
class Scene:
    """A whole scene: what :func:`jaxshade.load_scene` returns and every stage reads.

    ``name``: a label; ``ambient``: the ambient light level ≥ 0; ``background``: the value of
    pixels no polygon covers; ``materials``: name → :class:`Material`; ``objects``: the
    :class:`SceneObject` s (their polygons, in order, are the scene's polygons: index g in
    :meth:`flat_polygons` is polygon g of topologies, renders and areas); ``lights``: point
    and directional lights (index k is light k everywhere); ``camera``: the :class:`Camera`;
    ``source_path``: the file it was read from, if any (relative bump-table paths resolve
    against it). Immutable: the ``with_*`` methods return changed copies.
    """

    name: str
    ambient: float
    background: float
    materials: dict[str, Material]
    objects: tuple[SceneObject, ...]
    lights: tuple[Light, ...]
    camera: Camera
    source_path: str | None = field(default=None, compare=False)

    def flat_polygons(self) -> list[tuple[int, int, Polygon, Material]]:
        """Every polygon in scene order: (object index, polygon index in object, polygon, material).

        The position in this list is the polygon's global index used by topology, rendering and
        ``jaxshade areas``.
        """
        out = []
        for oi, obj in enumerate(self.objects):
            mat = self.materials[obj.material]
            for pi, poly in enumerate(obj.polygons):
                out.append((oi, pi, poly, mat))
        return out

    def bump_material_names(self) -> tuple[str, ...]:
        """Names of the materials with a bump table, in the order of ``bump_tables``."""
        return tuple(name for name, m in self.materials.items() if m.bump is not None)

    def bounding_box(self) -> tuple[Float[np.ndarray, "3"], Float[np.ndarray, "3"]]:
        pts = np.concatenate([r for o in self.objects for p in o.polygons for r in p.rings])
        return pts.min(axis=0), pts.max(axis=0)

    @property
    def diagonal(self) -> float:
        """Length of the bounding-box diagonal of all polygons: the scene's length scale."""
        lo, hi = self.bounding_box()
        return float(np.linalg.norm(hi - lo))

    # -- copies with one thing changed: what scripts, commands and tests ask for most --------
    def with_light(
        self,
        k: int,
        *,
        position=None,
        direction=None,
        intensity: float | None = None,
        irradiance: float | None = None,
        vertices=None,
        holes=None,
        radiance: float | None = None,
    ) -> Scene:
        """A copy with light ``k`` changed: ``position`` / ``intensity`` for a point light,
        ``direction`` / ``irradiance`` for a directional one, ``vertices`` / ``holes`` /
        ``radiance`` for an area light (arguments left ``None`` keep their value; the copy is
        not validated again: :func:`jaxshade.validate_scene` it when the new emitter may be
        degenerate). Raises ``IndexError`` for a light that does not exist and ``ValueError``
        for a field the light does not have or a vector that is not 3 finite numbers."""
        if not -len(self.lights) <= k < len(self.lights):
            raise IndexError(f"Scene.with_light: light {k} does not exist ({len(self.lights)})")
        k = k % len(self.lights)
        light = self.lights[k]
        given = {"position": position, "direction": direction, "intensity": intensity,
                 "irradiance": irradiance, "vertices": vertices, "holes": holes,
                 "radiance": radiance}  # fmt: skip
        given = {name: v for name, v in given.items() if v is not None}
        allowed = ({"position", "intensity"} if isinstance(light, PointLight) else
                   {"vertices", "holes", "radiance"} if isinstance(light, AreaLight) else
                   {"direction", "irradiance"})  # fmt: skip
        wrong = sorted(set(given) - allowed)
        if wrong:
            raise ValueError(
                f"Scene.with_light: light {k} is {light.type}; it has no {', '.join(wrong)}")
        changes: dict[str, Any] = {}
        for name, v in given.items():
            if name in ("position", "direction"):
                changes[name] = _vector3(v, f"Scene.with_light({name}=...)")
            elif name == "vertices":
                changes[name] = np.asarray(v, dtype=np.float64).reshape(-1, 3)
            elif name == "holes":
                changes[name] = tuple(np.asarray(h, dtype=np.float64).reshape(-1, 3) for h in v)
            else:
                changes[name] = float(v)
        lights = list(self.lights)
        lights[k] = replace(light, **changes)
        return replace(self, lights=tuple(lights))

    def with_camera(self, **changes: Any) -> Scene:
        """A copy with camera fields changed, e.g. ``with_camera(width=64, height=64)`` or
        ``with_camera(eye=[0, -6, 4])`` (vectors become float64 arrays of shape (3,))."""
        for name in ("eye", "target", "up"):
            if name in changes:
                changes[name] = _vector3(changes[name], f"Scene.with_camera({name}=...)")
        return replace(self, camera=replace(self.camera, **changes))

    def with_eye(self, eye) -> Scene:
        """A copy with the camera's eye moved to ``eye`` (target, up and size kept)."""
        return self.with_camera(eye=eye)

    def with_motion(
        self, name: str | int, *, translation=(0.0, 0.0, 0.0), rotation=(0.0, 0.0, 0.0),
        scale: float = 1.0,
    ) -> Scene:
        """A copy with object ``name`` (or index) moved rigidly about its vertex centroid c:
        x' = c + translation + scale · R(rotation)(x − c), rotation an axis-angle vector in
        radians (:func:`jaxshade.scene.rigid.moved_scene`, numpy). ``ValueError`` for an unknown
        object or bad values."""
        from .rigid import moved_scene

        return moved_scene(self, name, translation=translation, rotation=rotation, scale=scale)

    def with_size(self, width: int, height: int | None = None) -> Scene:
        """A copy rendered at ``width`` × ``height`` pixels (``height`` defaults to ``width``)."""
        return self.with_camera(width=int(width), height=int(height if height else width))


def _vector3(v, what: str) -> Float[np.ndarray, "3"]:
    a = np.asarray(v, dtype=np.float64).reshape(-1)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{what} must be 3 finite numbers, got {v!r}")
    return a


def newell_normal(ring: Float[np.ndarray, "n 3"]) -> Float[np.ndarray, "3"]:
    """Unnormalised Newell normal of a closed ring (its length is twice the ring's area)."""
    ring = np.asarray(ring, dtype=np.float64)
    # subtract a vertex first: keeps precision for rings far from the origin (1e6 offsets)
    r = ring - ring[0]
    nxt = np.roll(r, -1, axis=0)
    return np.cross(r, nxt).sum(axis=0)


def newell_normals(rings: list[Float[np.ndarray, "k 3"]]) -> Float[np.ndarray, "R 3"]:
    """:func:`newell_normal` of every ring, the rings of one length at once: the same sums
    in the same order (bit-identical), without numpy's per-call cost (a 10,000-polygon site's
    frames and areas took seconds ring by ring)."""
    counts = np.asarray([len(r) for r in rings], dtype=np.int64)
    out = np.zeros((len(rings), 3))
    for k in sorted(set(counts.tolist())):  # (np.unique imports numpy.ma: 15 ms)
        rows = np.nonzero(counts == k)[0]
        ring = np.stack([np.asarray(rings[q], dtype=np.float64) for q in rows])  # (m, k, 3)
        r = ring - ring[:, :1]
        out[rows] = np.cross(r, np.roll(r, -1, axis=1)).sum(axis=1)
    return out


def dot3(a: Float[np.ndarray, "3"], b: Float[np.ndarray, "3"]) -> float:
    """a · b of two 3-vectors, the products summed left to right in float64.

    Not ``a @ b``: that is BLAS, and BLAS kernels sum a 3-vector in their own order (on an
    AVX-512 machine OpenBLAS's differs from its AVX2 one in the last bit), so a product made
    one polygon at a time and the same product made for many rows (:func:`row_dots`) would
    agree on some machines only. Elementwise arithmetic is the same everywhere."""
    return float(a[0] * b[0] + a[1] * b[1] + a[2] * b[2])


def norm3(a: Float[np.ndarray, "3"]) -> float:
    """|a| of a 3-vector as ``sqrt(dot3(a, a))`` (``np.linalg.norm`` of a vector is BLAS)."""
    return math.sqrt(dot3(a, a))


def row_dots(a: Float[np.ndarray, "n 3"], b: Float[np.ndarray, "n 3"]) -> Float[np.ndarray, " n"]:
    """:func:`dot3` of every row pair, bit for bit (the same elementwise arithmetic)."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    if not len(a):
        return np.zeros(0)
    return a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1] + a[:, 2] * b[:, 2]


def row_norms(a: Float[np.ndarray, "n 3"]) -> Float[np.ndarray, " n"]:
    """:func:`norm3` of every row, bit for bit."""
    return np.sqrt(row_dots(a, a))


def ring_means(rings: list[Float[np.ndarray, "k 3"]]) -> Float[np.ndarray, "R 3"]:
    """Each ring's vertex mean, the rings of one length at once: numpy sums a (k, 3) ring's
    rows and a stack's axis 1 in the same order, so each mean is ``ring.mean(axis=0)`` bit
    for bit (checked on 19,366 rings, data/, two sites and random ones offset by 1e6)."""
    counts = np.asarray([len(r) for r in rings], dtype=np.int64)
    out = np.zeros((len(rings), 3))
    for k in sorted(set(counts.tolist())):  # (np.unique imports numpy.ma: 15 ms)
        rows = np.nonzero(counts == k)[0]
        out[rows] = np.stack([np.asarray(rings[q], dtype=np.float64) for q in rows]).mean(axis=1)
    return out


def polygon_planes(
    polys: list[Polygon],
) -> tuple[Float[np.ndarray, "N 3"], Float[np.ndarray, " N"]]:
    """:func:`polygon_plane` of every polygon, bit for bit: the normals and means batched
    (:func:`newell_normals`, :func:`ring_means`), the offsets by :func:`row_dots`."""
    rings = [p.vertices for p in polys]
    n = newell_normals(rings).reshape(-1, 3)
    n /= row_norms(n)[:, None]
    o = row_dots(n, ring_means(rings).reshape(-1, 3))
    return n, o


def polygon_plane(poly: Polygon) -> tuple[Float[np.ndarray, "3"], float]:
    """Unit front normal n and offset o of the polygon's plane {x : n·x = o}."""
    n = newell_normal(poly.vertices)
    n = n / norm3(n)
    return n, dot3(n, poly.vertices.mean(axis=0))
