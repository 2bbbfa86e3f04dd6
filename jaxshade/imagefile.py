"""Image files: 16-bit linear PNG (clipped to [0, 1]) or ``.npy`` (float, unclipped).

``shared/spec/image-model.md``: values are linear (no gamma); PNG files hold them clipped to
[0, 1] as 16-bit RGB, and a PNG target is read back the same way. Writes are atomic.

PNG goes through ``pypng``: Pillow (behind scikit-image and imageio) has no 16-bit RGB mode and
silently reads such files as 8-bit, which would cost a fit two decimal digits.
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import png  # pypng

from . import images
from .atomic import atomic_write_bytes

if TYPE_CHECKING:  # annotations only: strings, never evaluated (__future__)
    from jaxtyping import Float


def encode_png16(image: Float[np.ndarray, "H W 3"]) -> bytes:
    """16-bit RGB PNG bytes of a linear image in [0, 1] (values outside are clipped)."""
    img = np.asarray(image, dtype=np.float64)
    if img.ndim != 3 or img.shape[2] != 3:
        raise ValueError(f"encode_png16: image must have shape (H, W, 3), got {img.shape}")
    h, w, _ = img.shape
    data = np.round(np.clip(np.nan_to_num(img, nan=0.0), 0.0, 1.0) * 65535.0).astype(np.uint16)
    buf = io.BytesIO()
    png.Writer(width=w, height=h, greyscale=False, bitdepth=16).write(buf, data.reshape(h, w * 3))
    return buf.getvalue()


def write_preview(path: str | Path, image: Float[np.ndarray, "H W 3"], gamma: float = 2.2) -> Path:
    """An 8-bit PNG for looking at (values^(1/gamma)); not for reading back as data."""
    img = np.clip(np.nan_to_num(np.asarray(image, dtype=np.float64)), 0.0, 1.0) ** (1.0 / gamma)
    h, w, _ = img.shape
    data = np.round(img * 255.0).astype(np.uint8).reshape(h, w * 3)
    buf = io.BytesIO()
    png.Writer(width=w, height=h, greyscale=False, bitdepth=8).write(buf, data)
    atomic_write_bytes(path, buf.getvalue())
    return Path(path)


def read_png(path: str | Path) -> tuple[np.ndarray, int, bool]:
    """(array (H, W, C) of floats in [0, 1], channels C, has_alpha) of an 8- or 16-bit PNG.

    The raw decoded pixels of :func:`jaxshade.images.read_png` (alpha kept, for inspecting
    written files). Raises ValueError for a file that is not a readable PNG.
    """
    try:
        d = images.read_png(path)
    except images.Unreadable as e:
        raise ValueError(f"{path}: not a readable PNG ({e.error or e.detail})") from None
    except images.ImageError as e:
        raise ValueError(f"{path}: not a readable PNG ({e})") from None
    return d.pixels, d.channels, d.alpha


def write_image(path: str | Path, image: Float[np.ndarray, "H W 3"]) -> Path:
    """Write ``image`` to ``path``: ``.npy`` keeps the float values, anything else is a PNG."""
    path = Path(path)
    img = np.asarray(image, dtype=np.float64)
    if path.suffix.lower() == ".npy":
        buf = io.BytesIO()
        np.save(buf, img)
        atomic_write_bytes(path, buf.getvalue())
    else:
        atomic_write_bytes(path, encode_png16(img))
    return path
