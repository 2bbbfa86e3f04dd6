"""Small EnergyPlus models for the tests and experiments (``tests/idf/make_idfs.py`` writes
them to ``tests/idf/``).

Every model is EnergyPlus 25.2 input with the geometry the importer reads, built from plain
rectangles; the scale ``s`` multiplies every length (vertices, origins, window positions and
sizes, overhang and fin sizes; the projection fractions are ratios and stay), which is how the
tests get EnergyPlus's world vertices, printed to 0.01 m only, to 1e-6 m at the model's own
scale.

Models:

* ``two_zones.idf``: relative coordinates, ``LowerLeftCorner`` / ``Clockwise`` vertex entry,
  building north axis 30°, zone ``EAST`` at origin (12, 2, 0) rotated 20°; windows in detailed
  and simple (``Window``) form, a skylight, a ``Door`` on the floor line (a notch), overhangs
  and fins in detailed and projection form, a ``Shading:Zone:Detailed`` panel, a
  ``Shading:Building:Detailed`` wall and a ``Shading:Site:Detailed`` neighbouring block.
* ``world.idf``: world coordinates, ``UpperLeftCorner`` / ``Counterclockwise``; one zone (its
  origin and rotation, and the north axis, must be ignored) with a window, an overhang, a fin
  and a neighbouring block: every caster convex.
"""

from __future__ import annotations

HEADER = """Version, 25.2;
SimulationControl, No, No, No, No, Yes, No, 1;
Building, {name}, {north}, Suburbs, 0.04, 0.4, FullExteriorWithReflections, 25, 6;
ShadowCalculation, PolygonClipping, Timestep, 1, 15000;
Timestep, {per_hour};
Site:Location, Golden CO, 39.74, -105.18, -7.0, 1829.0;
RunPeriod, Run, {m0}, {d0}, , {m1}, {d1}, , Tuesday, No, No, No, Yes, Yes;
GlobalGeometryRules, {corner}, {direction}, {system}, Relative, Relative;
Material:NoMass, M, MediumRough, 0.5, 0.9, 0.7, 0.7;
WindowMaterial:SimpleGlazingSystem, G, 2.0, 0.6;
Construction, C, M;
Construction, W, G;
Output:Surfaces:List, DetailsWithVertices;
Output:Variable, *, Surface Outside Face Sunlit Fraction, Timestep;
Output:Variable, *, Site Solar Azimuth Angle, Timestep;
Output:Variable, *, Site Solar Altitude Angle, Timestep;
OutputControl:Table:Style, Comma;
Output:Diagnostics, DisplayExtraWarnings;
Output:SQLite, Simple;
! no air temperature lapse with height: the scaled-up copies stand 90 km tall
Site:HeightVariation, 0.22, 370, 0;
"""

# a rectangle's corners, seen from outside, counter-clockwise from the upper left
CORNERS = ("UpperLeftCorner", "LowerLeftCorner", "LowerRightCorner", "UpperRightCorner")


def ordered(ccw_from_ul: list, corner: str, direction: str) -> list:
    """The four corners in the entry order ``corner`` / ``direction`` (GlobalGeometryRules)."""
    k = CORNERS.index(corner)
    ring = ccw_from_ul[k:] + ccw_from_ul[:k]
    return ring if direction == "Counterclockwise" else [ring[0], *ring[:0:-1]]


def verts(points: list, s: float) -> str:
    """IDF vertex fields, every coordinate times the scale ``s``."""
    return ",\n  ".join(", ".join(f"{c * s:.10g}" for c in p) for p in points)


def box_faces(x0, y0, z0, dx, dy, dz) -> dict[str, list]:
    """Outward faces of an axis-aligned box, each counter-clockwise from its upper left."""
    x1, y1, z1 = x0 + dx, y0 + dy, z0 + dz
    return {
        "S": [(x0, y0, z1), (x0, y0, z0), (x1, y0, z0), (x1, y0, z1)],
        "E": [(x1, y0, z1), (x1, y0, z0), (x1, y1, z0), (x1, y1, z1)],
        "N": [(x1, y1, z1), (x1, y1, z0), (x0, y1, z0), (x0, y1, z1)],
        "W": [(x0, y1, z1), (x0, y1, z0), (x0, y0, z0), (x0, y0, z1)],
        "ROOF": [(x0, y1, z1), (x0, y0, z1), (x1, y0, z1), (x1, y1, z1)],
        "FLOOR": [(x0, y0, z0), (x0, y1, z0), (x1, y1, z0), (x1, y0, z0)],
    }


def zone_box(zone: str, faces: dict, rules: tuple[str, str], s: float,
             floor_bc: str = "Ground") -> str:
    """The six surfaces of a zone; walls as ``Wall:Detailed``, the roof and the floor in the
    generic ``BuildingSurface:Detailed`` and ``RoofCeiling:Detailed`` / ``Floor:Detailed``."""
    out = []
    for side in "SENW":
        out.append(f"Wall:Detailed, {zone}-{side}, C, {zone}, , Outdoors, , SunExposed, "
                   f"WindExposed, autocalculate, 4,\n  {verts(ordered(faces[side], *rules), s)};")
    out.append(f"BuildingSurface:Detailed, {zone}-ROOF, Roof, C, {zone}, , Outdoors, , "
               f"SunExposed, WindExposed, autocalculate, 4,\n  "
               f"{verts(ordered(faces['ROOF'], *rules), s)};")
    exposure = "NoSun, NoWind" if floor_bc != "Outdoors" else "SunExposed, WindExposed"
    out.append(f"Floor:Detailed, {zone}-FLOOR, C, {zone}, , {floor_bc}, , "
               f"{exposure}, autocalculate, 4,\n  {verts(ordered(faces['FLOOR'], *rules), s)};")
    return "\n".join(out)


def block(name: str, faces: dict, rules: tuple[str, str], s: float,
          kind: str = "Shading:Site:Detailed") -> str:
    """A neighbouring block: its four walls and roof as detached shading surfaces."""
    return "\n".join(f"{kind}, {name}-{side}, , 4,\n  {verts(ordered(faces[side], *rules), s)};"
                     for side in ("S", "E", "N", "W", "ROOF"))


def two_zones(s: float = 1.0, per_hour: int = 4, period=((6, 21), (6, 21))) -> str:
    """The two-zone model (module docstring) at scale ``s``, ``per_hour`` timesteps, run over
    ``period`` ((month, day), (month, day))."""
    rules = ("LowerLeftCorner", "Clockwise")
    (m0, d0), (m1, d1) = period
    parts = [HEADER.format(name="two-zones", north=30, per_hour=per_hour, m0=m0, d0=d0, m1=m1,
                           d1=d1, corner=rules[0], direction=rules[1], system="Relative")]
    parts.append(f"Zone, WEST, 0, {0 * s}, {0 * s}, {0 * s};")
    parts.append(f"Zone, EAST, 20, {12 * s}, {2 * s}, {0 * s};")
    parts.append(zone_box("WEST", box_faces(0, 0, 0, 8, 6, 3), rules, s))
    parts.append(zone_box("EAST", box_faces(0, 0, 0, 5, 4, 3), rules, s))
    # WEST-S: a detailed window with a detailed overhang and fins
    win = [(2, 0, 2.2), (2, 0, 0.8), (5, 0, 0.8), (5, 0, 2.2)]
    parts.append(f"FenestrationSurface:Detailed, WEST-S-WIN, Window, W, WEST-S, , autocalculate,"
                 f" , 1, 4,\n  {verts(ordered(win, *rules), s)};")
    parts.append(f"Shading:Overhang, WEST-S-OVH, WEST-S-WIN, {0.3 * s}, 90, {0.4 * s}, "
                 f"{0.2 * s}, {0.9 * s};")
    parts.append(f"Shading:Fin, WEST-S-FIN, WEST-S-WIN, {0.1 * s}, {0.2 * s}, {0.1 * s}, 90, "
                 f"{0.5 * s}, {0.15 * s}, {0.1 * s}, {0.3 * s}, 75, {0.6 * s};")
    # WEST-E: a simple Window with projection overhang and fins (tilted overhang)
    parts.append(f"Window, WEST-E-WIN, W, WEST-E, , 1, {1.5 * s}, {1.0 * s}, {2.0 * s}, "
                 f"{1.2 * s};")
    parts.append(f"Shading:Overhang:Projection, WEST-E-OVH, WEST-E-WIN, {0.2 * s}, 70, "
                 f"{0.3 * s}, {0.3 * s}, 0.5;")
    parts.append(f"Shading:Fin:Projection, WEST-E-FIN, WEST-E-WIN, {0.1 * s}, {0.1 * s}, "
                 f"{0.2 * s}, 80, 0.3, {0.2 * s}, {0.0 * s}, {0.1 * s}, 90, 0.25;")
    # WEST-N: a door on the floor line (the wall is notched, not holed)
    parts.append(f"Door, WEST-N-DOOR, C, WEST-N, 1, {3.0 * s}, {0.0 * s}, {1.0 * s}, "
                 f"{2.1 * s};")
    # EAST-S: a detailed window shaded by a Shading:Zone:Detailed canopy
    ewin = [(1, 0, 2.0), (1, 0, 1.0), (4, 0, 1.0), (4, 0, 2.0)]
    parts.append(f"FenestrationSurface:Detailed, EAST-S-WIN, Window, W, EAST-S, , autocalculate,"
                 f" , 1, 4,\n  {verts(ordered(ewin, *rules), s)};")
    canopy = [(0.5, -0.8, 2.4), (0.5, 0, 2.4), (4.5, 0, 2.4), (4.5, -0.8, 2.4)]
    parts.append(f"Shading:Zone:Detailed, EAST-S-CANOPY, EAST-S, , 4,\n  "
                 f"{verts(ordered(canopy, *rules), s)};")
    # WEST-ROOF: a skylight (simple form, on a horizontal surface) with a tilted overhang
    parts.append(f"Window, WEST-SKY, W, WEST-ROOF, , 1, {1.0 * s}, {1.5 * s}, {2.0 * s}, "
                 f"{1.0 * s};")
    parts.append(f"Shading:Overhang, WEST-SKY-OVH, WEST-SKY, {0.2 * s}, 60, {0.1 * s}, "
                 f"{0.3 * s}, {0.8 * s};")
    # a free-standing wall that turns with the building, and a neighbouring block
    wall = [(-3, -4, 2.5), (-3, -4, 0), (-3, 2, 0), (-3, 2, 2.5)]
    parts.append(f"Shading:Building:Detailed, SCREEN, , 4,\n  "
                 f"{verts(ordered(wall, *rules), s)};")
    parts.append(block("NEIGHBOUR", box_faces(-2, -14, 0, 10, 5, 9), rules, s))
    return "\n".join(parts) + "\n"


def world(s: float = 1.0, per_hour: int = 4, period=((6, 21), (6, 21)),
          extra: str = "", overhang: bool = True) -> str:
    """The world-coordinate model (module docstring); ``extra`` IDF text is appended;
    ``overhang=False`` leaves the window's overhang out."""
    rules = ("UpperLeftCorner", "Counterclockwise")
    (m0, d0), (m1, d1) = period
    parts = [HEADER.format(name="world", north=25, per_hour=per_hour, m0=m0, d0=d0, m1=m1,
                           d1=d1, corner=rules[0], direction=rules[1], system="World")]
    parts.append(f"Zone, ROOM, 40, {5 * s}, {5 * s}, {1 * s};")  # ignored: world coordinates
    parts.append(zone_box("ROOM", box_faces(0, 0, 0, 6, 5, 3), rules, s))
    win = [(1.5, 0, 2.2), (1.5, 0, 0.9), (4.5, 0, 0.9), (4.5, 0, 2.2)]
    parts.append(f"FenestrationSurface:Detailed, ROOM-S-WIN, Window, W, ROOM-S, , autocalculate,"
                 f" , 1, 4,\n  {verts(win, s)};")
    if overhang:
        parts.append(f"Shading:Overhang, ROOM-S-OVH, ROOM-S-WIN, {0.2 * s}, 90, {0.3 * s}, "
                     f"{0.3 * s}, {0.8 * s};")
    parts.append(f"Shading:Fin:Projection, ROOM-S-FIN, ROOM-S-WIN, {0.1 * s}, {0.1 * s}, "
                 f"{0.1 * s}, 90, 0.2, {0.1 * s}, {0.1 * s}, {0.1 * s}, 90, 0.2;")
    parts.append(block("BLOCK", box_faces(-6, -12, 0, 6, 4, 7), rules, s))
    parts.append(extra)
    return "\n".join(parts) + "\n"


MODELS = {"two_zones.idf": two_zones, "world.idf": world}

