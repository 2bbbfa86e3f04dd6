"""``--resume DIR``: finished chunks kept on disk, so a killed study continues where it stopped.

DIR holds ``study.json`` (what the study is: a fingerprint of the scene, the suns and the
chunking) and one ``chunk-NNNNNN-tile-TTT.npy`` per finished task, each written atomically
after it was checked. A DIR that holds another study is refused rather than mixed in.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..io.atomic import atomic_output
from ._chunk import check_fractions

FORMAT = "jaxshade.sun-study-resume/1"


class ResumeStore:
    """The chunks of one study in ``folder`` (created if missing).

    Args:
        folder: the ``--resume`` directory.
        fingerprint: JSON-able description of the study; must equal the stored one.

    Raises:
        InputError: ``folder`` is a file, or holds a different study.
    """

    def __init__(self, folder: str | Path, fingerprint: dict[str, Any]) -> None:
        self.folder = Path(folder)
        if self.folder.exists() and not self.folder.is_dir():
            raise InputError(f"--resume {folder}: exists and is not a directory")
        self.folder.mkdir(parents=True, exist_ok=True)
        want = {"format": FORMAT, **fingerprint}
        meta = self.folder / "study.json"
        if meta.exists():
            try:
                have = json.loads(meta.read_text())
            except ValueError:
                raise InputError(f"--resume {folder}: study.json is not JSON") from None
            if have != want:
                diff = sorted(k for k in set(have) | set(want) if have.get(k) != want.get(k))
                raise InputError(f"--resume {folder}: holds a different study (differs in "
                                 f"{', '.join(diff)}); use another directory")
        else:
            with atomic_output(meta) as tmp:
                tmp.write_text(json.dumps(want, indent=1) + "\n")

    def _path(self, i: int, j: int) -> Path:
        return self.folder / f"chunk-{i:06d}-tile-{j:03d}.npy"

    def load(self, i: int, j: int, n_polygons: int, k: int) -> np.ndarray | None:
        """Chunk ``i``, tile ``j`` if it is stored and passes the checks; ``None`` otherwise (a
        file that fails them is reported on stderr and recomputed)."""
        p = self._path(i, j)
        if not p.exists():
            return None
        try:
            return check_fractions(np.load(p, allow_pickle=False), n_polygons, k, f"{p}")
        except (OSError, ValueError, RuntimeError) as e:
            print(f"jaxshade sun-study: {p}: unusable ({e}); computing it again",
                  file=sys.stderr)
            return None

    def save(self, i: int, j: int, fractions: np.ndarray) -> None:
        with atomic_output(self._path(i, j)) as tmp, open(tmp, "wb") as f:
            np.save(f, np.ascontiguousarray(fractions, dtype=np.float64), allow_pickle=False)
