"""Where the stored programs live, and what keys everything kept there.

The program store (:mod:`.store`) and the compile options' probe (:mod:`.options`) both keep
files in one folder (the cache folder's ``programs/``, set by
:func:`jaxshade.enable_compilation_cache`; ``None``: nothing is kept). Every key made there
holds the pinned libraries' versions (:func:`versions`) and, for programs, a hash of
jaxshade's own source (:func:`source_hash`), so an upgraded library or an edited jaxshade never
reads an older file.
"""

from __future__ import annotations

import functools
import hashlib
import os
from pathlib import Path

from ..io.atomic import atomic_write_bytes

_FOLDER: list[Path | None] = [None]


def folder() -> Path | None:
    """The folder programs are stored in, or ``None`` when storing is off."""
    return _FOLDER[0]


def use_folder(folder: str | os.PathLike | None) -> Path | None:
    """Store programs in ``folder`` (created when first written); ``None`` turns storing off.
    Returns the folder."""
    _FOLDER[0] = None if folder is None else Path(folder)
    return _FOLDER[0]


def note_path(name: str, text: str) -> Path | None:
    """Where the store notes a fact about ``text`` under this jax and jaxlib (``None`` when
    the store is off): an empty file whose existence is the note (e.g. that XLA accepted
    jaxshade's compile options, :mod:`jaxshade.compilation.options`)."""
    where = _FOLDER[0]
    if where is None:
        return None
    key = hashlib.sha256(f"{name}\n{text}\n{versions()}".encode()).hexdigest()
    return where / f"{name}-{key[:40]}.note"


def write_note(path: Path) -> None:
    """Write the note at ``path`` (a read-only or vanished folder: no note, no error)."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_bytes(path, b"")
    except OSError:
        pass


@functools.cache
def source_hash() -> str:
    """SHA-256 of jaxshade's ``.py`` files (path and bytes), computed once per process."""
    h = hashlib.sha256()
    root = Path(__file__).resolve().parent.parent  # the package, not this folder
    for p in sorted(root.rglob("*.py")):
        h.update(str(p.relative_to(root)).encode())
        h.update(p.read_bytes())
    return h.hexdigest()


@functools.cache
def versions() -> str:
    """The pinned libraries' versions, read once per process (every key holds them)."""
    from importlib.metadata import PackageNotFoundError, version

    out = []
    for name in ("jax", "jaxlib", "equinox", "lineax", "optimistix"):
        try:
            out.append(f"{name}={version(name)}")
        except PackageNotFoundError:
            out.append(f"{name}=?")
    return ",".join(out)
