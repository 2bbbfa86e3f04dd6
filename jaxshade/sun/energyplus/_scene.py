"""An EnergyPlus model as a jaxshade scene: one object per EnergyPlus surface, named as it.

* A base surface is one polygon: its outline with its windows and doors cut out, the net area
  EnergyPlus divides by for the base surface's sunlit fraction. An opening strictly inside
  is a hole; one that touches or crosses the outline (a door on the floor line) is cut out of
  it (the wall notched), as EnergyPlus means it. An opening that splits its base in two, or
  removes all of it, is an ``InputError``.
* A window or door is its own polygon, in the hole it cuts.
* Shading surfaces are one-sided polygons whose front is the entered face; they block light
  from both sides, as EnergyPlus's mirrored copies (``Mir-...``) do.
* Interior partitions (Outside Boundary Condition ``Surface``, ``Zone`` or ``Space``) are left
  out: they lie inside the building, entered once per zone they bound.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import shapely
from shapely.geometry import Polygon as ShapelyPolygon

from ...errors import InputError
from ...scene.document import normalise_holes
from ...scene.generators import make_scene, material
from ...scene.model import Polygon, Scene, SceneObject
from ._geometry import EnergyPlusSurface, newell
from ._read import read_model
from ._surfaces import model_surfaces

INTERIOR = ("surface", "zone", "space")
MATERIAL = "energyplus"
# openings are cut from their base in the base's plane, on a grid of this size × the base's
# extent when an opening touches the outline (exact coordinates would leave slivers of 1e-16 m)
CUT_GRID = 2.0**-40


def _frame(ring: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(origin, e1, e2): an orthonormal frame of the ring's plane, e1 × e2 = its normal."""
    n = newell(ring)
    edges = np.roll(ring, -1, axis=0) - ring
    e1 = edges[int(np.argmax(np.linalg.norm(edges, axis=1)))]
    e1 = e1 / np.linalg.norm(e1)
    return ring[0], e1, np.cross(n, e1)


def _cut(base: EnergyPlusSurface, holes: list[EnergyPlusSurface]) -> tuple[np.ndarray, tuple]:
    """The base's outline and hole rings (3D) with ``holes`` cut out (module docstring)."""
    if not holes:
        return base.ring, ()
    o, e1, e2 = _frame(base.ring)

    def flat(r: np.ndarray) -> np.ndarray:
        return np.stack([(r - o) @ e1, (r - o) @ e2], axis=1)

    outline = ShapelyPolygon(flat(base.ring))
    cuts = [ShapelyPolygon(flat(h.ring)) for h in holes]
    extent = float(np.ptp(flat(base.ring), axis=0).max())
    tol = 1e-9 * extent
    inside = all(outline.exterior.distance(c) > tol for c in cuts) and all(
        outline.contains(c) for c in cuts) and all(
        cuts[i].distance(cuts[j]) > tol for i in range(len(cuts)) for j in range(i))
    if inside:  # exact: the entered vertices, the openings' own rings as holes
        return base.ring, tuple(o + flat(h.ring) @ np.stack([e1, e2]) for h in holes)
    left = shapely.difference(outline, shapely.union_all(cuts), grid_size=CUT_GRID * extent)
    names = ", ".join(repr(h.name) for h in holes)
    if left.is_empty or left.area <= tol * extent:
        raise InputError(f"{base.object_type} {base.name!r}: its openings ({names}) cover it")
    if left.geom_type != "Polygon":
        raise InputError(f"{base.object_type} {base.name!r}: its openings ({names}) cut it into "
                         f"{len(left.geoms)} pieces; EnergyPlus needs one base surface each")
    left = shapely.geometry.polygon.orient(left, 1.0)

    def lift(ring) -> np.ndarray:
        xy = np.asarray(ring.coords)[:-1]
        return o + xy[:, :1] * e1 + xy[:, 1:] * e2

    return lift(left.exterior), tuple(lift(r) for r in left.interiors)


def surfaces_scene(surfaces: list[EnergyPlusSurface], name: str) -> Scene:
    """The scene of ``surfaces`` (see the module docstring); validated."""
    kept = [s for s in surfaces if not (s.kind == "base" and s.boundary and
                                        s.boundary.lower() in INTERIOR)]
    kept_bases = {s.name for s in kept if s.kind == "base"}
    openings: dict[str, list[EnergyPlusSurface]] = {}
    for s in kept:
        if s.kind == "opening":
            openings.setdefault(s.base, []).append(s)
    objects = []
    for s in kept:
        if s.kind == "opening" and s.base not in kept_bases:
            continue  # a window in an interior partition
        outline, holes = _cut(s, openings.get(s.name, [])) if s.kind == "base" else (s.ring, ())
        objects.append(SceneObject(name=s.name, material=MATERIAL,
                                   polygons=(Polygon(vertices=outline, holes=holes),)))
    if not objects:
        raise InputError(f"{name}: the model has no surfaces to shade")
    # holes clockwise seen from the front, as a scene file's are: a window and the hole it
    # fills then run their shared edges opposite ways, as the faces of a solid do
    return normalise_holes(make_scene(name, objects, {MATERIAL: material((0.6, 0.6, 0.6))},
                                      lights=()))


def import_idf(path: str | os.PathLike) -> Scene:
    """The scene of an EnergyPlus model (``.idf`` or ``.epJSON``): world coordinates in metres,
    +x east, +y true north, +z up; one object per surface, named as the surface, so a
    sun study's ``--format energyplus`` columns are EnergyPlus's surface names.

    Raises:
        InputError: an unreadable model (EnergyPlus's own message, naming the object and the
            field), a reference to a missing zone, surface or window, a bad number, a geometry
            object not read here, openings that split or cover their base surface.
    """
    p = Path(path)
    doc = read_model(p)
    try:
        return surfaces_scene(model_surfaces(doc), p.stem)
    except InputError as e:
        raise InputError(f"{p}: {e}") from None


def energyplus_surfaces(path: str | os.PathLike) -> list[EnergyPlusSurface]:
    """The surfaces of an EnergyPlus model (``.idf`` or ``.epJSON``) in world coordinates, as
    EnergyPlus places them (:func:`~jaxshade.sun.energyplus.model_surfaces`); errors name the
    file, the object and the field."""
    p = Path(path)
    doc = read_model(p)
    try:
        return model_surfaces(doc)
    except InputError as e:
        raise InputError(f"{p}: {e}") from None


def model_site(doc: dict) -> tuple[float, float, float] | None:
    """(latitude °N, longitude °E, time zone hours from UTC) of a model's ``Site:Location``
    (epJSON as :func:`~jaxshade.sun.energyplus.read_model` gives it; EnergyPlus's defaults
    for fields left blank: 0, 0, 0), ``None`` when the model has none. ``InputError`` names
    the field when a value is not a number in range."""
    sites = doc.get("Site:Location") or {}
    if not sites:
        return None
    name, site = next(iter(sites.items()))
    out = []
    for field, lo, hi in (("latitude", -90.0, 90.0), ("longitude", -180.0, 180.0),
                          ("time_zone", -12.0, 14.0)):
        v = site.get(field, 0.0)
        if not (isinstance(v, int | float) and lo <= float(v) <= hi):
            raise InputError(f"Site:Location {name!r}: field {field!r} = {v!r} is not a "
                             f"number in [{lo:g}, {hi:g}]")
        out.append(float(v))
    return out[0], out[1], out[2]


def exterior_names(surfaces: list[EnergyPlusSurface]) -> list[str]:
    """The surfaces a hand-over schedules: base surfaces whose Outside Boundary Condition is
    ``Outdoors``, and every window and door (the fractions EnergyPlus's heat balance uses;
    shading surfaces need none, and EnergyPlus 25.2 cannot find its generated fins by name)."""
    return [s.name for s in surfaces if s.kind == "opening" or (
        s.kind == "base" and (s.boundary or "").lower() == "outdoors")]
