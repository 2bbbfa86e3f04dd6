"""A one-line progress display on stderr for long work (fits), only when it is a terminal.

``shared/spec/cli.md``: "Long work shows a progress bar on stderr when stderr is a terminal."
Both fit verbs pass a :class:`Progress` as :func:`jaxshade.fit`'s ``callback``; a script may
do the same. Imports nothing heavy (no JAX).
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
