"""Sun positions from pvlib, and the sun as a directional light in scene axes.

Axes: +x east, +y north, +z up. pvlib's azimuth is measured clockwise from north, so the unit
vector toward the sun is ``(sin ζ sin A, sin ζ cos A, cos ζ)`` for apparent zenith ζ and azimuth
A; a directional light's ``direction`` is the way its light travels, the opposite vector.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from ..errors import InputError

if TYPE_CHECKING:  # annotations only: strings, never evaluated (__future__)
    from jaxtyping import Bool, Float


def check_site(lat: float, lon: float) -> None:
    """``InputError`` unless −90 ≤ lat ≤ 90 and −180 ≤ lon ≤ 180 (degrees, finite)."""
    if not (isinstance(lat, int | float) and math.isfinite(lat) and -90.0 <= lat <= 90.0):
        raise InputError(f"--lat {lat!r}: latitude must be in [-90, 90] degrees")
    if not (isinstance(lon, int | float) and math.isfinite(lon) and -180.0 <= lon <= 180.0):
        raise InputError(f"--lon {lon!r}: longitude must be in [-180, 180] degrees")


SUN_MODELS = ("pvlib", "energyplus")
"""The sun positions a study can use (:func:`sun_directions`)."""


def sun_directions(
    times: pd.DatetimeIndex, lat: float, lon: float, model: str = "pvlib"
) -> tuple[Float[np.ndarray, "T 3"], Bool[np.ndarray, " T"]]:
    """Light directions (unit, from the sun toward the scene) and "above the horizon" flags.

    ``model="pvlib"`` (the default): ``pvlib.solarposition.get_solarposition(times, lat,
    lon)`` with its default method, apparent zenith (refraction included) and azimuth; above
    the horizon: apparent zenith < 90°. ``model="energyplus"``: the sun EnergyPlus 25.2's
    PolygonClipping shades with at those instants, the times' UTC offset taken as the
    site's standard time zone (:func:`jaxshade.sun.energyplus.energyplus_suns_at`: no
    refraction; up where the cosine of the zenith angle is ≥ 1e-5). ``InputError`` for
    another model, or for times whose offset changes (daylight saving time).
    """
    check_site(lat, lon)
    if model not in SUN_MODELS:
        raise InputError(f"--sun {model!r}: expected one of {', '.join(SUN_MODELS)}")
    if model == "energyplus":
        from .energyplus._sun import energyplus_suns_at

        try:
            return energyplus_suns_at(times, lat, lon)
        except ValueError as e:
            raise InputError(f"--sun energyplus: {e}") from None
    import pvlib

    pos = pvlib.solarposition.get_solarposition(times, lat, lon)
    zen = np.radians(pos["apparent_zenith"].to_numpy(dtype=np.float64))
    az = np.radians(pos["azimuth"].to_numpy(dtype=np.float64))
    to_sun = np.stack([np.sin(zen) * np.sin(az), np.sin(zen) * np.cos(az), np.cos(zen)], axis=1)
    up = pos["apparent_zenith"].to_numpy(dtype=np.float64) < 90.0
    return -to_sun, up
