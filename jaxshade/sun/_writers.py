"""Output files: the study's CSV, and the CSV EnergyPlus imports as external shading.

Numbers are written with ``repr`` (the shortest text that reads back as the same float64), so
a file is the same byte for byte whenever the fractions are the same bit for bit.
"""

from __future__ import annotations

import calendar
import csv
import io
from dataclasses import dataclass
from datetime import timedelta

import numpy as np
import pandas as pd

from ..errors import InputError
from ._study import StudyPlan, SunStudy
from ._times import iso

# the Timestep object's allowed values (timesteps per hour), EnergyPlus Input Output Reference
EPLUS_TIMESTEPS_PER_HOUR = (1, 2, 3, 4, 5, 6, 10, 12, 15, 20, 30, 60)
EPLUS_TIME_HEADER = "Surface Name"  # the first header cell EnergyPlus itself exports


def study_csv(study: SunStudy) -> str:
    """``time,<object>:<index>,...`` then one row per daylight step (ISO 8601 with offset)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["time", *study.names])
    for t, row in zip(study.times, study.fractions, strict=True):
        w.writerow([iso(t), *map(repr, row.tolist())])
    return buf.getvalue()


@dataclass(frozen=True)
class EnergyPlusLayout:
    """Where a study's steps fall in EnergyPlus's year of timesteps.

    Attributes:
        year: the calendar year (in the study's offset, taken as local standard time).
        per_hour: timesteps per hour (60 / step).
        rows: 8760·per_hour, or 8784·per_hour in a leap year.
        row_of_step: (len(grid),) the row each study step falls in.
    """

    year: int
    per_hour: int
    rows: int
    row_of_step: np.ndarray


def shading_offset_min(per_hour: int) -> float:
    """Minutes from a timestep's start to the instant EnergyPlus shades it: the end of the
    timestep when there are several per hour, the middle of the hour when there is one (the
    sun EnergyPlus reports, and shades with, at each timestep; docs/energyplus.md)."""
    step = 60.0 / per_hour
    return step if per_hour > 1 else step / 2


def energyplus_layout(plan: StudyPlan) -> EnergyPlusLayout:
    """Where each study step goes: row r (the timestep ending (r+1)·step after Jan 1 00:00)
    holds the step at or just before the instant EnergyPlus shades that timestep (see
    :func:`shading_offset_min`): a step at t goes to the first row whose instant is ≥ t.

    ``InputError`` unless the step is one of EnergyPlus's timesteps and every step falls in one
    calendar year's rows (the year of the first step, its offset taken as the site's standard
    time): at sub-hourly timesteps a step at Jan 1 00:00 belongs to the year before, so start
    one step later (``--start 2025-01-01T00:10`` for 10 minutes) and end one step after the
    year's end.
    """
    step = plan.step_min
    per_hour = 60.0 / step
    if not any(abs(per_hour - n) < 1e-9 for n in EPLUS_TIMESTEPS_PER_HOUR):
        raise InputError(f"--format energyplus: --step {step:g} is not an EnergyPlus timestep "
                         f"(60 / step must be one of {EPLUS_TIMESTEPS_PER_HOUR})")
    per_hour = int(round(per_hour))
    g = plan.grid
    year = g[0].year
    jan1 = pd.Timestamp(year=year, month=1, day=1, tz=g.tz)
    days = 366 if calendar.isleap(year) else 365
    rows = days * 24 * per_hour
    step_ns = round(step * 60e9)
    offset_ns = round(shading_offset_min(per_hour) * 60e9)
    # ceil((t - jan1 - offset) / step): the first row whose shading instant is at or after t
    row = -((offset_ns - (g - jan1).asi8) // step_ns).astype(np.int64)
    bad = np.flatnonzero((row < 0) | (row >= rows))
    if bad.size:
        t = g[int(bad[0])]
        raise InputError(f"--format energyplus: the step at {t.isoformat()} falls outside "
                         f"EnergyPlus's year {year} (its timesteps are shaded at "
                         f"{shading_offset_min(per_hour):g} min after each timestep's start, "
                         "Jan 1 to Dec 31 24:00); EnergyPlus reads one year per file")
    return EnergyPlusLayout(year=year, per_hour=per_hour, rows=rows, row_of_step=row)


def energyplus_names(plan: StudyPlan) -> tuple[str, ...]:
    """The file's column names: a polygon that is its object's only polygon is named as the
    object (an EnergyPlus surface imported by ``jaxshade import-idf``), others
    ``<object>:<index>``."""
    objects = plan.payload.scene.objects
    return tuple(objects[oi].name if len(objects[oi].polygons) == 1 else name
                 for name, (oi, _, _, _) in zip(plan.names, plan.payload.scene.flat_polygons(),
                                                strict=True))


def _label(jan1: pd.Timestamp, end: timedelta) -> str:
    """EnergyPlus's ``MM/DD HH:MM`` for a timestep ending ``end`` after Jan 1 00:00 (the
    day's last timestep ends at ``24:00`` of that day, as EnergyPlus writes it)."""
    t = jan1 + end
    if t.hour == 0 and t.minute == 0:
        d = t - timedelta(days=1)
        return f"{d.month:02d}/{d.day:02d} 24:00"
    return f"{t.month:02d}/{t.day:02d} {t.hour:02d}:{t.minute:02d}"


def energyplus_csv(study: SunStudy) -> tuple[str, int]:
    """The ``Schedule:File:Shading`` CSV for ``study`` and the number of rows it did not cover.

    Layout (docs/sun-study.md): header ``Surface Name,<surface>,...`` (names from
    :func:`energyplus_names`); then one row per EnergyPlus timestep of the whole year, in
    order, ``MM/DD HH:MM`` (the end of the timestep, local standard time) then each surface's
    sunlit fraction. A row holds the study's value at the step placed in it by
    :func:`energyplus_layout` (the instant EnergyPlus shades it); a studied step with the sun
    down is 0; a row no step falls in is 1 (no shading, what EnergyPlus assumes for a surface
    missing from the file) and is counted in the second return value.
    """
    plan = study.plan
    lay = energyplus_layout(plan)
    names = energyplus_names(plan)
    bad = [n for n in names if any(c in n for c in ',;!"\n\r')]
    if bad:
        raise InputError(f"--format energyplus: surface name {bad[0]!r} contains a character "
                         "EnergyPlus's CSV reader does not accept (, ; ! \" or a newline)")
    N = len(names)
    values = np.ones((lay.rows, N), dtype=np.float64)
    covered = lay.row_of_step
    values[covered] = 0.0
    values[covered[plan.up]] = study.fractions
    jan1 = pd.Timestamp(year=lay.year, month=1, day=1)
    step = timedelta(minutes=60 / lay.per_hour)
    lines = [",".join([EPLUS_TIME_HEADER, *names])]
    for r in range(lay.rows):
        lines.append(",".join([_label(jan1, (r + 1) * step), *map(repr, values[r].tolist())]))
    return "\n".join(lines) + "\n", lay.rows - int(np.unique(covered).size)
