"""The sun EnergyPlus shades with, and the sun it reports (numpy only).

EnergyPlus 25.2 computes the sun twice, from the same clock but with two different daily
series of the declination and the equation of time:

* **Shading** (``SolarShading.cc``): ``PerformSolarCalculations`` calls ``SUN3(DayOfYear)``
  (with ``ShadowCalculation`` update method ``Timestep``, i.e. ``DetailedSolarTimestepIntegration``,
  every timestep; with ``Periodic`` the average of ``SUN3`` over the period's days), then
  ``CalcPerSolarBeam`` → ``FigureSunCosines`` → ``SUN4`` at the timestep's time. ``SUN3``
  evaluates a 9-term Fourier fit (Threlkeld / ASHRAE) at ``X = 0.017167 · DayOfYear``.
* **Reporting** (``WeatherManager.cc``): ``CalculateDailySolarCoeffs(DayOfYear)`` evaluates the
  *same* Fourier coefficients at ``X = (2π / 366) · DayOfYear`` (= 0.0171670568…), and
  ``DetermineSunUpDown`` gives ``Site Solar Altitude/Azimuth Angle`` at the same time of day.

The two angles ``X`` differ by 5.7e-8 rad per day of the year, so the suns agree in January and
drift apart over the year: the declinations by up to 1.08e-3° (early October), the equations of
time by up to 0.11 s (late December); at Golden CO the suns are 1.1e-3° apart at most, 4.8e-4°
on average over the year's sunlit hours. Both then use the same hour angle
(``SUN4`` / ``CalculateSunDirectionCosines``)::

    H = 15° · (12 − (t + EoT)) + (TimeZoneMeridian − Longitude)     (H > 0 before noon)
    cos z  = sin δ sin φ + cos δ cos φ cos H                         (up)
    north  = sin δ cos φ − cos δ sin φ cos H
    east   = cos δ sin H

with ``t`` in hours of the standard-time clock: the end of the timestep
(``(hour − 1) + ts / per_hour``) at sub-hourly timesteps, ``hour − 0.5`` (``TS1TimeOffset``)
at one per hour; ``EoT`` in hours; ``cos δ = √(1 − sin² δ)``; ``TimeZoneMeridian = 15° · tz``.
The sun counts as up where ``cos z ≥ 1e-5`` (``DataEnvironment::SunIsUpValue``).

Conventions here: axes +x east, +y north, +z up; a *travel direction* is the unit vector from
the sun towards the scene, ``−(east, north, up)``. Angles in degrees at the interface.
"""

from __future__ import annotations

import datetime as _dt
from collections.abc import Sequence

import numpy as np
import pandas as pd

SUN_IS_UP = 1e-5
"""EnergyPlus's ``SunIsUpValue``: the sun is up where the cosine of its zenith angle is ≥ this."""

SHADING_DAY_ANGLE = 0.017167
"""``SUN3``'s day angle per day of the year (radians; SolarShading.cc)."""

WEATHER_DAY_ANGLE = 2.0 * np.pi / 366.0
"""``CalculateDailySolarCoeffs``' day angle per day of the year (radians; WeatherManager.cc)."""

# Fourier coefficients shared by SUN3 and CalculateDailySolarCoeffs, on the basis
# (1, sin X, cos X, sin 2X, cos 2X, sin 3X, cos 3X, sin 4X, cos 4X).
_SIN_DECLINATION = np.array([0.00561800, 0.0657911, -0.392779, 0.00064440, -0.00618495,
                             -0.00010101, -0.00007951, -0.00011691, 0.00002096])
_EQUATION_OF_TIME = np.array([0.00021971, -0.122649, 0.00762856, -0.156308, -0.0530028,
                              -0.00388702, -0.00123978, -0.00270502, -0.00167992])  # hours

Label = tuple[int, int, int, int]


def day_of_year(month: int, day: int, year: int) -> int:
    """The ordinal day (1 = January 1) of ``month``/``day`` in ``year`` (leap years count
    February 29)."""
    return _dt.date(year, month, day).timetuple().tm_yday


def daily_solar_coefficients(day: np.ndarray | int, day_angle: float = SHADING_DAY_ANGLE
                             ) -> tuple[np.ndarray, np.ndarray]:
    """(sine of the solar declination, equation of time in hours) for day(s) of the year.

    ``day_angle`` (radians per day) picks the series: :data:`SHADING_DAY_ANGLE` is
    ``SolarShading::SUN3`` (what EnergyPlus shades with), :data:`WEATHER_DAY_ANGLE` is
    ``Weather::CalculateDailySolarCoeffs`` (what it reports). The series is written with the
    multiple-angle sines and cosines built from ``sin X`` and ``cos X`` by the double- and
    sum-angle identities, as EnergyPlus evaluates it.
    """
    x = day_angle * np.asarray(day, dtype=np.float64)
    s1, c1 = np.sin(x), np.cos(x)
    s2, c2 = 2.0 * s1 * c1, c1 ** 2 - s1 ** 2
    s3, c3 = s1 * c2 + c1 * s2, c1 * c2 - s1 * s2
    s4, c4 = 2.0 * s2 * c2, c2 ** 2 - s2 ** 2
    basis = np.stack([np.ones_like(x), s1, c1, s2, c2, s3, c3, s4, c4], axis=-1)
    return basis @ _SIN_DECLINATION, basis @ _EQUATION_OF_TIME


def timestep_clock_hours(labels: Sequence[Label], per_hour: int) -> np.ndarray:
    """The time of day, hours on the standard-time clock, at which EnergyPlus puts the sun of
    each timestep: the label itself (the timestep's end, ``hour + minute / 60``) at sub-hourly
    timesteps, half an hour before it at one timestep per hour (``TS1TimeOffset`` = −0.5)."""
    t = np.array([h + mi / 60.0 for _, _, h, mi in labels], dtype=np.float64)
    return t - 0.5 if per_hour == 1 else t


def sun_cosines(clock_hours: np.ndarray, sin_declination: np.ndarray,
                equation_of_time: np.ndarray, lat: float, lon: float,
                tz_hours: float) -> np.ndarray:
    """(T, 3) direction cosines towards the sun, (east, north, up), as ``SUN4`` and
    ``CalculateSunDirectionCosines`` compute them (not zeroed below the horizon).

    ``clock_hours``: time of day on the standard-time clock (hours); ``sin_declination``,
    ``equation_of_time`` (hours): per timestep; ``lat``, ``lon`` degrees (north, east
    positive); ``tz_hours``: the standard time zone (hours from UTC, −7 for Golden CO).
    """
    meridian = 15.0 * tz_hours if tz_hours <= 12.0 else 15.0 * tz_hours - 360.0
    h = np.radians(15.0 * (12.0 - (clock_hours + equation_of_time)) + (meridian - lon))
    sin_d = np.asarray(sin_declination, dtype=np.float64)
    cos_d = np.sqrt(1.0 - sin_d ** 2)
    phi = np.radians(lat)
    up = sin_d * np.sin(phi) + cos_d * np.cos(phi) * np.cos(h)
    north = sin_d * np.cos(phi) - cos_d * np.sin(phi) * np.cos(h)
    east = cos_d * np.sin(h)
    return np.stack([east, north, up], axis=-1)


def _suns(labels: Sequence[Label], per_hour: int, lat: float, lon: float, tz_hours: float,
          year: int, day_angle: float) -> np.ndarray:
    days = np.array([day_of_year(m, d, year) for m, d, _, _ in labels], dtype=np.float64)
    sin_d, eot = daily_solar_coefficients(days, day_angle)
    return -sun_cosines(timestep_clock_hours(labels, per_hour), sin_d, eot, lat, lon, tz_hours)


def energyplus_shading_suns(labels: Sequence[Label], per_hour: int, lat: float, lon: float,
                            tz_hours: float, year: int) -> np.ndarray:
    """The light travel directions (T, 3) EnergyPlus's PolygonClipping shades with.

    ``labels``: EnergyPlus timestep labels (month, day, hour, minute), the end of each
    timestep, as :func:`jaxshade.testing.energyplus.series` reads them; ``per_hour``: the
    model's timesteps per hour; ``lat``, ``lon`` degrees (north, east positive) and
    ``tz_hours`` (hours from UTC) of the site EnergyPlus uses (the weather file's, when there
    is one); ``year``: the year the day of the year is counted in (leap years shift March on).

    Unit vectors, sun → scene, +x east, +y north, +z up: ``SUN3`` (day angle 0.017167 rad per
    day) and ``SUN4`` at the timestep's clock time (:func:`timestep_clock_hours`), as
    EnergyPlus computes them with ``ShadowCalculation``'s update method ``Timestep`` (with
    ``Periodic`` it averages ``SUN3``'s values over each period's days instead; not modelled).
    Rows whose ``-z`` is below :data:`SUN_IS_UP` are suns EnergyPlus treats as down (it shades
    nothing and reports fractions 0 there); they are returned all the same.
    """
    return _suns(labels, per_hour, lat, lon, tz_hours, year, SHADING_DAY_ANGLE)


def energyplus_suns_at(times, lat: float, lon: float) -> tuple[np.ndarray, np.ndarray]:
    """The suns EnergyPlus's PolygonClipping would shade with at ``times`` (a pandas
    ``DatetimeIndex`` with a fixed UTC offset, taken as the site's standard time zone):
    light travel directions (T, 3), unit, sun → scene, +x east, +y north, +z up, and whether
    EnergyPlus counts the sun as up (``cos z ≥`` :data:`SUN_IS_UP`).

    ``SUN3`` of each time's day of the year and ``SUN4`` at its clock time, as
    :func:`energyplus_shading_suns` computes them for a timestep whose sun instant is that
    time: midnight is the end of the day before (hour 24 of it), as EnergyPlus labels the
    last timestep of a day. ``ValueError`` for times without an offset or with several."""
    if times.tz is None:
        raise ValueError("times need a UTC offset (the standard time zone)")
    local = times.tz_localize(None)
    off = np.unique(np.asarray((local - times.tz_convert(None)) / np.timedelta64(1, "s")))
    if off.size > 1:
        raise ValueError("times with several UTC offsets (daylight saving "
                         "time?); EnergyPlus's clock is standard time")
    tz_hours = float(off[0]) / 3600.0 if off.size else 0.0
    midnight = local.normalize()
    clock = np.asarray((local - midnight) / np.timedelta64(1, "h"), dtype=np.float64)
    day = midnight - pd.to_timedelta((clock == 0.0).astype(np.int64), unit="D")
    clock = np.where(clock == 0.0, 24.0, clock)
    sin_d, eot = daily_solar_coefficients(np.asarray(day.day_of_year, dtype=np.float64))
    to_sun = sun_cosines(clock, sin_d, eot, lat, lon, tz_hours)
    return -to_sun, to_sun[:, 2] >= SUN_IS_UP


def energyplus_reported_suns(labels: Sequence[Label], per_hour: int, lat: float, lon: float,
                             tz_hours: float, year: int) -> np.ndarray:
    """The light travel directions (T, 3) of the sun EnergyPlus *reports* (``Site Solar
    Azimuth/Altitude Angle``, ``Weather::DetermineSunUpDown``): as
    :func:`energyplus_shading_suns` but with ``CalculateDailySolarCoeffs``' day angle
    2π/366 per day. Useful to check the reconstruction against a run's report."""
    return _suns(labels, per_hour, lat, lon, tz_hours, year, WEATHER_DAY_ANGLE)


def angle_between_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angles (degrees) between rows of two (T, 3) arrays of unit vectors (stable for tiny
    angles: 2·atan2(|a − b|, |a + b|))."""
    return np.degrees(2.0 * np.arctan2(np.linalg.norm(a - b, axis=-1),
                                       np.linalg.norm(a + b, axis=-1)))


SUNLIT_CUTOFF = 1e-5
"""EnergyPlus sets a sunlit fraction below this to 0 (``FigureSolarBeamAtTimestep``)."""


def as_energyplus_reports(fractions: np.ndarray) -> np.ndarray:
    """Sunlit fractions as EnergyPlus stores them after its clipper: below
    :data:`SUNLIT_CUTOFF` set to 0, above 1 set to 1 (``FigureSolarBeamAtTimestep``)."""
    f = np.asarray(fractions, dtype=np.float64)
    return np.minimum(np.where(f < SUNLIT_CUTOFF, 0.0, f), 1.0)
