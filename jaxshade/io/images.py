"""Image files, read and written: the one reader (bump tables, fit targets,
``patterns.from_image``) and the one writer (renders, previews).

Files are told apart by their first bytes, not their names: PNG (read with pypng, 8- or
16-bit: Pillow, behind scikit-image and imageio, reads 16-bit RGB as 8-bit), ``.npy`` (float
arrays, memory-mapped), and for bump tables any other format scikit-image reads.

The rules, the same for every caller (``docs/images.md``):

* **Values.** Integer samples are scaled to [0, 1] by their type's maximum (``v / 255``,
  ``v / 65535``; a PNG by its bit depth); a bool image is 0 / 1; a float image other than
  ``.npy`` must already lie in [0, 1]. ``.npy`` floats are read as they are (unclipped).
  Row 0 is the top row of the image.
* **Size first.** The width and height are read from the header and handed to the caller's
  ``check_size`` before any pixel is decoded, so a small file claiming a huge image (a
  decompression bomb) is refused cheaply.
* **Alpha.** An alpha channel is dropped when it is fully opaque (every sample at the maximum)
  and refused otherwise: the image model has no transparency, and a bump table needs a height
  at every pixel.
* **RGB.** Where one value per pixel is wanted (a bump table), a gray image is used as is and
  an RGB image only when its three channels are equal; a colour image is refused, never
  converted with luminance weights. Where RGB is wanted (a target), a gray image is copied to
  the three channels.

Every problem raises :class:`ImageError` (a ``ValueError``) whose text is the reason without
the file's name, phrased to follow it (``"has an alpha channel ..."``); callers prefix the name
and raise their own error tier (``SceneError`` for tables, ``InputError`` for targets).

Writing: a render is stored as a 16-bit linear PNG (clipped to [0, 1]) or as ``.npy`` (float,
unclipped); values are linear (no gamma), and a PNG target is read back the same way. Writes
are atomic (:mod:`jaxshade.io.atomic`). PNG goes through ``pypng`` both ways: Pillow
(behind scikit-image and imageio) has no 16-bit RGB mode and silently reads such files as 8-bit,
which would cost a fit two decimal digits. """

from __future__ import annotations

import dataclasses
import io
import os
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .atomic import atomic_write_bytes

if TYPE_CHECKING:  # annotations only: strings, never evaluated (__future__)
    from jaxtyping import Float

__all__ = [
    "ImageError",
    "Unreadable",
    "Decoded",
    "file_kind",
    "read_png",
    "read_npy",
    "read_other",
    "opaque",
    "as_gray",
    "as_rgb",
    "read_gray",
    "encode_png16",
    "write_preview",
    "write_image",
]

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
NPY_MAGIC = b"\x93NUMPY"

MAX_TABLE_PIXELS = 1 << 24  # a table image of more pixels is refused (from a PNG's header)

SizeCheck = Callable[[int, int], None]  # (width, height) from the header; raises to refuse


class ImageError(ValueError):
    """A file that is not a usable image; the text is the reason, without the file's name."""


class Unreadable(ImageError):
    """The decoder failed (truncated, corrupt, not an image).

    ``detail``: ``"Type: first line of the message"`` (or a plain reason); ``error``: the
    decoder's exception, if any.
    """

    def __init__(self, detail: str, error: BaseException | None = None):
        self.detail, self.error = detail, error
        super().__init__(f"is unreadable: {detail}")

    @classmethod
    def of(cls, e: BaseException) -> Unreadable:
        lines = str(e).strip().splitlines()
        first = lines[0][:120] if lines else ""
        name = type(e).__name__
        return cls(first if first.startswith(f"{name}: ") else f"{name}: {first}", e)


@dataclasses.dataclass(frozen=True)
class Decoded:
    """Decoded pixels: ``pixels`` (H, W, C) float64 in [0, 1], C in 1..4; ``alpha``: the last
    channel is alpha."""

    pixels: Float[np.ndarray, "H W C"]
    alpha: bool

    @property
    def channels(self) -> int:
        return int(self.pixels.shape[2])


def file_kind(path: str | os.PathLike) -> str:
    """``"png"``, ``"npy"`` or ``"other"`` from the first bytes (raises OSError if unreadable)."""
    with open(path, "rb") as f:
        head = f.read(8)
    if head.startswith(PNG_MAGIC):
        return "png"
    if head.startswith(NPY_MAGIC):
        return "npy"
    return "other"


def read_png(path: str | os.PathLike, check_size: SizeCheck | None = None) -> Decoded:
    """A PNG of any colour type and bit depth (palette and tRNS expanded), scaled to [0, 1]."""
    import png  # pypng

    try:
        reader = png.Reader(filename=os.fspath(path))
        reader.preamble()  # the header chunks only: width, height, channels, bit depth
    except Exception as e:  # noqa: BLE001 -- any decoder failure is a bad input file
        raise Unreadable.of(e) from None
    if check_size is not None:
        check_size(reader.width, reader.height)
    try:
        width, height, rows, info = reader.asDirect()
        data = np.vstack([np.asarray(row, dtype=np.float64) for row in rows])
    except Exception as e:  # noqa: BLE001
        raise Unreadable.of(e) from None
    planes = int(info["planes"])
    if data.shape[0] != height:  # a valid stream that ends early
        raise Unreadable(f"the image data holds {data.shape[0]} of {height} rows")
    if data.shape != (height, width * planes):
        raise ImageError(f"has an unsupported layout ({planes} channels)")
    scale = float(2 ** int(info["bitdepth"]) - 1)
    return Decoded(data.reshape(height, width, planes) / scale, bool(info.get("alpha", False)))


def read_npy(
    path: str | os.PathLike, check_shape: Callable[[tuple[int, ...]], None] | None = None
) -> Float[np.ndarray, "..."]:
    """A float ``.npy`` array as float64, unclipped; ``check_shape`` sees the header's shape
    before any data is read (memory-mapped)."""
    try:
        img = np.load(path, mmap_mode="r", allow_pickle=False)
    except Exception as e:  # noqa: BLE001 -- a corrupt or object array is a bad input file
        raise Unreadable.of(e) from None
    if not isinstance(img, np.ndarray) or not np.issubdtype(img.dtype, np.floating):
        raise ImageError(f"must hold a float array, got dtype {img.dtype}")
    if check_shape is not None:
        check_shape(tuple(int(s) for s in img.shape))
    try:
        return np.array(img, dtype=np.float64)
    except Exception as e:  # noqa: BLE001 -- a file shorter than its header says
        raise Unreadable.of(e) from None


def read_other(path: str | os.PathLike) -> Decoded:
    """Any image scikit-image reads (not PNG: :func:`read_png` keeps 16 bits), scaled to [0, 1]."""
    from skimage import io as skio  # lazy: importing scikit-image costs ~0.3 s

    try:
        with warnings.catch_warnings():  # imageio warns while probing plugins for a bad file
            warnings.simplefilter("ignore", DeprecationWarning)
            raw = np.asarray(skio.imread(os.fspath(path)))
    except Exception as e:  # noqa: BLE001 -- any decoder failure is a bad input file
        raise Unreadable.of(e) from None
    img = _scaled(raw)
    if img.ndim == 2:
        img = img[:, :, None]
    if img.ndim != 3 or img.shape[2] > 4:
        raise ImageError(f"is not a gray, gray+alpha, RGB or RGBA image (shape {raw.shape})")
    return Decoded(img, img.shape[2] in (2, 4))


def _scaled(raw: np.ndarray) -> np.ndarray:
    """Samples as float64 in [0, 1]: integers by their type's maximum, bool as 0 / 1."""
    if np.issubdtype(raw.dtype, np.bool_):
        return raw.astype(np.float64)
    if np.issubdtype(raw.dtype, np.integer):
        if np.issubdtype(raw.dtype, np.signedinteger) and raw.size and raw.min() < 0:
            raise ImageError(f"has negative pixel values ({raw.dtype})")
        return raw.astype(np.float64) / float(np.iinfo(raw.dtype).max)
    if np.issubdtype(raw.dtype, np.floating):
        img = raw.astype(np.float64)
        if not np.all(np.isfinite(img)) or (img.size and (img.min() < 0 or img.max() > 1)):
            raise ImageError("is a floating-point image with values outside [0, 1]")
        return img
    raise ImageError(f"has an unsupported pixel type {raw.dtype}")


def opaque(d: Decoded) -> Float[np.ndarray, "H W C"]:
    """The alpha rule: the pixels without their alpha channel if it is fully opaque."""
    if not d.alpha:
        return d.pixels
    if not np.all(d.pixels[..., -1] == 1.0):
        raise ImageError(
            f"has an alpha channel that is not fully opaque ({d.channels} channels): images "
            "have no transparency here (flatten it first)"
        )
    return d.pixels[..., :-1]


def as_gray(pixels: Float[np.ndarray, "H W C"]) -> Float[np.ndarray, "H W"]:
    """The RGB rule for one value per pixel: gray as is, RGB only with equal channels."""
    if pixels.shape[2] == 3 and (pixels == pixels[..., :1]).all():
        pixels = pixels[..., :1]
    if pixels.shape[2] != 1:
        raise ImageError(
            f"is not grayscale ({pixels.shape[2]} channels that differ): a bump table is one "
            "height per pixel"
        )
    return pixels[..., 0]


def as_rgb(pixels: Float[np.ndarray, "H W C"]) -> Float[np.ndarray, "H W 3"]:
    """Three channels: gray copied to R, G, B; RGB as is."""
    if pixels.shape[2] == 1:
        return np.repeat(pixels, 3, axis=2)
    if pixels.shape[2] != 3:
        raise ImageError(f"has an unsupported layout ({pixels.shape[2]} channels)")
    return pixels


def read_gray(
    path: str | os.PathLike, max_pixels: int = MAX_TABLE_PIXELS
) -> Float[np.ndarray, "H W"]:
    """A gray image (a bump table) as (H, W) float64 in [0, 1], from PNG or any other format.

    Args:
        path: the file.
        max_pixels: a PNG whose header claims more pixels is refused before decoding (other
            formats after decoding).

    Raises:
        ImageError: unreadable file, too many pixels, a non-opaque alpha, colour.
    """

    def check_size(width: int, height: int) -> None:
        if width * height > max_pixels:
            raise ImageError(f"is {width}x{height} pixels (more than {max_pixels})")

    if file_kind(path) == "png":
        d = read_png(path, check_size)
    else:
        d = read_other(path)
        check_size(d.pixels.shape[1], d.pixels.shape[0])
    return as_gray(opaque(d))


# ------------------------------------------------------------------------------- writing


def encode_png16(image: Float[np.ndarray, "H W 3"]) -> bytes:
    """16-bit RGB PNG bytes of a linear image in [0, 1] (values outside are clipped)."""
    img = np.asarray(image, dtype=np.float64)
    if img.ndim != 3 or img.shape[2] != 3:
        raise ValueError(f"encode_png16: image must have shape (H, W, 3), got {img.shape}")
    import png  # pypng

    h, w, _ = img.shape
    data = np.round(np.clip(np.nan_to_num(img, nan=0.0), 0.0, 1.0) * 65535.0).astype(np.uint16)
    buf = io.BytesIO()
    png.Writer(width=w, height=h, greyscale=False, bitdepth=16).write(buf, data.reshape(h, w * 3))
    return buf.getvalue()


def write_preview(path: str | Path, image: Float[np.ndarray, "H W 3"], gamma: float = 2.2) -> Path:
    """An 8-bit PNG for looking at (values^(1/gamma)); not for reading back as data."""
    import png  # pypng

    img = np.clip(np.nan_to_num(np.asarray(image, dtype=np.float64)), 0.0, 1.0) ** (1.0 / gamma)
    h, w, _ = img.shape
    data = np.round(img * 255.0).astype(np.uint8).reshape(h, w * 3)
    buf = io.BytesIO()
    png.Writer(width=w, height=h, greyscale=False, bitdepth=8).write(buf, data)
    atomic_write_bytes(path, buf.getvalue())
    return Path(path)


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
