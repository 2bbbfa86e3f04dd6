"""The study's clock: ISO 8601 times and the grid of steps in [start, end)."""

from __future__ import annotations

import math
from datetime import UTC, datetime, timedelta

import numpy as np
import pandas as pd

from ..errors import InputError

MAX_STEPS = 5_000_000  # a guard against a typo (a minute step over a century)


def parse_time(text: str, option: str) -> datetime:
    """An ISO 8601 time (``2025-06-21T05:00``, ``...+02:00``, ``...Z``) as an aware datetime; a
    time without an offset is UTC. ``InputError`` naming ``option`` if it does not parse."""
    try:
        t = datetime.fromisoformat(str(text).strip())
    except ValueError:
        raise InputError(f"{option} {text!r}: not an ISO 8601 time "
                         "(e.g. 2025-06-21T05:00 or 2025-06-21T05:00+02:00)") from None
    return t.replace(tzinfo=UTC) if t.tzinfo is None else t


def step_grid(start: datetime, end: datetime, step_min: float) -> pd.DatetimeIndex:
    """Times ``start + k·step`` (k = 0, 1, ...) before ``end``, in ``start``'s offset.

    Each time is computed from ``k`` in integer nanoseconds (no accumulated rounding), so the
    grid is the same wherever it is built. Raises ``InputError`` for a step that is not a
    positive finite number of minutes, an end not after the start, or an absurd step count.
    """
    if not (isinstance(step_min, int | float) and math.isfinite(step_min) and step_min > 0):
        raise InputError(f"--step {step_min!r}: must be a positive number of minutes")
    if end <= start:
        raise InputError(f"--end {end.isoformat()} is not after --start {start.isoformat()}")
    step_ns = round(step_min * 60e9)
    if step_ns <= 0:
        raise InputError(f"--step {step_min!r}: shorter than a nanosecond")
    span_ns = (end - start) // timedelta(microseconds=1) * 1000
    n = -(-span_ns // step_ns)  # ceil: every k with k·step < span
    if n > MAX_STEPS:
        raise InputError(f"--step {step_min!r} gives {n} steps between --start and --end "
                         f"(more than {MAX_STEPS}); use a longer step or a shorter period")
    t0 = pd.Timestamp(start)
    return pd.DatetimeIndex(t0 + pd.to_timedelta(np.arange(n, dtype=np.int64) * step_ns,
                                                 unit="ns"))


def iso(t: pd.Timestamp) -> str:
    """``2025-06-21T05:00:00+02:00``: ISO 8601 with the offset, seconds always, fractions of a
    second only when there are any."""
    return t.isoformat()
