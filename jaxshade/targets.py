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

from .errors import InputError

_PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
_NPY_MAGIC = b"\x93NUMPY"

__all__ = ["read_target"]


MAX_PIXELS = 1 << 26  # 67 Mpixel: refused from the file's header, before any decoding


def _check_header_size(path: str, width: int, height: int, size) -> None:
    """Refuse a wrong or absurd size from the header alone: a small compressed file can
    claim an image of many GB, which must not be decoded only to be rejected."""
    if size is not None:
        want_w, want_h = int(size[0]), int(size[1])
        if (height, width) != (want_h, want_w):
            raise InputError(
                f"{path}: target is {width}x{height} pixels (width x height) but "
                f"the scene's camera is {want_w}x{want_h}"
            )
    elif width * height > MAX_PIXELS:
        raise InputError(f"{path}: target claims {width}x{height} pixels (more than "
                         f"{MAX_PIXELS} pixels)")


def _read_png(path: str, size) -> np.ndarray:
    # pypng, not Pillow: Pillow (behind imageio / scikit-image) reads 16-bit RGB as 8-bit.
    import png

    def unreadable(e: Exception) -> InputError:
        first = (str(e).strip().splitlines() or [""])[0][:120]
        return InputError(f"{path}: unreadable PNG: {type(e).__name__}: {first}")

    try:
        reader = png.Reader(filename=path)
        reader.preamble()  # the header chunks only: width, height, channels, bit depth
    except Exception as e:  # noqa: BLE001 -- any decoder failure is a bad input file
        raise unreadable(e) from None
    if reader.alpha:
        raise InputError(
            f"{path}: PNG has an alpha channel ({reader.planes} channels); targets must be "
            "grayscale or RGB without alpha"
        )
    _check_header_size(path, reader.width, reader.height, size)
    try:
        width, height, rows, info = reader.asDirect()
        data = np.vstack([np.asarray(row, dtype=np.uint32) for row in rows])
    except Exception as e:  # noqa: BLE001 -- any decoder failure is a bad input file
        raise unreadable(e) from None
    planes = int(info["planes"])
    if info.get("alpha", False):  # a tRNS chunk turns into alpha on expansion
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


def _read_npy(path: str, size) -> np.ndarray:
    try:
        # memory-mapped: the header's shape and dtype are checked before any data is read
        img = np.load(path, mmap_mode="r", allow_pickle=False)
    except Exception as e:  # noqa: BLE001 -- a corrupt or object array is a bad input file
        raise InputError(f"{path}: unreadable .npy file: {type(e).__name__}: {e}") from None
    if not isinstance(img, np.ndarray) or not np.issubdtype(img.dtype, np.floating):
        raise InputError(f"{path}: .npy target must hold a float array, got dtype {img.dtype}")
    if img.ndim != 3 or img.shape[2] != 3:
        raise InputError(f"{path}: .npy target must have shape (height, width, 3), got {img.shape}")
    _check_header_size(path, img.shape[1], img.shape[0], size)
    try:
        return np.array(img, dtype=np.float64)
    except Exception as e:  # noqa: BLE001 -- a file shorter than its header says
        raise InputError(f"{path}: unreadable .npy file: {type(e).__name__}: {e}") from None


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
        img = _read_png(path, size)
    elif head.startswith(_NPY_MAGIC):
        img = _read_npy(path, size)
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
