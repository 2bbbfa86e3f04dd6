"""Bump-table generators: shapes, ranges, seamless tiling, the rivet's sphere, letters, images."""

import numpy as np
import png
import pytest
import skimage.io

from jaxshade.scene import patterns

GENERATORS = (
    ("grid", dict(size=64, line_width=0.1, cells=2)),
    ("bricks", dict(size=64, rows=4, bricks_per_row=2)),
    ("rivets", dict(size=48, radius=0.45)),
    ("letters", dict(text="JAX", size=40)),
)


@pytest.mark.parametrize("name, params", GENERATORS)
def test_shape_range_dtype(name, params):
    t = patterns.from_spec({"pattern": name, **params})
    assert t.shape == (params["size"], params["size"])
    assert t.dtype == np.float64
    assert t.min() >= 0 and t.max() <= 1
    assert t.min() == 0 and t.max() == 1  # uses the full range: a real pattern, not flat
    np.testing.assert_array_equal(t, getattr(patterns, name)(**params))


@pytest.mark.parametrize("name, params", GENERATORS)
def test_seam_is_no_rougher_than_the_interior(name, params):
    """Tiled periodically, the jump across the wrap is no bigger than a jump inside the table."""
    t = patterns.from_spec({"pattern": name, **params})
    for axis in (0, 1):
        inside = np.abs(np.diff(t, axis=axis)).max()
        seam = np.abs(np.take(t, 0, axis=axis) - np.take(t, -1, axis=axis)).max()
        assert seam <= inside


def test_grid_translational_symmetry_and_lines():
    t = patterns.grid(size=64, line_width=0.1, cells=4)
    # one grid cell is 16 table cells: shifting by it must give the same table (seamless wrap)
    for axis in (0, 1):
        np.testing.assert_array_equal(np.roll(t, 16, axis=axis), t)
    # lines of width 0.1 period = 6.4 cells centred on 0: samples |c| <= 3 are on the line
    np.testing.assert_array_equal(t[8, :8], [1, 1, 1, 1, 0, 0, 0, 0])
    np.testing.assert_array_equal(t[8, -4:], [0, 1, 1, 1])
    np.testing.assert_array_equal(t[:, 0], 1)


def test_bricks_running_bond_symmetry():
    t = patterns.bricks(size=64, rows=4, bricks_per_row=2, mortar=0.04, bevel=0.03)
    # course = 16 cells, brick = 32 cells: shifting one course and half a brick maps the wall on
    # itself, and so does a full brick along u; this holds across the seam only if it tiles
    np.testing.assert_array_equal(np.roll(np.roll(t, 16, axis=0), 16, axis=1), t)
    np.testing.assert_array_equal(np.roll(t, 32, axis=1), t)
    assert np.all(t[0] == 0)  # a mortar joint straddles the seam
    assert t[8, 8] == 1  # the face of a brick
    with pytest.raises(ValueError, match="even"):
        patterns.bricks(rows=3)
    sharp = patterns.bricks(size=32, bevel=0)
    assert set(np.unique(sharp)) == {0.0, 1.0}


@pytest.mark.parametrize("size, radius", ((64, 0.4), (33, 0.5), (20, 0.17)))
def test_rivet_is_the_depth_of_a_sphere(size, radius):
    t = patterns.rivets(size=size, radius=radius)
    # the hemisphere of radius R over the table centre (0.5, 0.5), height normalised by R
    for r, c in [(size // 2, size // 2), (size // 2, size // 2 + 3), (size // 3, size // 2 - 2)]:
        rho = np.hypot(r / size - 0.5, c / size - 0.5)
        want = np.sqrt(max(radius**2 - rho**2, 0.0)) / radius
        assert t[r, c] == pytest.approx(want, abs=1e-14)
    # every sample on a sphere: (x − cx)² + (y − cy)² + (R·F)² = R² inside the disc
    y, x = np.mgrid[0:size, 0:size] / size
    inside = t > 0
    lhs = (x - 0.5) ** 2 + (y - 0.5) ** 2 + (radius * t) ** 2
    np.testing.assert_allclose(lhs[inside], radius**2, rtol=1e-12)
    assert np.all((x - 0.5) ** 2 + (y - 0.5) ** 2 >= radius**2 - 1e-15, where=~inside)
    # symmetric about the centre: r -> size − r (size even: centre is a sample)
    if size % 2 == 0:
        np.testing.assert_allclose(t[1:, :], t[1:, :][::-1, :], atol=1e-15)


def test_font_is_complete_and_distinct():
    chars = set("ABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789")
    assert chars <= set(patterns.FONT_5X7)
    bitmaps = {}
    for ch, rows in patterns.FONT_5X7.items():
        assert len(rows) == 7 and all(len(r) == 5 and set(r) <= {".", "#"} for r in rows), ch
        bitmaps.setdefault(rows, []).append(ch)
    assert all(len(v) == 1 for v in bitmaps.values()), "two glyphs share a bitmap"


def test_letters_render_the_font():
    t = patterns.letters("I", size=16, margin=1)
    # 5x7 glyph scaled by min(14 // 7, 14 // 5) = 2, centred: rows 1..14, columns 3..12
    glyph = np.array([[c == "#" for c in row] for row in patterns.FONT_5X7["I"]], float)
    np.testing.assert_array_equal(t[1:15, 3:13], np.kron(glyph, np.ones((2, 2))))
    assert t.sum() == glyph.sum() * 4
    assert np.all(t[0] == 0) and np.all(t[:, 0] == 0) and np.all(t[-1] == 0)


def test_letters_differ_for_different_text():
    a = patterns.letters("JAX", size=64)
    b = patterns.letters("JAY", size=64)
    c = patterns.letters("jax", size=64)
    assert not np.array_equal(a, b)
    np.testing.assert_array_equal(a, c)  # lower case is upper-cased
    with pytest.raises(ValueError, match="'~'"):
        patterns.letters("A~B")
    with pytest.raises(ValueError, match="at least"):
        patterns.letters("TOO LONG FOR THIS", size=16)
    with pytest.raises(ValueError, match="non-empty"):
        patterns.letters("")


# ---------------------------------------------------------------------------- images
def test_from_image_8_and_16_bit_and_rgb(tmp_path):
    rng = np.random.default_rng(0)
    g8 = rng.integers(0, 256, (5, 7), dtype=np.uint8)
    skimage.io.imsave(tmp_path / "g8.png", g8, check_contrast=False)
    np.testing.assert_allclose(patterns.from_image(tmp_path / "g8.png"), g8 / 255.0)
    g16 = rng.integers(0, 65536, (4, 3), dtype=np.uint16)
    skimage.io.imsave(tmp_path / "g16.png", g16, check_contrast=False)
    np.testing.assert_allclose(patterns.from_image(tmp_path / "g16.png"), g16 / 65535.0)
    # one RGB rule with scene tables (docs/images.md): equal channels are gray, colour is refused
    gray_rgb = np.repeat(g8[:, :, None], 3, axis=2)
    skimage.io.imsave(tmp_path / "gray_rgb.png", gray_rgb, check_contrast=False)
    np.testing.assert_array_equal(patterns.from_image(tmp_path / "gray_rgb.png"), g8 / 255.0)
    rgb = rng.integers(0, 256, (6, 4, 3), dtype=np.uint8)
    skimage.io.imsave(tmp_path / "rgb.png", rgb, check_contrast=False)
    with pytest.raises(ValueError, match="rgb.png.*not grayscale"):
        patterns.from_image(tmp_path / "rgb.png")
    # 16-bit RGB keeps its 16 bits (pypng; Pillow would read it as 8-bit)
    g16_rgb = np.repeat(g16[:, :, None], 3, axis=2).reshape(g16.shape[0], -1)
    with open(tmp_path / "g16_rgb.png", "wb") as f:
        png.Writer(g16.shape[1], g16.shape[0], greyscale=False, bitdepth=16).write(f, g16_rgb)
    np.testing.assert_array_equal(patterns.from_image(tmp_path / "g16_rgb.png"), g16 / 65535.0)
    # row 0 of the table is the top row of the image
    assert patterns.from_image(tmp_path / "g8.png")[0, 0] == g8[0, 0] / 255.0


def test_from_image_alpha_and_errors(tmp_path):
    rgba = np.zeros((4, 4, 4), np.uint8)
    rgba[..., :3] = 200
    rgba[..., 3] = 255
    skimage.io.imsave(tmp_path / "opaque.png", rgba, check_contrast=False)
    np.testing.assert_allclose(patterns.from_image(tmp_path / "opaque.png"), 200 / 255.0)
    rgba[0, 0, 3] = 10
    skimage.io.imsave(tmp_path / "alpha.png", rgba, check_contrast=False)
    with pytest.raises(ValueError, match="alpha"):
        patterns.from_image(tmp_path / "alpha.png")
    with pytest.raises(ValueError, match="missing.png"):
        patterns.from_image(tmp_path / "missing.png")
    (tmp_path / "junk.png").write_bytes(b"not an image")
    with pytest.raises(ValueError, match="cannot read"):
        patterns.from_image(tmp_path / "junk.png")
    skimage.io.imsave(tmp_path / "tiny.png", np.zeros((1, 5), np.uint8), check_contrast=False)
    with pytest.raises(ValueError, match="2x2"):
        patterns.from_image(tmp_path / "tiny.png")


# ---------------------------------------------------------------------------- from_spec errors
@pytest.mark.parametrize(
    "spec, match",
    (
        ({"pattern": "stripes"}, "unknown pattern 'stripes'"),
        ({"size": 8}, "'pattern' key"),
        ({"pattern": "grid", "lines": 3}, r"unknown parameter.*'lines'"),
        ({"pattern": "grid", "size": 1}, "size"),
        ({"pattern": "grid", "size": 8.0}, "size"),
        ({"pattern": "grid", "size": True}, "size"),
        ({"pattern": "grid", "line_width": 0}, "line_width"),
        ({"pattern": "grid", "cells": 0}, "cells"),
        ({"pattern": "bricks", "rows": 2, "mortar": 0.6}, "mortar"),
        ({"pattern": "bricks", "bevel": -0.1}, "bevel"),
        ({"pattern": "rivets", "radius": 0.7}, "radius"),
        ({"pattern": "rivets", "radius": "big"}, "radius"),
        ({"pattern": "letters", "text": 5}, "text"),
        ({"pattern": 3}, "unknown pattern"),
    ),
)
def test_from_spec_errors(spec, match):
    with pytest.raises(ValueError, match=match):
        patterns.from_spec(spec)


def test_from_spec_rejects_non_dict():
    with pytest.raises(ValueError, match="object"):
        patterns.from_spec(["grid"])
