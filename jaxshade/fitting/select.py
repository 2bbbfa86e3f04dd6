"""Ready-made selections of what to fit, each with the parameterisation that suits it.

A selection is any function ``RenderParams -> pytree of arrays`` usable with
``eqx.tree_at``. These helpers are such functions with a readable ``repr`` and a
``default_parameterisation``, which :func:`jaxshade.fit` uses when its
``parameterisation`` argument is left as ``None``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from ..rendering.params import (
    AreaLightParams,
    DirectionalLightParams,
    PointLightParams,
    RenderParams,
)
from .parameterisations import AbstractParameterisation, Identity, Positive, UnitDirection

if TYPE_CHECKING:  # annotations only: strings, never evaluated (__future__)
    from jaxtyping import Array, PyTree


@dataclass(frozen=True, eq=False)
class Selection:
    """A named selection function: ``Selection(name, fn, default_parameterisation)(params)``.

    Equal (and hashed) by ``name``, which the helpers below make unique to what they select,
    so ``fit`` can reuse a compiled solve across calls that build the selection afresh.
    ``pinned``: the helpers' own selections (their name says all their function does), which
    the program store may key by name across processes (``jaxshade.compilation.store``); a
    selection made by hand is not.
    """

    name: str
    fn: Callable[[RenderParams], PyTree[Array]]
    default_parameterisation: AbstractParameterisation
    pinned: bool = field(default=False, compare=False)
    # the index of the bump table this selection is, exactly (select_bump_table), else None:
    # ``fit`` then reports the table directions no target can determine
    bump_table: int | None = field(default=None, compare=False)

    def __program_store_pinned__(self) -> bool:
        return self.pinned

    def __call__(self, params: RenderParams) -> PyTree[Array]:
        return self.fn(params)

    def __repr__(self) -> str:
        return self.name

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Selection) and other.name == self.name

    def __hash__(self) -> int:
        return hash(("Selection", self.name))


def _light(params: RenderParams, k: int, kinds: tuple[type, ...], name: str):
    # Runs on eqx.tree_at's placeholder tree too: only structure is inspected here.
    if not 0 <= k < len(params.lights):
        raise IndexError(f"{name}: light index {k} out of range for {len(params.lights)} lights")
    light = params.lights[k]
    if not isinstance(light, kinds):
        wanted = " or ".join(t.__name__ for t in kinds)
        hint = ""
        if isinstance(light, AreaLightParams) and AreaLightParams not in kinds:
            hint = f" (an area light: select_area_light({k}, 'position' | 'size' | ...))"
        raise TypeError(f"{name}: light {k} is a {type(light).__name__}, not a {wanted}{hint}")
    return light


def _index(k: object, what: str) -> int:
    if isinstance(k, bool) or not isinstance(k, int) or k < 0:
        raise ValueError(f"{what}: index must be a non-negative int, got {k!r}")
    return k


def select_light_position(k: int) -> Selection:
    """The position (shape (3,), scene units) of point light ``k``. Default: ``Identity()``."""
    k = _index(k, "select_light_position")
    name = f"select_light_position({k})"
    return Selection(
        name, lambda p: _light(p, k, (PointLightParams,), name).position, Identity(), True
    )


def select_light_direction(k: int) -> Selection:
    """The travel direction (shape (3,)) of directional light ``k``. Default:
    ``UnitDirection()`` (two angles; the fitted direction comes back unit length)."""
    k = _index(k, "select_light_direction")
    name = f"select_light_direction({k})"
    return Selection(
        name, lambda p: _light(p, k, (DirectionalLightParams,), name).direction,
        UnitDirection(), True,
    )


def select_light_intensity(k: int) -> Selection:
    """Light ``k``'s strength (shape ()): a point light's ``intensity``, a directional
    light's ``irradiance``. Default: ``Positive()``."""
    k = _index(k, "select_light_intensity")
    name = f"select_light_intensity({k})"

    def fn(p):
        light = _light(p, k, (PointLightParams, DirectionalLightParams), name)
        return light.intensity if isinstance(light, PointLightParams) else light.irradiance

    return Selection(name, fn, Positive(), True)


# an area light's fitted parts: the leaf of AreaLightParams each is, and how it is written
_AREA_PARTS = {
    "position": ("translation", Identity),  # scene units: the emitter moved rigidly
    "size": ("log_scale", Identity),  # a uniform scale about its centre, as its logarithm
    "rotation": ("rotation", Identity),  # an axis-angle vector about its centre, radians
    "radiance": ("radiance", Positive),
}


def select_area_light(k: int, part: str) -> Selection:
    """A part of area light ``k`` (:class:`~jaxshade.rendering.params.AreaLightParams`):
    ``"position"`` its ``translation`` (3,), ``"size"`` its ``log_scale`` () (the scale is
    exp of it, about the emitter's centre), ``"rotation"`` its axis-angle ``rotation`` (3,),
    ``"radiance"`` (); default parameterisations ``Identity()``, and ``Positive()`` for the
    radiance."""
    k = _index(k, "select_area_light")
    if part not in _AREA_PARTS:
        raise ValueError(f"select_area_light: part must be one of {', '.join(_AREA_PARTS)}, "
                         f"got {part!r}")  # fmt: skip
    leaf, param = _AREA_PARTS[part]
    name = f"select_area_light({k}, {part!r})"
    return Selection(name, lambda p: getattr(_light(p, k, (AreaLightParams,), name), leaf),
                     param(), True)  # fmt: skip


def select_ambient() -> Selection:
    """The ambient term (shape ()). Default: ``Identity()`` (zero ambient is a valid start)."""
    return Selection("select_ambient()", lambda p: p.ambient, Identity(), True)


def select_bump_table(m: int) -> Selection:
    """Bump table ``m`` (shape (h, w), in ``params.bump_tables`` order). Default:
    ``Identity()``. Thousands of unknowns: see :func:`jaxshade.fitting.default_solver`."""
    m = _index(m, "select_bump_table")
    name = f"select_bump_table({m})"

    def fn(p):
        if not m < len(p.bump_tables):
            raise IndexError(f"{name}: only {len(p.bump_tables)} bump tables")
        return p.bump_tables[m]

    return Selection(name, fn, Identity(), True, bump_table=m)
