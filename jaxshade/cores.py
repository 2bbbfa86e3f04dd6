"""How many cores this process may use: what the worker pools and threads size themselves to."""

from __future__ import annotations

import os


def usable_cores() -> int:
    """The cores this process may run on (its CPU affinity where the platform tells it, as in
    a container or under ``taskset``; else the machine's count), at least 1."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on every platform (macOS, Windows)
        return os.cpu_count() or 1
