"""The IDF objects that make EnergyPlus apply a sun study's ``Schedule:File:Shading`` CSV.

Two routes (``docs/energyplus.md``):

* **Scheduled** (written as objects): ``ShadowCalculation`` = ``Scheduled``, and per surface a
  ``Schedule:File`` reading its column of the CSV and a ``SurfaceProperty:LocalEnvironment``
  naming that schedule as the surface's sunlit fraction. EnergyPlus 25.2 applies it exactly.
* **Imported** (written as comments): ``ShadowCalculation`` = ``Imported`` with one
  ``Schedule:File:Shading``. EnergyPlus 25.2 reads it without error but applies none of its
  columns (its warning: "sunlit fraction schedule not found ... set to 1.0"), a defect fixed
  upstream (NREL/EnergyPlus pull request 11445); for versions with the fix.

The fragment replaces the model's own ``ShadowCalculation`` and ``Timestep`` objects (EnergyPlus
allows one of each).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

from .._study import SunStudy
from .._writers import energyplus_layout, energyplus_names

LIMITS = "jaxshade sunlit fraction"


def _obj(kind: str, fields: Sequence[tuple[object, str]]) -> str:
    """One IDF object, a field per line with its ``!-`` name, as EnergyPlus writes them."""
    lines = [f"{kind},"]
    for i, (value, name) in enumerate(fields):
        end = ";" if i == len(fields) - 1 else ","
        lines.append(f"  {f'{value}{end}':<40} !- {name}")
    return "\n".join(lines)


def handover_idf(study: SunStudy, csv_path: str | os.PathLike,
                 surfaces: Sequence[str] | None = None) -> str:
    """The hand-over IDF for ``study``'s EnergyPlus CSV written at ``csv_path``.

    Args:
        study: the finished study (its step gives EnergyPlus's Timestep, 60 / step per hour).
        csv_path: the CSV file; named by its absolute path, so EnergyPlus finds it whatever
            folder it runs in.
        surfaces: the columns that get a schedule; default every column. Give EnergyPlus's
            exterior heat-transfer surfaces (:func:`exterior_names`): theirs are the fractions
            its heat balance uses, and EnergyPlus 25.2 cannot find the fins it generates
            (``<name> Left`` / ``Right``) by name ("no corresponding surface", a fatal error).

    Returns:
        IDF text: the Scheduled route as objects, the Imported route as comments.
    """
    lay = energyplus_layout(study.plan)
    names = energyplus_names(study.plan)
    wanted = None if surfaces is None else {s.upper() for s in surfaces}
    path = str(Path(csv_path).resolve())
    hours = lay.rows // lay.per_hour
    out = [
        "! jaxshade sun-study hand-over: EnergyPlus uses these sunlit fractions instead of its",
        f"! own shading. CSV: {path}. Replace the model's ShadowCalculation and Timestep.",
        "",
        _obj("ShadowCalculation", [("Scheduled", "Shading Calculation Method"),
                                   ("Timestep", "Shading Calculation Update Frequency Method"),
                                   (1, "Shading Calculation Update Frequency")]),
        "",
        _obj("Timestep", [(lay.per_hour, "Number of Timesteps per Hour")]),
        "",
        _obj("ScheduleTypeLimits", [(LIMITS, "Name"), (0, "Lower Limit Value"),
                                    (1, "Upper Limit Value"), ("Continuous", "Numeric Type")]),
    ]
    for col, name in enumerate(names, start=2):  # column 1 holds the timestep labels
        if wanted is not None and name.upper() not in wanted:
            continue
        out += ["", _obj("Schedule:File", [
            (f"{name} sunlit fraction", "Name"), (LIMITS, "Schedule Type Limits Name"),
            (path, "File Name"), (col, "Column Number"), (1, "Rows to Skip at Top"),
            (hours, "Number of Hours of Data"), ("Comma", "Column Separator"),
            ("No", "Interpolate to Timestep"), (60 // lay.per_hour, "Minutes per Item")]),
            "", _obj("SurfaceProperty:LocalEnvironment", [
                (f"{name} local environment", "Name"), (name, "Exterior Surface Name"),
                (f"{name} sunlit fraction", "Sunlit Fraction Schedule Name")])]
    out += ["", "! The Imported route, for EnergyPlus versions with the fix of NREL/EnergyPlus",
            "! pull request 11445 (25.2 reads it but applies none of the columns): instead of",
            "! the ShadowCalculation, Schedule:File and SurfaceProperty:LocalEnvironment above,",
            "!", *("! " + line for line in _obj("ShadowCalculation", [
                ("Imported", "Shading Calculation Method"),
                ("Timestep", "Shading Calculation Update Frequency Method"),
                (1, "Shading Calculation Update Frequency")]).splitlines()), "!",
            *("! " + line for line in _obj("Schedule:File:Shading",
                                           [(path, "File Name")]).splitlines())]
    return "\n".join(out) + "\n"
