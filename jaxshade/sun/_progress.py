"""A one-line progress bar on stderr, drawn only when stderr is a terminal."""

from __future__ import annotations

import sys
import time
from typing import TextIO


class Progress:
    """``[#####.....]  12/550 chunks  3.1 min left``, redrawn in place; silent off a terminal.

    Args:
        total: number of units of work.
        label: what a unit is called.
        stream: where to draw (default ``sys.stderr``).
        enabled: force on/off (default: ``stream.isatty()``).
    """

    def __init__(self, total: int, label: str = "chunks", stream: TextIO | None = None,
                 enabled: bool | None = None) -> None:
        self.total, self.label, self.done = int(total), label, 0
        self.stream = sys.stderr if stream is None else stream
        self.enabled = self.stream.isatty() if enabled is None else enabled
        self.t0 = time.perf_counter()
        self._draw()

    def advance(self, n: int = 1) -> None:
        self.done += n
        self._draw()

    def close(self) -> None:
        if self.enabled:
            self.stream.write("\n")
            self.stream.flush()

    def _draw(self) -> None:
        if not self.enabled:
            return
        width = 30
        frac = self.done / self.total if self.total else 1.0
        bar = "#" * int(round(width * frac))
        el = time.perf_counter() - self.t0
        left = f"  {el / frac * (1 - frac) / 60:.1f} min left" if 0 < frac < 1 else ""
        self.stream.write(f"\r[{bar:.<{width}}] {self.done:>{len(str(self.total))}}/"
                          f"{self.total} {self.label}{left}   ")
        self.stream.flush()
