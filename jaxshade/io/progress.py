"""One-line progress displays on stderr for long work, drawn only when it is a terminal.

``docs/cli.md``: "Long work shows a progress bar on stderr when stderr is a terminal."
Both fit verbs pass a :class:`Progress` as :func:`jaxshade.fit`'s ``callback`` (a script may do
the same); ``sun-study`` counts its tasks with a :class:`ProgressBar`. Imports nothing heavy.
"""

from __future__ import annotations

import sys
import time
from typing import Any, TextIO


class Progress:
    """A :func:`jaxshade.fit` ``callback`` that redraws one status line on ``stream``.

    ``label`` starts the line (e.g. ``"fit-light 0"``); ``stream`` defaults to stderr. Writes
    nothing unless ``stream.isatty()``, so pipes and log files stay clean. Call :meth:`close`
    (or use it as a context manager) to erase the line when the fit ends.
    """

    def __init__(self, label: str, stream: TextIO | None = None):
        self.label = label
        self.stream = sys.stderr if stream is None else stream
        self.enabled = bool(getattr(self.stream, "isatty", lambda: False)())
        self.t0 = time.perf_counter()

    def __call__(self, info: Any) -> None:
        """Redraw the line for one :class:`jaxshade.StepInfo` (a step or a refresh)."""
        if not self.enabled:
            return
        frac = min(info.step / max(info.max_steps, 1), 1.0)
        bar = "#" * int(20 * frac)
        what = "refresh" if info.event == "refresh" else f"step {info.step}"
        self.stream.write(
            f"\r{self.label} [{bar:<20}] outer {info.outer} {what} loss {info.loss:.4g} "
            f"({time.perf_counter() - self.t0:.1f} s)\x1b[K"
        )
        self.stream.flush()

    def close(self) -> None:
        """Erase the status line (nothing to do when not on a terminal)."""
        if self.enabled:
            self.stream.write("\r\x1b[K")
            self.stream.flush()

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class ProgressBar:
    """A bar over a known amount of work (``sun-study``'s tasks):
    ``[#####.....]  12/550 chunks  3.1 min left``, redrawn in place; silent off a terminal.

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
