"""Every surface of an epJSON model, placed in the world (:class:`EnergyPlusSurface` records)."""

from __future__ import annotations

import numpy as np

from ...errors import InputError
from ._geometry import (
    BASE_TYPES,
    SHADING_DETAILED,
    SIMPLE_OPENINGS,
    EnergyPlusSurface,
    Placement,
    check_supported,
    fenestration_vertices,
    fins,
    internal_order,
    model_lookup,
    number_field,
    overhang,
    placement,
    rectangle,
    surface_frame,
    text_field,
    to_world,
    vertex_list,
)


def _bases(doc: dict, pl: Placement) -> list[EnergyPlusSurface]:
    out = []
    for kind in BASE_TYPES:
        for name, f in (doc.get(kind) or {}).items():
            where = f"{kind} {name!r}"
            zone = text_field(f, "zone_name", where)
            ring = internal_order(to_world(vertex_list(f, where), pl, zone, where), pl)
            out.append(EnergyPlusSurface(name=name, kind="base", object_type=kind, ring=ring,
                                    boundary=str(f.get("outside_boundary_condition", ""))))
    return out


def _openings(doc: dict, pl: Placement, bases: dict[str, EnergyPlusSurface],
              zone_of: dict[str, str]) -> list[EnergyPlusSurface]:
    out = []
    for name, f in (doc.get("FenestrationSurface:Detailed") or {}).items():
        where = f"FenestrationSurface:Detailed {name!r}"
        base = _base_of(f, "building_surface_name", where, bases)
        pts = to_world(fenestration_vertices(f, where), pl, zone_of[base.name.upper()], where)
        out.append(EnergyPlusSurface(name=name, kind="opening", object_type=where.split()[0],
                                ring=internal_order(pts, pl), base=base.name))
    for kind in SIMPLE_OPENINGS:
        for name, f in (doc.get(kind) or {}).items():
            where = f"{kind} {name!r}"
            base = _base_of(f, "building_surface_name", where, bases)
            along, up, _ = surface_frame(base.ring)
            x, z, length, height = (number_field(f, k, where) for k in (
                "starting_x_coordinate", "starting_z_coordinate", "length", "height"))
            ring = rectangle(base.ring[1], along, up, x, z, length, height)
            out.append(EnergyPlusSurface(name=name, kind="opening", object_type=kind, ring=ring,
                                    base=base.name))
    return out


def _base_of(f: dict, key: str, where: str,
             bases: dict[str, EnergyPlusSurface]) -> EnergyPlusSurface:
    ref = text_field(f, key, where)
    if ref.upper() not in bases:
        raise InputError(f"{where} field {key}: no base surface named {ref!r}")
    return bases[ref.upper()]


def _detailed_shading(doc: dict, pl: Placement, bases: dict[str, EnergyPlusSurface],
                      zone_of: dict[str, str]) -> list[EnergyPlusSurface]:
    out = []
    for kind in SHADING_DETAILED:
        for name, f in (doc.get(kind) or {}).items():
            where = f"{kind} {name!r}"
            pts, base, zone, turns = vertex_list(f, where), None, None, True
            if kind == "Shading:Site:Detailed":
                turns = False
            elif kind == "Shading:Zone:Detailed":
                base = _base_of(f, "base_surface_name", where, bases).name
                zone = zone_of[base.upper()]
            ring = internal_order(to_world(pts, pl, zone, where, building=turns), pl)
            out.append(EnergyPlusSurface(name=name, kind="shading", object_type=kind, ring=ring,
                                    base=base))
    return out


def _attached_shading(doc: dict, openings: dict[str, EnergyPlusSurface]) -> list[EnergyPlusSurface]:
    out = []
    for kind in ("Shading:Overhang", "Shading:Overhang:Projection", "Shading:Fin",
                 "Shading:Fin:Projection"):
        for name, f in (doc.get(kind) or {}).items():
            where = f"{kind} {name!r}"
            ref = text_field(f, "window_or_door_name", where)
            if ref.upper() not in openings:
                raise InputError(f"{where} field window_or_door_name: no window or door named "
                                 f"{ref!r}")
            win = openings[ref.upper()]
            projection = kind.endswith(":Projection")
            rings = ([("", overhang(win.ring, f, where, projection))]
                     if kind.startswith("Shading:Overhang")
                     else fins(win.ring, f, where, projection))
            for side, ring in rings:
                out.append(EnergyPlusSurface(name=f"{name} {side}" if side else name,
                                        kind="shading", object_type=kind, ring=ring,
                                        base=win.base))
    return out


def model_surfaces(doc: dict) -> list[EnergyPlusSurface]:
    """Every surface of the epJSON document ``doc``, in world coordinates (metres, +x east,
    +y north, +z up): base surfaces, their openings, then shading surfaces (detailed,
    then overhangs and fins), each in the model's order. ``InputError`` names the object and
    the field of the first problem (a missing zone or base surface, a bad number, a geometry
    object this importer does not read)."""
    check_supported(doc)
    model_lookup(doc, (*BASE_TYPES, "FenestrationSurface:Detailed", *SIMPLE_OPENINGS,
                       *SHADING_DETAILED))  # names are unique across surfaces
    pl = placement(doc)
    bases = _bases(doc, pl)
    by_name = {s.name.upper(): s for s in bases}
    zone_of = {}
    for kind in BASE_TYPES:
        for name, f in (doc.get(kind) or {}).items():
            zone_of[name.upper()] = f.get("zone_name")
    openings = _openings(doc, pl, by_name, zone_of)
    shading = _detailed_shading(doc, pl, by_name, zone_of)
    shading += _attached_shading(doc, {s.name.upper(): s for s in openings})
    for s in (*bases, *openings, *shading):
        if not np.isfinite(s.ring).all():
            raise InputError(f"{s.object_type} {s.name!r}: vertices are not finite")
    return [*bases, *openings, *shading]
