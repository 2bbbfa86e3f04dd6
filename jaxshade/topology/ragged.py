"""Ragged (offset-indexed) arrays: the one gather used for polygons' vertices and edges."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # annotations only: strings, never evaluated (__future__)
    from jaxtyping import Int


def ragged_index(
    starts: Int[np.ndarray, " K"], counts: Int[np.ndarray, " K"]
) -> tuple[Int[np.ndarray, " M"], Int[np.ndarray, " K+1"]]:
    """The indices of the ranges ``starts[k] : starts[k] + counts[k]`` concatenated, and the
    offsets of each range in that concatenation (``offs[k] : offs[k + 1]``), M = sum(counts)."""
    offs = np.concatenate([[0], np.cumsum(counts)])
    return np.repeat(starts - offs[:-1], counts) + np.arange(offs[-1]), offs


def sorted_unique(x: Int[np.ndarray, " M"]) -> Int[np.ndarray, " K"]:
    """``np.unique(x)`` of a 1D array of integers (or floats, no NaN) by sorting: numpy 2's
    hash-based unique took 3.3 s where this takes 0.07 s on 3 million keys (the eye's
    candidate pairs of a 10,000-polygon site), and its first call imports ``numpy.ma``
    (15 ms of a command's start)."""
    s = np.sort(x)
    return s[np.r_[True, s[1:] != s[:-1]]] if s.size else s
