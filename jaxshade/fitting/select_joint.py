"""Joint selections: several lights' positions, directions, strengths and the ambient at once.

A selection may return any pytree, and :class:`~jaxshade.fitting.parameterisations.Unknowns`
maps a pytree of parameterisations onto it, so a joint fit is one tuple-valued selection::

    sel = select_many(select_light_position(0), select_light_intensity(0), select_ambient())
    jaxshade.fit(renderer, params, target, select=sel)   # parameterisation: the tuple of
                                                          # the parts' defaults

:func:`select_lights` builds the usual combinations from a light list: what the command
line's ``--light K|all --fit position|direction,intensity,ambient`` asks for.
"""

from __future__ import annotations

from collections.abc import Sequence

from ..rendering.params import AreaLightParams, DirectionalLightParams, RenderParams
from ..scene.model import AreaLight, DirectionalLight, Scene
from .select import (
    Selection,
    select_ambient,
    select_area_light,
    select_light_direction,
    select_light_intensity,
    select_light_position,
)

WHAT = ("position", "direction", "geometry", "intensity", "size", "rotation", "radiance",
        "ambient")
AREA_WHAT = ("position", "size", "rotation", "radiance")  # an area light's parts


def select_many(*selections: Selection) -> Selection:
    """The tuple of the ``selections``' values, each with its default parameterisation.

    Equal (and hashed, for the fits' compile cache) by the parts' names in order.
    """
    if not selections:
        raise ValueError("select_many: give at least one selection")
    for s in selections:
        if not isinstance(s, Selection):
            raise TypeError(f"select_many: {s!r} is not a Selection (use the select_* helpers)")
    name = f"select_many({', '.join(s.name for s in selections)})"
    parts = tuple(selections)
    return Selection(name, lambda p: tuple(s(p) for s in parts),
                     tuple(s.default_parameterisation for s in parts),
                     all(s.pinned for s in parts))  # fmt: skip


def _is_directional(lights, k: int) -> bool:
    return isinstance(lights[k], DirectionalLight | DirectionalLightParams)


def _is_area(lights, k: int) -> bool:
    return isinstance(lights[k], AreaLight | AreaLightParams)


def _normalise(lights, ks, what) -> tuple[list[int], tuple[str, ...]]:
    all_lights = lights.lights
    n = len(all_lights)
    if isinstance(ks, str):
        if ks != "all":
            raise ValueError(f"select_lights: ks must be an index, a list or 'all', got {ks!r}")
        ks = list(range(n))
    elif isinstance(ks, int) and not isinstance(ks, bool):
        ks = [ks]
    ks = list(ks)
    for k in ks:
        if isinstance(k, bool) or not isinstance(k, int) or not 0 <= k < n:
            raise ValueError(f"select_lights: light {k!r} does not exist ({n} lights)")
    if len(set(ks)) != len(ks):
        raise ValueError(f"select_lights: light indices repeat: {ks}")
    what = tuple(what)
    bad = [w for w in what if w not in WHAT]
    if bad or not what or len(set(what)) != len(what):
        raise ValueError(f"select_lights: what must be distinct names from {WHAT}, got {what}")
    return ks, what


def light_fields(
    lights: Scene | RenderParams,
    ks: int | Sequence[int] | str = "all",
    what: Sequence[str] = ("geometry",),
) -> list[tuple[int | None, str]]:
    """What :func:`select_lights` with the same arguments selects, in its order: one
    ``(light, field)`` per part, ``field`` the parameter's name (``"position"``,
    ``"direction"``, ``"intensity"``, ``"irradiance"``; ``(None, "ambient")``). Raises
    ``ValueError`` as :func:`select_lights` does."""
    ks, what = _normalise(lights, ks, what)
    geo = set(what) & {"position", "direction", "geometry"}
    out: list[tuple[int | None, str]] = []
    for k in ks:
        if _is_area(lights.lights, k):
            out.extend(_area_fields(k, what, geo))
            continue
        only_area = set(what) & {"size", "rotation", "radiance"}
        if only_area and len(ks) == 1:  # over several lights they apply where they can
            raise ValueError(f"select_lights: light {k} is not an area light: it has no "
                             f"{', '.join(sorted(only_area))}")
        directional = _is_directional(lights.lights, k)
        mine = "direction" if directional else "position"
        if geo and not geo & {mine, "geometry"}:
            other = "position" if directional else "direction"
            raise ValueError(f"select_lights: light {k} is "
                             f"{'directional' if directional else 'a point light'}: it has "
                             f"a {mine}, not a {other}")
        if geo:
            out.append((k, mine))
        if "intensity" in what:
            out.append((k, "irradiance" if directional else "intensity"))
    if "ambient" in what:
        out.append((None, "ambient"))
    if not out:
        raise ValueError("select_lights: nothing selected")
    return out


def _area_fields(k: int, what, geo) -> list[tuple[int, str]]:
    """An area light's parts in :data:`AREA_WHAT`'s order: its geometry (``position`` for
    ``"position"`` / ``"geometry"``), size, rotation, and radiance (``"intensity"`` too)."""
    if "direction" in geo and not geo & {"position", "geometry"}:
        raise ValueError(f"select_lights: light {k} is an area light: it has a position, a "
                         "size, a rotation and a radiance, not a direction")
    wanted = set(what) | ({"position"} if geo else set())
    if "intensity" in what:
        wanted.add("radiance")
    return [(k, w) for w in AREA_WHAT if w in wanted]


_PART = {
    "position": select_light_position,
    "direction": select_light_direction,
    "intensity": select_light_intensity,
    "irradiance": select_light_intensity,
}


def select_lights(
    lights: Scene | RenderParams,
    ks: int | Sequence[int] | str = "all",
    what: Sequence[str] = ("geometry",),
) -> Selection:
    """A joint selection of lights ``ks`` (an index, a list, or ``"all"``) of ``lights`` (a
    scene or params: only the light types are read).

    ``what``: any of ``"position"`` (point lights), ``"direction"`` (directional lights),
    ``"geometry"`` (whichever of the two the light has; over mixed lights,
    ``("position", "direction")`` means the same), ``"intensity"`` (a point light's
    intensity or a directional light's irradiance), ``"ambient"`` (once, last); for an area
    light (:func:`~jaxshade.fitting.select.select_area_light`) ``"position"`` (its
    translation), ``"size"``, ``"rotation"`` and ``"radiance"`` (or ``"intensity"``). Order
    of the values (:func:`light_fields`): per light, its geometry then its strength (an area
    light: position, size, rotation, radiance); then the ambient. A single part comes back
    as that part's own selection (not a 1-tuple).
    """
    area = {k for k in range(len(lights.lights)) if _is_area(lights.lights, k)}
    parts = [select_ambient() if k is None else
             select_area_light(k, f) if k in area else _PART[f](k)
             for k, f in light_fields(lights, ks, what)]  # fmt: skip
    return parts[0] if len(parts) == 1 else select_many(*parts)


__all__ = ["WHAT", "light_fields", "select_lights", "select_many"]
