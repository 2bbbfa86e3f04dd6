"""The :class:`Draw` protocol: the four random choices every fuzz generator makes.

:class:`RngDraw` answers them from a seeded numpy generator (the campaign: deterministic per
case, fast), :class:`HypDraw` from hypothesis' ``draw`` (the tests: shrinkable). hypothesis is
a dev extra, imported only when a :class:`HypDraw` is made.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Protocol

import numpy as np


class Draw(Protocol):
    """Where a generator gets its random choices (so hypothesis and numpy can both drive it)."""

    def float(self, lo: float, hi: float) -> float: ...
    def int(self, lo: int, hi: int) -> int: ...  # inclusive
    def bool(self, p: float = 0.5) -> bool: ...
    def choice(self, seq: Sequence[Any]) -> Any: ...


class RngDraw:
    """A :class:`Draw` over a numpy generator (the campaign)."""

    def __init__(self, rng: np.random.Generator):
        self.rng = rng

    def float(self, lo, hi):
        return float(self.rng.uniform(lo, hi))

    def int(self, lo, hi):
        return int(self.rng.integers(lo, hi + 1))

    def bool(self, p=0.5):
        return bool(self.rng.random() < p)

    def choice(self, seq):
        return seq[int(self.rng.integers(len(seq)))]


class HypDraw:
    """A :class:`Draw` over hypothesis' ``draw`` (shrinkable)."""

    def __init__(self, draw):
        from hypothesis import strategies  # a dev extra: imported only where it is used

        self.draw = draw
        self.st = strategies

    def float(self, lo, hi):
        return self.draw(self.st.floats(lo, hi, allow_nan=False, allow_infinity=False))

    def int(self, lo, hi):
        return self.draw(self.st.integers(lo, hi))

    def bool(self, p=0.5):
        # hypothesis shrinks booleans towards False; p only matters for the numpy generator
        return self.draw(self.st.booleans())

    def choice(self, seq):
        return seq[self.draw(self.st.integers(0, len(seq) - 1))]
