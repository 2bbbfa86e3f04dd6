"""Reading target images for fits (``jaxshade fit-light`` / ``fit-bump``).

A target is what a render of the scene's camera view should look like
(``docs/image-model.md``): linear values (no gamma), an array of shape
``(height, width, 3)`` indexed ``[row, col]``. Read by :mod:`jaxshade.io.images` (the rules are
``docs/images.md``); two file formats, told apart by their first bytes (not by the file name):

* PNG, 8- or 16-bit, grayscale or RGB: integer values scaled to [0, 1] (``v / 255`` or
  ``v / 65535``), a gray image copied to all three channels. An alpha channel is dropped when
  fully opaque and refused otherwise (the image model has no transparency).
* ``.npy``: a float array of shape ``(height, width, 3)``, read as is (unclipped).

The size is checked against the camera from the file's header, before any pixel is decoded.
Every problem raises :class:`jaxshade.errors.InputError` naming the file.
"""

from __future__ import annotations

import os
from typing import TYPE_CHECKING

import numpy as np

from ..errors import InputError
from ..io import images

if TYPE_CHECKING:  # annotations only: strings, never evaluated (__future__)
    from jaxtyping import Float

__all__ = ["read_target"]


MAX_PIXELS = 1 << 26  # 67 Mpixel: refused from the file's header, before any decoding


def _size_check(path: str, size: tuple[int, int] | None) -> images.SizeCheck:
    """Refuse a wrong or absurd size from the header alone: a small compressed file can
    claim an image of many GB, which must not be decoded only to be rejected."""

    def check(width: int, height: int) -> None:
        if size is not None:
            want_w, want_h = int(size[0]), int(size[1])
            if (height, width) != (want_h, want_w):
                raise InputError(
                    f"{path}: target is {width}x{height} pixels (width x height) but "
                    f"the scene's camera is {want_w}x{want_h}"
                )
        elif width * height > MAX_PIXELS:
            raise InputError(
                f"{path}: target claims {width}x{height} pixels (more than {MAX_PIXELS} pixels)"
            )

    return check


def _read_png(path: str, size: tuple[int, int] | None) -> np.ndarray:
    try:
        return images.as_rgb(images.opaque(images.read_png(path, _size_check(path, size))))
    except images.Unreadable as e:
        raise InputError(f"{path}: unreadable PNG: {e.detail}") from None
    except images.ImageError as e:
        raise InputError(f"{path}: PNG {e}") from None


def _read_npy(path: str, size: tuple[int, int] | None) -> np.ndarray:
    check = _size_check(path, size)

    def check_shape(shape: tuple[int, ...]) -> None:
        if len(shape) != 3 or shape[2] != 3:
            raise InputError(
                f"{path}: .npy target must have shape (height, width, 3), got {shape}"
            )
        check(shape[1], shape[0])

    try:
        return images.read_npy(path, check_shape)
    except images.Unreadable as e:
        raise InputError(f"{path}: unreadable .npy file: {e.detail}") from None
    except images.ImageError as e:
        raise InputError(f"{path}: .npy target {e}") from None


def read_target(
    path: str | os.PathLike, size: tuple[int, int] | None = None
) -> Float[np.ndarray, "height width 3"]:
    """Read a target image as float64, shape ``(height, width, 3)``, linear values.

    Args:
        path: a PNG (8/16-bit, gray or RGB, alpha only if fully opaque) or ``.npy`` (float,
            (H, W, 3)) file.
        size: ``(width, height)`` in pixels that the image must have (the scene camera's);
            ``None`` accepts any size.

    Raises:
        InputError: unreadable or unsupported file, a non-opaque alpha channel, wrong shape or
            size, non-finite values; the message names the file (and both sizes for a mismatch).
    """
    path = os.fspath(path)
    try:
        kind = images.file_kind(path)
    except OSError as e:
        raise InputError(f"{path}: cannot read the target image: {e.strerror or e}") from None
    if kind == "png":
        img = _read_png(path, size)
    elif kind == "npy":
        img = _read_npy(path, size)
    else:
        raise InputError(f"{path}: not a PNG or .npy file")
    bad = ~np.isfinite(img)
    if bad.any():
        raise InputError(f"{path}: target has {int(bad.sum())} non-finite values")
    return img
