"""Tests for jaxshade.fitting.targets.read_target: PNG (8/16-bit, gray/RGB) and .npy target images.

Expected values come from the integer samples written here (v / 255, v / 65535), never from
the reader itself.
"""

from __future__ import annotations

import numpy as np
import png
import pytest

from jaxshade.cli.common import InputError
from jaxshade.fitting.targets import read_target

RNG = np.random.default_rng(7)


def write_png(path, samples: np.ndarray, mode: str, bitdepth: int) -> None:
    """Write integer ``samples`` (H, W[, C]) with pypng in ``mode`` ('L', 'RGB', 'RGBA', 'LA')."""
    h, w = samples.shape[:2]
    rows = samples.reshape(h, -1)
    writer = png.Writer(
        w, h, greyscale=mode in ("L", "LA"), alpha=mode in ("RGBA", "LA"), bitdepth=bitdepth
    )
    with open(path, "wb") as f:
        writer.write(f, rows.tolist())


def test_png16_rgb_is_scaled_exactly(tmp_path):
    v = RNG.integers(0, 65536, (5, 7, 3), dtype=np.uint16)
    write_png(tmp_path / "t.png", v, "RGB", 16)
    img = read_target(tmp_path / "t.png", (7, 5))
    assert img.shape == (5, 7, 3) and img.dtype == np.float64
    np.testing.assert_array_equal(img, v / 65535.0)


def test_png8_gray_is_copied_to_three_channels(tmp_path):
    v = RNG.integers(0, 256, (4, 6), dtype=np.uint8)
    write_png(tmp_path / "g.png", v, "L", 8)
    img = read_target(tmp_path / "g.png")
    assert img.shape == (4, 6, 3)
    for ch in range(3):
        np.testing.assert_array_equal(img[..., ch], v / 255.0)


def test_png16_gray(tmp_path):
    v = np.array([[0, 65535], [1, 30000]], dtype=np.uint16)
    write_png(tmp_path / "g16.png", v, "L", 16)
    np.testing.assert_array_equal(read_target(tmp_path / "g16.png")[..., 2], v / 65535.0)


@pytest.mark.parametrize("mode,channels", [("RGBA", 4), ("LA", 2)])
def test_alpha_channel_is_refused(tmp_path, mode, channels):
    v = RNG.integers(0, 256, (3, 3, channels), dtype=np.uint8)
    path = tmp_path / "alpha.png"
    write_png(path, v, mode, 8)
    with pytest.raises(InputError, match="alpha") as e:
        read_target(path)
    assert str(path) in str(e.value)


def test_npy_float_is_read_unclipped(tmp_path):
    a = RNG.normal(size=(3, 4, 3)) * 2.0  # values outside [0, 1] survive
    np.save(tmp_path / "t.npy", a)
    np.testing.assert_array_equal(read_target(tmp_path / "t.npy", (4, 3)), a)


def test_format_is_told_by_content_not_name(tmp_path):
    a = RNG.random((2, 2, 3))
    np.save(tmp_path / "t.npy", a)
    (tmp_path / "t.npy").rename(tmp_path / "t.png")  # an .npy with a misleading name
    np.testing.assert_array_equal(read_target(tmp_path / "t.png"), a)


@pytest.mark.parametrize(
    "array,match",
    [
        (np.zeros((3, 4, 3), np.int32), "float"),
        (np.zeros((3, 4), np.float64), "shape"),
        (np.zeros((3, 4, 4), np.float64), "shape"),
    ],
)
def test_bad_npy_contents(tmp_path, array, match):
    np.save(tmp_path / "bad.npy", array)
    with pytest.raises(InputError, match=match):
        read_target(tmp_path / "bad.npy")


def test_non_finite_values(tmp_path):
    a = np.zeros((2, 2, 3))
    a[1, 0, 2] = np.nan
    np.save(tmp_path / "nan.npy", a)
    with pytest.raises(InputError, match="1 non-finite"):
        read_target(tmp_path / "nan.npy")


def test_wrong_size_names_both_sizes(tmp_path):
    np.save(tmp_path / "t.npy", np.zeros((24, 32, 3)))
    with pytest.raises(InputError) as e:
        read_target(tmp_path / "t.npy", (48, 40))
    msg = str(e.value)
    assert "32x24" in msg and "48x40" in msg and "t.npy" in msg


def test_unreadable_and_garbage_files(tmp_path):
    with pytest.raises(InputError, match="cannot read"):
        read_target(tmp_path / "missing.png")
    (tmp_path / "junk.png").write_bytes(b"not an image at all")
    with pytest.raises(InputError, match="not a PNG or .npy"):
        read_target(tmp_path / "junk.png")
    # a PNG signature followed by garbage: the decoder's failure becomes an InputError
    (tmp_path / "trunc.png").write_bytes(b"\x89PNG\r\n\x1a\n" + b"\x00" * 20)
    with pytest.raises(InputError, match="unreadable PNG"):
        read_target(tmp_path / "trunc.png")
