"""Atomic file output: write to a temporary file in the same folder, then ``os.replace``.

A reader never sees a half-written file, and an existing output is replaced only when the
writer succeeds (``docs/cli.md``). The temporary file lives in the destination folder
because ``os.replace`` is atomic only within one file system.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def atomic_output(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; rename it onto ``path`` if the block succeeds.

    The temporary name keeps ``path``'s suffix (``.png``, ``.npy``, ...) so writers that pick a
    format from the extension work. On an exception the temporary file is deleted and ``path``
    is left as it was.

    Example::

        with atomic_output("out.png") as tmp:
            skimage.io.imsave(tmp, image)
    """
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    try:
        fd, tmp_name = tempfile.mkstemp(
            dir=folder, prefix=f".{path.name}.", suffix=f".tmp{path.suffix}"
        )
    except OSError as e:  # name what the user asked for, not the temporary file
        raise OSError(e.errno, e.strerror, str(path)) from None
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        yield tmp
        # mkstemp makes 0600 files; give the output the usual permissions
        os.chmod(tmp, 0o666 & ~_umask())
        try:
            os.replace(tmp, path)
        except OSError as e:
            raise OSError(e.errno, e.strerror, str(path)) from None
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        raise


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (flushed and fsynced before the rename)."""
    with atomic_output(path) as tmp:
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())


def atomic_write_text(path: str | os.PathLike, text: str, encoding: str = "utf-8") -> None:
    """Write ``text`` to ``path`` atomically (UTF-8 by default, newlines as given)."""
    atomic_write_bytes(path, text.encode(encoding))
