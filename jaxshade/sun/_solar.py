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


def sun_directions(
    times: pd.DatetimeIndex, lat: float, lon: float
) -> tuple[Float[np.ndarray, "T 3"], Bool[np.ndarray, " T"]]:
    """Light directions (unit, from the sun toward the scene) and "above the horizon" flags.

    ``pvlib.solarposition.get_solarposition(times, lat, lon)`` with its default method, apparent
    zenith (refraction included) and azimuth. Above the horizon: apparent zenith < 90°.
    """
    import pvlib

    check_site(lat, lon)
    pos = pvlib.solarposition.get_solarposition(times, lat, lon)
    zen = np.radians(pos["apparent_zenith"].to_numpy(dtype=np.float64))
    az = np.radians(pos["azimuth"].to_numpy(dtype=np.float64))
    to_sun = np.stack([np.sin(zen) * np.sin(az), np.sin(zen) * np.cos(az), np.cos(zen)], axis=1)
    up = pos["apparent_zenith"].to_numpy(dtype=np.float64) < 90.0
    return -to_sun, up
