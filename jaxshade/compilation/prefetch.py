"""Stored executables read ahead, in a thread, while a command does its other work.

A warm ``jaxshade render --path jax`` reads one compiled executable from the program store
(:mod:`jaxshade.compilation.store`), and XLA takes 0.2-0.4 s to rebuild it (parsing its HLO,
its buffer assignment: ``deserialize_and_load``) — a fifth of the command. Which executable
the command needs is known only once its scene is read, its topology computed and its render
prepared (the key holds the padded sizes), so that read comes last. But XLA's rebuild runs
without Python's GIL, so it can run beside that work, if the command can guess the file.

It can: a command run again with the same arguments needs the same executables. So the
first process notes, under a *hint* keyed by its command line (:func:`begin`'s ``tag``),
the executables it read or stored; a later process with the same tag starts reading those in
a background thread as soon as JAX is set up, and the store takes the result when it asks
for that file (:func:`take`). The guess is never trusted: the store asks for a file by its
own key, and a prefetched executable it never asks for is simply dropped. A wrong hint (the
scene changed on disk, a file vanished) costs the other core the read and nothing else; the
hint is rewritten when a process used other executables than it lists.

Not before JAX is imported: the clipper's process pool forks, and JAX's threads do not
survive a fork (``jaxshade.topology.workers``), so a command sets JAX up — and starts this
thread — after its topology. At exit the thread is joined (a C++ call must not be running
while Python finalises) and the hint written.
"""

from __future__ import annotations

import atexit
import re
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ..io.atomic import atomic_write_bytes

SUFFIX_HINT = ".hint"
# a hint names files in the store's own folder, nothing else
_NAME = re.compile(r"[A-Za-z0-9_.-]+\.xlaexec")


class _Ahead:
    """The executables one hint lists, read in order by one daemon thread."""

    def __init__(self, paths: list[Path], load: Callable[[Path], Any]) -> None:
        self.done = {p.name: threading.Event() for p in paths}
        self.result: dict[str, Any] = {}
        self.thread = threading.Thread(target=self._run, args=(paths, load), daemon=True,
                                       name="jaxshade-prefetch")  # fmt: skip
        self.thread.start()

    def _run(self, paths: list[Path], load: Callable[[Path], Any]) -> None:
        for p in paths:
            try:
                self.result[p.name] = load(p)
            except Exception:  # noqa: BLE001 - a damaged or foreign file: the store reads it
                pass  # itself and handles it as it would have
            finally:
                self.done[p.name].set()


_STATE: dict[str, Any] = {"hint": None, "listed": [], "used": [], "ahead": None,
                          "at_exit": False}
_LOCK = threading.Lock()


def begin(hint: Path, load: Callable[[Path], Any]) -> int:
    """Start reading the executables that the file ``hint`` lists (beside it, in the store's
    folder: the last process with the same command line used them), with ``load(path)`` (the
    store's reader, returning the loaded executable), in a background thread; from now on note
    the executables this process uses, for the next. Returns how many reads were started (0:
    no hint, or none of its files left). Once per process: a second call changes nothing."""
    with _LOCK:
        if _STATE["hint"] is not None:
            return 0
        _STATE["hint"] = hint
        try:
            listed = hint.read_text(encoding="utf-8").split()
        except (OSError, UnicodeDecodeError):
            listed = []
        listed = [n for n in listed if _NAME.fullmatch(n)]
        _STATE["listed"] = listed
        if not _STATE["at_exit"]:
            atexit.register(_finish)
            _STATE["at_exit"] = True
        there = [hint.parent / n for n in listed if (hint.parent / n).is_file()]
        if there:
            _STATE["ahead"] = _Ahead(there, load)
        return len(there)


def take(path: Path) -> Any | None:
    """The executable read ahead from ``path`` (waiting for the thread if it is still at
    it), or ``None`` when none was, or its read failed; each is handed out once."""
    ahead = _STATE["ahead"]
    if ahead is None or path.name not in ahead.done:
        return None
    ahead.done[path.name].wait()
    return ahead.result.pop(path.name, None)


def note_used(path: Path) -> None:
    """Note that this process read or stored the executable at ``path`` (for the hint)."""
    with _LOCK:
        if _STATE["hint"] is not None and path.name not in _STATE["used"]:
            _STATE["used"].append(path.name)


def _finish() -> None:
    """At exit: wait for the thread, then write the hint if this process used other
    executables than it listed (none used: the hint is left as it is)."""
    ahead = _STATE["ahead"]
    if ahead is not None:
        ahead.thread.join()
    used, path = _STATE["used"], _STATE["hint"]
    if path is None or not used or used == _STATE["listed"]:
        return
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_bytes(path, ("\n".join(used) + "\n").encode())
    except OSError:
        pass  # a read-only cache: no hint, no harm


def reset() -> None:
    """Forget this process's hint and read-ahead (tests; waits for a running thread)."""
    ahead = _STATE["ahead"]
    if ahead is not None:
        ahead.thread.join()
    with _LOCK:
        _STATE.update(hint=None, listed=[], used=[], ahead=None)
