"""EnergyPlus's surfaces in world coordinates, as EnergyPlus places them.

Conventions (EnergyPlus Input Output Reference, checked against the world vertices EnergyPlus
25.2 reports with ``Output:Surfaces:List, DetailsWithVertices``; ``tests/test_energyplus_import``):

* Axes: metres, +x east, +y true north, +z up (the sun-study axes).
* ``GlobalGeometryRules``: vertices are entered from its starting corner, clockwise or
  counter-clockwise seen from outside. Every ring here is stored as EnergyPlus stores it:
  counter-clockwise seen from outside (the front normal points out), starting at the upper
  left corner, so ``ring[1]`` is the lower left corner that ``Window`` / ``Door`` positions and
  overhangs are measured from.
* Relative coordinates: a zone's surfaces are rotated by the zone's Direction of Relative North
  and moved by its origin, then the whole building is rotated by the Building's North Axis; a
  rotation by θ° turns (x, y) clockwise seen from above: (x cos θ + y sin θ, −x sin θ + y cos θ).
  ``Shading:Building:Detailed`` turns with the north axis only; ``Shading:Site:Detailed`` is
  world. World coordinates: every origin and angle is ignored (EnergyPlus warns and does so).
* Simple ``Window`` / ``Door`` / ``GlazedDoor``: a rectangle at (Starting X, Starting Z) from its
  base surface's lower left corner, along the base's horizontal and up its slope.
* Overhangs and fins are rectangles built on their window (its lower left corner, width and
  height): an overhang's wall edge lies Height above the window's top from −Left to
  width + Right; its outer edge leaves the wall at the tilt from the window (90° = horizontal):
  Depth·sin(tilt) out, Depth·cos(tilt) up. A fin stands at −Left Extension (left) or
  width + Right Extension (right), from Distance Below the bottom to Distance Above the top, its
  outer edge Depth·sin(tilt) out and Depth·cos(tilt) along the wall's horizontal (both fins
  lean the same way, as EnergyPlus builds them). ``:Projection`` forms give Depth as a fraction
  of the window's height (overhang) or width (fin).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ...errors import InputError

if TYPE_CHECKING:  # annotations only: strings, never evaluated (__future__)
    from jaxtyping import Float

CORNERS = ("UpperLeftCorner", "LowerLeftCorner", "LowerRightCorner", "UpperRightCorner")
BASE_TYPES = ("BuildingSurface:Detailed", "Wall:Detailed", "RoofCeiling:Detailed",
              "Floor:Detailed")
SIMPLE_OPENINGS = ("Window", "Door", "GlazedDoor")
SHADING_DETAILED = ("Shading:Site:Detailed", "Shading:Building:Detailed",
                    "Shading:Zone:Detailed")
# geometry EnergyPlus accepts that this importer does not read: refused, never dropped silently
UNSUPPORTED = ("Wall:Exterior", "Wall:Adiabatic", "Wall:Underground", "Roof",
               "Floor:GroundContact", "Floor:Adiabatic", "Ceiling:Adiabatic", "Shading:Site",
               "Shading:Building", "Window:Interzone", "Door:Interzone", "GlazedDoor:Interzone",
               "Wall:Interzone", "Floor:Interzone", "Ceiling:Interzone")


@dataclass(frozen=True)
class EnergyPlusSurface:
    """One EnergyPlus surface, placed in the world.

    Attributes:
        name: the surface's name as written in the model (EnergyPlus matches names without
            regard to case).
        kind: ``"base"`` (a heat-transfer surface), ``"opening"`` (a window or door in its
            base surface) or ``"shading"``.
        object_type: the EnergyPlus object it came from (``"Wall:Detailed"``, ``"Shading:Fin"``...).
        ring: (n, 3) world vertices, metres, counter-clockwise seen from outside, from the upper
            left corner (EnergyPlus's order; the gross outline, openings not cut out).
        base: the base surface of an opening or a zone shading surface, else ``None``.
        boundary: a base surface's Outside Boundary Condition (``"Outdoors"``, ``"Ground"``...).
    """

    name: str
    kind: str
    object_type: str
    ring: Float[np.ndarray, "n 3"]
    base: str | None = None
    boundary: str | None = None


@dataclass(frozen=True)
class Placement:
    """How entered coordinates become world coordinates (``GlobalGeometryRules`` and angles)."""

    corner: str
    clockwise: bool
    world: bool
    north_deg: float
    zones: dict[str, tuple[float, np.ndarray]]  # upper-case zone name -> (degrees, origin)


def number_field(fields: dict, key: str, where: str, default: float = 0.0) -> float:
    """A numeric field; EnergyPlus reads a blank numeric field without a default as 0."""
    v = fields.get(key, default)
    if isinstance(v, str) and v.lower() in ("", "autocalculate", "autosize"):
        v = default
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise InputError(f"{where} field {key}: expected a finite number, got {v!r}")
    return float(v)


def _single(doc: dict, kind: str) -> dict:
    objs = doc.get(kind) or {}
    return next(iter(objs.values())) if objs else {}


def placement(doc: dict) -> Placement:
    """The model's vertex rules, north axis and zone origins (missing ``GlobalGeometryRules``:
    EnergyPlus's defaults, UpperLeftCorner, Counterclockwise, Relative)."""
    g = _single(doc, "GlobalGeometryRules")
    corner = g.get("starting_vertex_position", "UpperLeftCorner")
    direction = g.get("vertex_entry_direction", "Counterclockwise")
    system = g.get("coordinate_system", "Relative")
    where = "GlobalGeometryRules"
    if corner not in CORNERS:
        raise InputError(f"{where} field starting_vertex_position: {corner!r} is not one of "
                         f"{CORNERS}")
    if direction not in ("Clockwise", "Counterclockwise"):
        raise InputError(f"{where} field vertex_entry_direction: {direction!r}")
    if system not in ("Relative", "World", "Absolute"):
        raise InputError(f"{where} field coordinate_system: {system!r}")
    north = number_field(_single(doc, "Building"), "north_axis", "Building")
    zones = {}
    for name, z in (doc.get("Zone") or {}).items():
        w = f"Zone {name!r}"
        origin = np.array([number_field(z, f"{c}_origin", w) for c in "xyz"])
        zones[name.upper()] = (number_field(z, "direction_of_relative_north", w), origin)
    return Placement(corner=corner, clockwise=direction == "Clockwise",
                     world=system != "Relative", north_deg=north, zones=zones)


def rotate_z(points: np.ndarray, deg: float) -> np.ndarray:
    """EnergyPlus's rotation by ``deg``: clockwise seen from above (x, y only)."""
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    x, y = points[:, 0].copy(), points[:, 1].copy()
    out = points.copy()
    out[:, 0], out[:, 1] = x * c + y * s, -x * s + y * c
    return out


def to_world(points: np.ndarray, pl: Placement, zone: str | None, where: str,
             building: bool = True) -> np.ndarray:
    """Entered coordinates → world: zone rotation and origin (``zone``), then the north axis
    (``building``); nothing in world coordinates."""
    if pl.world:
        return points
    out = points
    if zone is not None:
        if zone.upper() not in pl.zones:
            raise InputError(f"{where} field zone_name: no Zone named {zone!r}")
        deg, origin = pl.zones[zone.upper()]
        out = rotate_z(out, deg) + origin
    return rotate_z(out, pl.north_deg) if building else out


def internal_order(points: np.ndarray, pl: Placement) -> np.ndarray:
    """The entered ring in EnergyPlus's order: counter-clockwise, upper left corner first."""
    ring = points if not pl.clockwise else np.concatenate([points[:1], points[:0:-1]])
    k = CORNERS.index(pl.corner)  # the entered first vertex is this corner of the CCW order
    return np.roll(ring, k, axis=0)


def vertex_list(fields: dict, where: str) -> np.ndarray:
    """The ``vertices`` array of a detailed surface, (n, 3)."""
    vs = fields.get("vertices")
    if not isinstance(vs, list) or len(vs) < 3:
        raise InputError(f"{where} field vertices: at least 3 vertices are needed")
    return np.array([[number_field(v, f"vertex_{c}_coordinate", f"{where} vertex {i + 1}")
                      for c in "xyz"] for i, v in enumerate(vs)])


def fenestration_vertices(fields: dict, where: str) -> np.ndarray:
    """The 3 or 4 vertices of a ``FenestrationSurface:Detailed`` (flat fields; a Number of
    Vertices left to autocalculate is the count of vertices entered)."""
    entered = sum(f"vertex_{k}_x_coordinate" in fields for k in range(1, 5))
    n = int(number_field(fields, "number_of_vertices", where, default=entered))
    if n not in (3, 4):
        raise InputError(f"{where} field number_of_vertices: {n} (EnergyPlus allows 3 or 4)")
    return np.array([[number_field(fields, f"vertex_{k}_{c}_coordinate", where) for c in "xyz"]
                     for k in range(1, n + 1)])


def newell(ring: np.ndarray) -> np.ndarray:
    """The unit normal by the right-hand rule (Newell's method)."""
    nxt = np.roll(ring, -1, axis=0)
    n = np.array([np.sum((ring[:, 1] - nxt[:, 1]) * (ring[:, 2] + nxt[:, 2])),
                  np.sum((ring[:, 2] - nxt[:, 2]) * (ring[:, 0] + nxt[:, 0])),
                  np.sum((ring[:, 0] - nxt[:, 0]) * (ring[:, 1] + nxt[:, 1]))])
    return n / np.linalg.norm(n)


def surface_frame(ring: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(along, up, out): the base's horizontal to the right seen from outside, up its slope, and
    its outward normal (EnergyPlus's frame from azimuth and tilt; for a horizontal surface,
    along its lower edge, ``ring[1]`` → ``ring[2]``)."""
    out = newell(ring)
    along = np.cross([0.0, 0.0, 1.0], out)
    if np.linalg.norm(along) < 1e-9:
        along = ring[2] - ring[1]
        along = along - out * float(along @ out)
    along = along / np.linalg.norm(along)
    return along, np.cross(out, along), out


def rectangle(ll: np.ndarray, along: np.ndarray, up: np.ndarray, x: float, z: float,
              length: float, height: float) -> np.ndarray:
    """The rectangle [x, x+length] × [z, z+height] of a frame, upper left first, CCW."""
    def p(a: float, b: float) -> np.ndarray:
        return ll + a * along + b * up

    return np.array([p(x, z + height), p(x, z), p(x + length, z), p(x + length, z + height)])


def window_size(win: np.ndarray) -> tuple[float, float]:
    """(width, height) of a window ring in EnergyPlus's order (upper left, lower left, ...)."""
    return float(np.linalg.norm(win[2] - win[1])), float(np.linalg.norm(win[0] - win[1]))


def overhang(win: np.ndarray, f: dict, where: str, projection: bool) -> np.ndarray:
    """A ``Shading:Overhang(:Projection)`` rectangle: outer left, wall left, wall right,
    outer right (EnergyPlus's order)."""
    along, up, out = surface_frame(win)
    w, h = window_size(win)
    above = number_field(f, "height_above_window_or_door", where)
    tilt = math.radians(number_field(f, "tilt_angle_from_window_door", where, default=90.0))
    left = number_field(f, "left_extension_from_window_door_width", where)
    right = number_field(f, "right_extension_from_window_door_width", where)
    depth = (number_field(f, "depth_as_fraction_of_window_door_height", where) * h if projection
             else number_field(f, "depth", where))
    edge = win[1] + (h + above) * up
    reach = depth * (math.cos(tilt) * up + math.sin(tilt) * out)
    a, b = edge - left * along, edge + (w + right) * along
    return np.array([a + reach, a, b, b + reach])


def fins(win: np.ndarray, f: dict, where: str,
         projection: bool) -> list[tuple[str, np.ndarray]]:
    """The ``("Left", ring)`` and ``("Right", ring)`` fins of a ``Shading:Fin(:Projection)``:
    wall top, wall bottom, outer bottom, outer top (EnergyPlus's order); a fin of zero depth
    is left out, as EnergyPlus leaves it out."""
    along, up, out = surface_frame(win)
    w, h = window_size(win)
    rings = []
    for side in ("left", "right"):
        ext = number_field(f, f"{side}_extension_from_window_door", where)
        top = h + number_field(f, f"{side}_distance_above_top_of_window", where)
        bottom = -number_field(f, f"{side}_distance_below_bottom_of_window", where)
        tilt = math.radians(number_field(f, f"{side}_tilt_angle_from_window_door", where, 90.0))
        depth = (number_field(f, f"{side}_depth_as_fraction_of_window_door_width", where) * w
                 if projection else number_field(f, f"{side}_depth", where))
        x = -ext if side == "left" else w + ext
        foot = win[1] + x * along
        reach = depth * (math.cos(tilt) * along + math.sin(tilt) * out)
        if depth > 0:
            t, b = foot + top * up, foot + bottom * up
            rings.append((side.title(), np.array([t, b, b + reach, t + reach])))
    return rings


def model_lookup(doc: dict, kinds: tuple[str, ...]) -> dict[str, tuple[str, str, dict]]:
    """Upper-case name → (object type, name, fields) over the object types ``kinds``."""
    out: dict[str, tuple[str, str, dict]] = {}
    for kind in kinds:
        for name, fields in (doc.get(kind) or {}).items():
            if name.upper() in out:
                raise InputError(f"{kind} {name!r}: the name is already used by "
                                 f"{out[name.upper()][0]} {out[name.upper()][1]!r}")
            out[name.upper()] = (kind, name, fields if isinstance(fields, dict) else {})
    return out


def check_supported(doc: dict) -> None:
    """``InputError`` for geometry objects this importer does not read."""
    found = [k for k in UNSUPPORTED if doc.get(k)]
    if found:
        name = next(iter(doc[found[0]]))
        raise InputError(f"{found[0]} {name!r}: simplified geometry objects ({', '.join(found)})"
                         " are not imported; enter them as their :Detailed forms")


def text_field(fields: dict, key: str, where: str) -> Any:
    v = fields.get(key)
    if not isinstance(v, str) or not v.strip():
        raise InputError(f"{where} field {key}: required")
    return v
