"""Bump-table generators (Blinn section 3): grid, bricks, rivets, embossed letters, images.

Every generator returns one period of F as a float64 numpy array in [0, 1] (1 = high, raised),
indexed ``table[r, c]`` = F at (u, v) = (c / w, r / h) (``docs/conventions.md``). Lengths are
fractions of the period, so ``size`` only changes the resolution of the same pattern. Entries
are point samples at the table positions (c / size, r / size); patterns that are meant to tile
(grid, bricks, rivets, letters with their margin) are seamless under the periodic lookup of
:func:`jaxshade.rendering.bump.lookup`.

:func:`from_spec` is the entry point the scene loader uses for
``{"pattern": "grid" | "bricks" | "rivets" | "letters", ...parameters}``.
"""

from __future__ import annotations

import inspect
import math
import numbers
from importlib import resources
from typing import TYPE_CHECKING

import numpy as np

from ..io import images

if TYPE_CHECKING:  # annotations only: strings, never evaluated (__future__)
    from jaxtyping import Float

__all__ = ["grid", "bricks", "rivets", "letters", "from_image", "from_spec", "FONT_5X7"]


# ---------------------------------------------------------------------------- argument checks
def _size(size, where: str) -> int:
    if isinstance(size, bool) or not isinstance(size, numbers.Integral) or size < 2:
        raise ValueError(f"{where}: size must be an integer >= 2, got {size!r}")
    return int(size)


def _fraction(value, name: str, where: str, *, lo: float, hi: float, lo_open=True) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value):
        raise ValueError(f"{where}: {name} must be a finite number, got {value!r}")
    value = float(value)
    if (value <= lo if lo_open else value < lo) or value > hi:
        left = "(" if lo_open else "["
        raise ValueError(f"{where}: {name} must be in {left}{lo}, {hi}], got {value!r}")
    return value


def _count(value, name: str, where: str) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 1:
        raise ValueError(f"{where}: {name} must be an integer >= 1, got {value!r}")
    return int(value)


def _periodic_distance(x: np.ndarray, period: float) -> np.ndarray:
    """Distance from x to the nearest multiple of ``period``."""
    r = np.mod(x, period)
    return np.minimum(r, period - r)


def _positions(size: int) -> np.ndarray:
    """Table positions c / size of the samples, in [0, 1)."""
    return np.arange(size) / size


# ---------------------------------------------------------------------------- patterns
def grid(size: int = 64, line_width: float = 0.125, cells: int = 1) -> Float[np.ndarray, "s s"]:
    """Blinn's "gridwork of high and low values" (figure 5): raised lines on a low ground.

    Lines of width ``line_width`` (fraction of the period) are centred on u, v = k / cells,
    so they straddle the seam and the tiling is seamless; F = 1 on a line, 0 elsewhere.
    """
    where = f"grid(size={size!r}, line_width={line_width!r}, cells={cells!r})"
    size = _size(size, where)
    cells = _count(cells, "cells", where)
    line_width = _fraction(line_width, "line_width", where, lo=0.0, hi=1.0 / cells)
    p = _positions(size)
    on = _periodic_distance(p, 1.0 / cells) < line_width / 2
    return (on[None, :] | on[:, None]).astype(np.float64)


def bricks(size: int = 64, rows: int = 4, bricks_per_row: int = 2, mortar: float = 0.04,
           bevel: float = 0.04) -> Float[np.ndarray, "s s"]:  # fmt: skip
    """A brick wall: raised bricks (F = 1) in running bond, low mortar joints (F = 0).

    ``rows`` courses per period (even, so that the half-brick offset of alternate courses wraps
    seamlessly), ``bricks_per_row`` bricks per course; ``mortar`` is the joint width and
    ``bevel`` the width of the linear ramp from joint to brick face (0 for sharp edges), both
    fractions of the period.
    """
    where = (
        f"bricks(size={size!r}, rows={rows!r}, bricks_per_row={bricks_per_row!r}, "
        f"mortar={mortar!r}, bevel={bevel!r})"
    )
    size = _size(size, where)
    rows = _count(rows, "rows", where)
    if rows % 2:
        raise ValueError(f"{where}: rows must be even so the running bond tiles, got {rows}")
    bricks_per_row = _count(bricks_per_row, "bricks_per_row", where)
    course, length = 1.0 / rows, 1.0 / bricks_per_row
    mortar = _fraction(mortar, "mortar", where, lo=0.0, hi=min(course, length) / 2)
    bevel = _fraction(bevel, "bevel", where, lo=0.0, hi=min(course, length) / 2, lo_open=False)
    p = _positions(size)
    y, x = p[:, None], p[None, :]
    row = np.floor(y / course).astype(np.int64) % rows
    # horizontal joints at multiples of the course height, vertical joints shifted by half a
    # brick on odd courses
    dist_h = _periodic_distance(y, course)
    dist_v = _periodic_distance(x - (row % 2) * length / 2, length)
    dist = np.minimum(np.broadcast_to(dist_h, (size, size)), dist_v) - mortar / 2
    if bevel == 0:
        return (dist > 0).astype(np.float64)
    return np.clip(dist / bevel, 0.0, 1.0)


def rivets(size: int = 64, radius: float = 0.4) -> Float[np.ndarray, "s s"]:
    """Blinn's rivet (figure 7): the Z-buffer of a sphere, one per period.

    The depth buffer of a sphere of radius ``radius`` (fraction of the period) centred on the
    middle of the table, seen orthographically along its axis, holds the hemisphere's height
    sqrt(radius² − ρ²) over the ground; it is divided by ``radius`` so the top is 1. Outside the
    disc the buffer keeps its background depth 0. ``radius`` ≤ 0.5 keeps the edges at 0 (seamless).
    """
    where = f"rivets(size={size!r}, radius={radius!r})"
    size = _size(size, where)
    radius = _fraction(radius, "radius", where, lo=0.0, hi=0.5)
    p = _positions(size) - 0.5
    # a z-buffer: each sample keeps the nearest surface along its ray, here the ground (0) or the
    # sphere's front (ray-sphere intersection), whichever is higher
    rho2 = p[:, None] ** 2 + p[None, :] ** 2
    zbuf = np.zeros((size, size))
    hit = rho2 < radius**2
    zbuf[hit] = np.sqrt(radius**2 - rho2[hit])
    return zbuf / radius


# ---------------------------------------------------------------------------- 5x7 font
def _glyphs(text: str) -> dict[str, tuple[str, ...]]:
    out = {}
    for block in text.strip().split("\n\n"):
        lines = block.strip().split("\n")
        out[lines[0].strip()[0] if lines[0].strip() != "space" else " "] = tuple(
            ln.strip() for ln in lines[1:]
        )
    return out


# The glyphs are data, in ``font_5x7.txt`` beside this module (read once, at import): each glyph
# is its character on the first line ("space" for " "), then 7 rows of 5 cells ('#' = raised),
# glyphs separated by a blank line.
FONT_5X7: dict[str, tuple[str, ...]] = _glyphs(
    resources.files(__package__).joinpath("font_5x7.txt").read_text(encoding="utf-8")
)


def _text_bitmap(text: str, where: str) -> np.ndarray:
    """The 7-row bitmap of ``text``: 5 columns per glyph, 1 blank column between glyphs."""
    columns = []
    for i, ch in enumerate(text.upper()):
        if ch not in FONT_5X7:
            raise ValueError(
                f"{where}: character {ch!r} is not in the built-in 5x7 font "
                "(A-Z, 0-9, space, '-', '.')"
            )
        if i:
            columns.append(np.zeros((7, 1)))
        columns.append(np.array([[c == "#" for c in row] for row in FONT_5X7[ch]], float))
    return np.concatenate(columns, axis=1)


def letters(text: str = "JAX", size: int = 64, margin: int = 1) -> Float[np.ndarray, "s s"]:
    """Embossed letters from a bit-map character set (Blinn figure 6).

    ``text`` (A–Z, 0–9, space, '-', '.'; lower case is upper-cased) is drawn with the built-in
    5×7 font, scaled up by the largest integer factor (nearest neighbour, crisp cells like a
    raster display's character generator) that leaves ``margin`` blank table cells on every
    side, and centred in a size×size table: F = 1 on the strokes, 0 elsewhere. The blank margin
    keeps the tiling seamless.
    """
    where = f"letters(text={text!r}, size={size!r}, margin={margin!r})"
    if not isinstance(text, str) or not text:
        raise ValueError(f"{where}: text must be a non-empty string")
    size = _size(size, where)
    if isinstance(margin, bool) or not isinstance(margin, numbers.Integral) or margin < 0:
        raise ValueError(f"{where}: margin must be an integer >= 0, got {margin!r}")
    bitmap = _text_bitmap(text, where)
    rows, cols = bitmap.shape
    factor = min((size - 2 * margin) // rows, (size - 2 * margin) // cols)
    if factor < 1:
        raise ValueError(
            f"{where}: the text needs a table of at least {max(rows, cols) + 2 * margin} cells"
        )
    big = np.kron(bitmap, np.ones((factor, factor)))
    table = np.zeros((size, size))
    r0 = (size - big.shape[0]) // 2
    c0 = (size - big.shape[1]) // 2
    table[r0 : r0 + big.shape[0], c0 : c0 + big.shape[1]] = big
    return table


# ---------------------------------------------------------------------------- images
def from_image(path) -> Float[np.ndarray, "h w"]:
    """A hand-painted table (Blinn figure 8) from an image file, read by
    :func:`jaxshade.io.images.read_gray` with the same rules as a scene's table image.

    Row 0 is the top of the image; white = high F. PNG is read with its full bit depth
    (8-bit: /255, 16-bit: /65535), other formats through scikit-image (integer images scaled
    by their type's maximum, float images must already lie in [0, 1]). An RGB image must have
    equal channels (a colour image is refused: convert it to gray yourself, with the weights
    you mean); an alpha channel is dropped when it is fully opaque and refused otherwise,
    since a transparent region has no height. The table must be at least 2×2 and at most
    ``images.MAX_TABLE_PIXELS`` entries (a PNG's size is checked from its header).
    """
    where = f"from_image({str(path)!r})"
    try:
        img = images.read_gray(path)
    except images.Unreadable as e:
        raise ValueError(f"{where}: cannot read image: {e.detail}") from None
    except OSError as e:  # missing file, a folder, no permission
        raise ValueError(f"{where}: cannot read image: {e}") from None
    except images.ImageError as e:
        raise ValueError(f"{where}: the image {e}") from None
    if img.shape[0] < 2 or img.shape[1] < 2:
        raise ValueError(f"{where}: a bump table must be at least 2x2, got {img.shape}")
    return img


# ---------------------------------------------------------------------------- spec
PATTERNS = {"grid": grid, "bricks": bricks, "rivets": rivets, "letters": letters}


def from_spec(spec: dict) -> Float[np.ndarray, "s s"]:
    """The table for ``{"pattern": name, ...parameters}`` (scene-format ``bump.table``).

    ``name`` is one of ``grid``, ``bricks``, ``rivets``, ``letters``; the other keys are the
    keyword arguments of that generator. Raises ValueError naming the bad key or value.
    """
    if not isinstance(spec, dict):
        raise ValueError(f"pattern spec must be an object, got {type(spec).__name__}")
    if "pattern" not in spec:
        raise ValueError(f"pattern spec needs a 'pattern' key, got keys {sorted(spec)}")
    name = spec["pattern"]
    if not isinstance(name, str) or name not in PATTERNS:
        raise ValueError(f"unknown pattern {name!r}; expected one of {sorted(PATTERNS)}")
    make = PATTERNS[name]
    params = {k: v for k, v in spec.items() if k != "pattern"}
    allowed = list(inspect.signature(make).parameters)
    unknown = sorted(set(params) - set(allowed))
    if unknown:
        raise ValueError(f"unknown parameter(s) {unknown} for pattern {name!r}; allowed: {allowed}")
    return make(**params)
