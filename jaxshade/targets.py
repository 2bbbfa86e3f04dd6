"""Reading target images for fits (``jaxshade fit-light`` / ``fit-bump``).

A target is what a render of the scene's camera view should look like
(``shared/spec/image-model.md``): linear values (no gamma), an array of shape
``(height, width, 3)`` indexed ``[row, col]``. Two file formats, told apart by their first bytes
(not by the file name):

* PNG, 8- or 16-bit, grayscale or RGB: integer values scaled to [0, 1] (``v / 255`` or
  ``v / 65535``), a gray image copied to all three channels. An alpha channel is refused: the
  image model has no transparency, and silently dropping it could hide a wrongly exported
  target.
* ``.npy``: a float array of shape ``(height, width, 3)``, read as is (unclipped).

Every problem raises :class:`jaxshade.commands.InputError` naming the file.
"""

from __future__ import annotations

import os

import numpy as np
from jaxtyping import Float

from .commands import InputError

_PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
_NPY_MAGIC = b"\x93NUMPY"

__all__ = ["read_target"]


def _read_png(path: str) -> np.ndarray:
    # pypng, not Pillow: Pillow (behind imageio / scikit-image) reads 16-bit RGB as 8-bit.
    import png

    try:
        width, height, rows, info = png.Reader(filename=path).asDirect()
        data = np.vstack([np.asarray(row, dtype=np.uint32) for row in rows])
    except Exception as e:  # noqa: BLE001 -- any decoder failure is a bad input file
        first = (str(e).strip().splitlines() or [""])[0][:120]
        raise InputError(f"{path}: unreadable PNG: {type(e).__name__}: {first}") from None
    planes = int(info["planes"])
    if info.get("alpha", False):
        raise InputError(
            f"{path}: PNG has an alpha channel ({planes} channels); targets must be "
            "grayscale or RGB without alpha"
        )
    if planes not in (1, 3) or data.shape != (height, width * planes):
        raise InputError(f"{path}: PNG has unsupported layout ({planes} channels)")
    img = data.reshape(height, width, planes).astype(np.float64)
    if planes == 1:
        img = np.repeat(img, 3, axis=2)
    return img / float(2 ** int(info["bitdepth"]) - 1)


def _read_npy(path: str) -> np.ndarray:
    try:
        img = np.load(path, allow_pickle=False)
    except Exception as e:  # noqa: BLE001 -- a corrupt or object array is a bad input file
        raise InputError(f"{path}: unreadable .npy file: {type(e).__name__}: {e}") from None
    if not isinstance(img, np.ndarray) or not np.issubdtype(img.dtype, np.floating):
        raise InputError(f"{path}: .npy target must hold a float array, got dtype {img.dtype}")
    if img.ndim != 3 or img.shape[2] != 3:
        raise InputError(f"{path}: .npy target must have shape (height, width, 3), got {img.shape}")
    return img.astype(np.float64)


def read_target(
    path: str | os.PathLike, size: tuple[int, int] | None = None
) -> Float[np.ndarray, "height width 3"]:
    """Read a target image as float64, shape ``(height, width, 3)``, linear values.

    Args:
        path: a PNG (8/16-bit, gray or RGB, no alpha) or ``.npy`` (float, (H, W, 3)) file.
        size: ``(width, height)`` in pixels that the image must have (the scene camera's);
            ``None`` accepts any size.

    Raises:
        InputError: unreadable or unsupported file, alpha channel, wrong shape or size,
            non-finite values; the message names the file (and both sizes for a mismatch).
    """
    path = os.fspath(path)
    try:
        with open(path, "rb") as f:
            head = f.read(8)
    except OSError as e:
        raise InputError(f"{path}: cannot read the target image: {e.strerror or e}") from None
    if head.startswith(_PNG_MAGIC):
        img = _read_png(path)
    elif head.startswith(_NPY_MAGIC):
        img = _read_npy(path)
    else:
        raise InputError(f"{path}: not a PNG or .npy file")
    if size is not None:
        width, height = int(size[0]), int(size[1])
        if img.shape[:2] != (height, width):
            raise InputError(
                f"{path}: target is {img.shape[1]}x{img.shape[0]} pixels (width x height) but "
                f"the scene's camera is {width}x{height}"
            )
    bad = ~np.isfinite(img)
    if bad.any():
        raise InputError(f"{path}: target has {int(bad.sum())} non-finite values")
    return img
