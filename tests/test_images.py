"""The one image reader (jaxshade/io/images.py, docs/images.md): one RGB rule and one alpha rule
for scene tables, targets and patterns.from_image.

Expected values come from the integer samples written here with pypng (v / 255, v / 65535).
"""

from __future__ import annotations

import zlib

import numpy as np
import png
import pytest

from jaxshade.errors import InputError, SceneError
from jaxshade.fitting.targets import read_target
from jaxshade.io import images
from jaxshade.scene import patterns
from jaxshade.scene.document import read_table

RNG = np.random.default_rng(5)
GRAY = RNG.integers(0, 256, (4, 6), dtype=np.uint8)


def write(path, samples: np.ndarray, mode: str, bitdepth: int = 8):
    h, w = samples.shape[:2]
    writer = png.Writer(w, h, greyscale=mode in ("L", "LA"), alpha=mode in ("LA", "RGBA"),
                        bitdepth=bitdepth)
    with open(path, "wb") as f:
        writer.write(f, samples.reshape(h, -1).tolist())
    return path


def _readers(path):
    """(name, call) for the three callers of the reader."""
    return (
        ("table", lambda: read_table(str(path))),
        ("from_image", lambda: patterns.from_image(path)),
        ("target", lambda: read_target(path)[..., 0]),
    )


def _with_alpha(rgb_or_gray: np.ndarray, alpha: int | np.ndarray) -> np.ndarray:
    a = np.broadcast_to(np.asarray(alpha, dtype=np.uint8), rgb_or_gray.shape[:2])
    base = rgb_or_gray if rgb_or_gray.ndim == 3 else rgb_or_gray[:, :, None]
    return np.concatenate([base, a[:, :, None]], axis=2)


@pytest.mark.parametrize("mode", ("LA", "RGBA"))
def test_fully_opaque_alpha_is_dropped_by_every_caller(tmp_path, mode):
    base = GRAY if mode == "LA" else np.repeat(GRAY[:, :, None], 3, axis=2)
    path = write(tmp_path / "opaque.png", _with_alpha(base, 255), mode)
    for name, read in _readers(path):
        np.testing.assert_array_equal(read(), GRAY / 255.0, err_msg=name)


@pytest.mark.parametrize("mode", ("LA", "RGBA"))
def test_any_transparency_is_refused_by_every_caller(tmp_path, mode):
    base = GRAY if mode == "LA" else np.repeat(GRAY[:, :, None], 3, axis=2)
    alpha = np.full(GRAY.shape, 255, np.uint8)
    alpha[2, 3] = 254  # one pixel not quite opaque
    path = write(tmp_path / "see-through.png", _with_alpha(base, alpha), mode)
    for name, read in _readers(path):
        with pytest.raises((SceneError, InputError, ValueError), match="not fully opaque") as e:
            read()
        assert "see-through.png" in str(e.value), name


def test_rgb_rule_for_tables_equal_channels_or_refused(tmp_path):
    equal = write(tmp_path / "equal.png", np.repeat(GRAY[:, :, None], 3, axis=2), "RGB")
    colour = np.repeat(GRAY[:, :, None], 3, axis=2)
    colour[0, 0, 1] ^= 1  # one sample off by one
    colour = write(tmp_path / "colour.png", colour, "RGB")
    np.testing.assert_array_equal(read_table(str(equal)), GRAY / 255.0)
    np.testing.assert_array_equal(patterns.from_image(equal), GRAY / 255.0)
    with pytest.raises(SceneError, match="'.*colour.png' is not grayscale"):
        read_table(str(colour))
    with pytest.raises(ValueError, match="colour.png.*not grayscale"):
        patterns.from_image(colour)
    # a target is RGB: the colour image is read as it is
    img = read_target(colour)
    assert img.shape == (4, 6, 3) and img[0, 0, 1] == (GRAY[0, 0] ^ 1) / 255.0


def test_16_bit_rgb_table_keeps_16_bits(tmp_path):
    v = RNG.integers(0, 65536, (3, 5), dtype=np.uint16)
    path = write(tmp_path / "t16.png", np.repeat(v[:, :, None], 3, axis=2), "RGB", 16)
    for name, read in _readers(path):
        np.testing.assert_array_equal(read(), v / 65535.0, err_msg=name)


def test_size_is_refused_from_the_header(tmp_path):
    """A header claiming 10^10 pixels over two rows of data: refused before decoding."""
    import struct

    def chunk(kind, data):
        return (struct.pack(">I", len(data)) + kind + data
                + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF))

    w = h = 100_000
    ihdr = struct.pack(">IIBBBBB", w, h, 8, 0, 0, 0, 0)
    idat = zlib.compress(b"\x00" * (w + 1) * 2, 9)
    path = tmp_path / "bomb.png"
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", idat)
                     + chunk(b"IEND", b""))
    with pytest.raises(images.ImageError, match=r"100000x100000 pixels \(more than 16777216\)"):
        images.read_gray(path)
    with pytest.raises(ValueError, match="100000x100000"):
        patterns.from_image(path)
    with pytest.raises(InputError, match="100000x100000"):
        read_target(path)


def test_a_png_that_ends_early_is_unreadable(tmp_path):
    """A valid zlib stream holding fewer rows than the header says."""
    path = write(tmp_path / "full.png", GRAY, "L")
    raw = path.read_bytes()
    import struct

    n = struct.unpack(">I", raw[33:37])[0]  # the IDAT chunk's length (after IHDR)
    short = zlib.compress(b"".join(b"\x00" + GRAY[i].tobytes() for i in range(2)))
    idat = struct.pack(">I", len(short)) + b"IDAT" + short
    idat += struct.pack(">I", zlib.crc32(b"IDAT" + short) & 0xFFFFFFFF)
    (tmp_path / "short.png").write_bytes(raw[:33] + idat + raw[33 + 12 + n:])
    with pytest.raises(images.Unreadable, match="2 of 4 rows"):
        images.read_png(tmp_path / "short.png")
