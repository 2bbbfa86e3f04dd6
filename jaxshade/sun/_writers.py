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


def energyplus_layout(plan: StudyPlan) -> EnergyPlusLayout:
    """``InputError`` unless the step is one of EnergyPlus's timesteps and the study lies in
    one calendar year (its start's offset taken as the site's standard time)."""
    step = plan.step_min
    per_hour = 60.0 / step
    if not any(abs(per_hour - n) < 1e-9 for n in EPLUS_TIMESTEPS_PER_HOUR):
        raise InputError(f"--format energyplus: --step {step:g} is not an EnergyPlus timestep "
                         f"(60 / step must be one of {EPLUS_TIMESTEPS_PER_HOUR})")
    per_hour = int(round(per_hour))
    g = plan.grid
    year = g[0].year
    if g[-1].year != year:
        raise InputError(f"--format energyplus: the study runs from {year} into "
                         f"{g[-1].year}; EnergyPlus reads one year per file")
    jan1 = pd.Timestamp(year=year, month=1, day=1, tz=g.tz)
    days = 366 if calendar.isleap(year) else 365
    step_ns = round(step * 60e9)
    row = ((g - jan1).asi8 // step_ns).astype(np.int64)
    return EnergyPlusLayout(year=year, per_hour=per_hour, rows=days * 24 * per_hour,
                            row_of_step=row)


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

    Layout (docs/sun-study.md): header ``Surface Name,<surface>,...``; then one row per
    EnergyPlus timestep of the whole year, in order, ``MM/DD HH:MM`` (the end of the timestep,
    local standard time) then each surface's sunlit fraction. A row holds the study's value at
    the study step inside that timestep; a studied step with the sun down is 0; a row outside
    [start, end) is 1 (no shading, what EnergyPlus assumes for a surface missing from the file)
    and is counted in the second return value.
    """
    plan = study.plan
    lay = energyplus_layout(plan)
    bad = [n for n in study.names if any(c in n for c in ',;!"\n\r')]
    if bad:
        raise InputError(f"--format energyplus: surface name {bad[0]!r} contains a character "
                         "EnergyPlus's CSV reader does not accept (, ; ! \" or a newline)")
    N = len(study.names)
    values = np.ones((lay.rows, N), dtype=np.float64)
    covered = lay.row_of_step
    values[covered] = 0.0
    values[covered[plan.up]] = study.fractions
    jan1 = pd.Timestamp(year=lay.year, month=1, day=1)
    step = timedelta(minutes=60 / lay.per_hour)
    lines = [",".join([EPLUS_TIME_HEADER, *study.names])]
    for r in range(lay.rows):
        lines.append(",".join([_label(jan1, (r + 1) * step), *map(repr, values[r].tolist())]))
    return "\n".join(lines) + "\n", lay.rows - int(np.unique(covered).size)
