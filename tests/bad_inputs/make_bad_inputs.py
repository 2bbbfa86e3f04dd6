"""Regenerate the catalogue of malformed *non-scene* inputs of the command line.

    .venv/bin/python tests/bad_inputs/make_bad_inputs.py

Deterministic (no randomness without a fixed seed, PNGs written chunk by chunk with fixed
bytes). Writes small files only; the big or weird ones (a PNG decompression bomb, a scene of
10^6 vertices) are generated at test time by ``tests/test_bad_inputs.py`` with the builders
below. ``catalogue.json`` maps each file to ``{"kind", "fragment"}``: ``kind`` is ``target``
(given as TARGET to ``fit-light`` and ``fit-bump``) or ``bump`` (a scene whose bump table is a
bad image, given to every verb that loads a scene); ``fragment`` is what the one-line error
must contain besides the file's name, written by hand from the readers' documented rules
(``docs/images.md``, ``scene-format.md``), not copied from their output.
"""

from __future__ import annotations

import copy
import json
import struct
import zlib
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
WIDTH, HEIGHT = 16, 12  # the base scene's camera: not square, so a swapped size is caught

BASE = {
    "format": "jaxshade.scene/1",
    "name": "bad-inputs-base",
    "ambient": 0.1,
    "background": 0.0,
    "materials": {
        "floor": {"albedo": [0.8, 0.8, 0.8]},
        "bumpy": {
            "albedo": [0.7, 0.6, 0.5],
            "bump": {"table": [[0.0, 1.0], [1.0, 0.0]], "repeat": [2, 2], "scale": 0.05,
                     "mode": "blinn"},
        },
    },
    "objects": [
        {"name": "floor", "material": "floor",
         "polygons": [{"vertices": [[-2, -2, 0], [2, -2, 0], [2, 2, 0], [-2, 2, 0]]}]},
        {"name": "tile", "material": "bumpy",
         "polygons": [{"vertices": [[-0.5, -0.5, 1], [0.5, -0.5, 1], [0.5, 0.5, 1],
                                    [-0.5, 0.5, 1]],
                       "uv": [[0, 0], [1, 0], [1, 1], [0, 1]]}]},
    ],
    "lights": [
        {"type": "point", "position": [1, 1, 4], "intensity": 10},
        {"type": "directional", "direction": [0, 0, -1], "irradiance": 0.5},
    ],
    "camera": {"eye": [0, -6, 4], "target": [0, 0, 0.5], "up": [0, 0, 1], "fov_y_deg": 40,
               "width": WIDTH, "height": HEIGHT},
}


# ----------------------------------------------------------------------------- PNG by hand


def _chunk(kind: bytes, data: bytes) -> bytes:
    return (struct.pack(">I", len(data)) + kind + data
            + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF))


def png_bytes(width: int, height: int, bitdepth: int, colortype: int, idat: bytes) -> bytes:
    """A PNG file from its parts (colortype 0 gray, 2 RGB, 4 gray+alpha, 6 RGBA)."""
    ihdr = struct.pack(">IIBBBBB", width, height, bitdepth, colortype, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", ihdr) + _chunk(b"IDAT", idat)
            + _chunk(b"IEND", b""))


_CHANNELS = {0: 1, 2: 3, 4: 2, 6: 4}


def image_png(width: int, height: int, bitdepth: int, colortype: int) -> bytes:
    """A valid PNG with a fixed gradient (filter type 0 on every row)."""
    c = _CHANNELS[colortype]
    r, col = np.mgrid[0:height, 0 : width * c]
    top = 2**bitdepth - 1
    vals = ((r * 7 + col * 3) % (top + 1)).astype(">u2" if bitdepth == 16 else "u1")
    raw = b"".join(b"\x00" + vals[i].tobytes() for i in range(height))
    return png_bytes(width, height, bitdepth, colortype, zlib.compress(raw, 9))


def huge_header_png(width: int = 100_000, height: int = 100_000) -> bytes:
    """A PNG whose header claims width x height gray pixels but holds two rows of data."""
    return png_bytes(width, height, 8, 0, zlib.compress(b"\x00" * (width + 1) * 2, 9))


def bomb_png(width: int, height: int = 1) -> bytes:
    """A *valid* gray PNG of width x height zeros: a few hundred KB that decode to
    width·height bytes (a decompression bomb). Built in 64 MiB blocks: fast and bounded."""
    co = zlib.compressobj(1)
    row = b"\x00" * (width + 1)
    parts = []
    block = max(1, (64 << 20) // len(row))
    left = height
    while left:
        n = min(block, left)
        parts.append(co.compress(row * n))
        left -= n
    parts.append(co.flush())
    return png_bytes(width, height, 8, 0, b"".join(parts))


def jpeg_bytes() -> bytes:
    """A small real JPEG (Pillow, deterministic encoder settings)."""
    import io

    from PIL import Image

    buf = io.BytesIO()
    img = Image.fromarray(np.full((HEIGHT, WIDTH, 3), 128, np.uint8))
    img.save(buf, format="JPEG", quality=90)
    return buf.getvalue()


def npy_bytes(a: np.ndarray) -> bytes:
    import io

    buf = io.BytesIO()
    np.save(buf, a, allow_pickle=True)
    return buf.getvalue()


def huge_header_npy() -> bytes:
    """A .npy header claiming a (100000, 100000, 3) float64 array, with no data after it."""
    import io

    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        buf, {"descr": "<f8", "fortran_order": False, "shape": (100_000, 100_000, 3)})
    return buf.getvalue()


def big_vertex_scene(n_vertices: int, *, split: bool) -> str:
    """A scene of n_vertices vertices (JSON text): one regular ring, or that many / 4 quads.
    Every polygon is valid; only the total is too large."""
    d = copy.deepcopy(BASE)
    if split:
        quads = []
        for k in range(n_vertices // 4 + 1):
            x = float(k % 1000) * 3.0
            y = float(k // 1000) * 3.0
            quads.append(f"{{\"vertices\": [[{x}, {y}, 0], [{x + 1}, {y}, 0], "
                         f"[{x + 1}, {y + 1}, 0], [{x}, {y + 1}, 0]]}}")
        polys = "[" + ", ".join(quads) + "]"
    else:
        t = np.linspace(0.0, 2 * np.pi, n_vertices, endpoint=False)
        ring = np.stack([np.cos(t) * 2.0, np.sin(t) * 2.0, np.zeros_like(t)], axis=1)
        polys = "[{\"vertices\": " + json.dumps(ring.round(12).tolist()) + "}]"
    d["objects"][0]["polygons"] = "@POLYS@"
    return json.dumps(d).replace('"@POLYS@"', polys)


# ----------------------------------------------------------------------------- the catalogue

SIZE_FRAG = f"the scene's camera is {WIDTH}x{HEIGHT}"

TARGETS = {
    # (bytes builder, fragment)
    "targets/alpha8.png": (lambda: image_png(WIDTH, HEIGHT, 8, 6), "alpha channel"),
    "targets/alpha16.png": (lambda: image_png(WIDTH, HEIGHT, 16, 6), "alpha channel"),
    "targets/gray-alpha.png": (lambda: image_png(WIDTH, HEIGHT, 8, 4), "alpha channel"),
    "targets/truncated.png": (
        lambda: image_png(WIDTH, HEIGHT, 16, 2)[:60], "unreadable PNG"),
    "targets/bad-crc.png": (
        lambda: (lambda b: b[:40] + bytes([b[40] ^ 0xFF]) + b[41:])(
            image_png(WIDTH, HEIGHT, 8, 2)), "unreadable PNG"),
    "targets/wrong-size.png": (lambda: image_png(WIDTH - 1, HEIGHT, 16, 2), SIZE_FRAG),
    "targets/swapped-size.png": (lambda: image_png(HEIGHT, WIDTH, 8, 0), SIZE_FRAG),
    "targets/one-pixel.png": (lambda: image_png(1, 1, 8, 2), SIZE_FRAG),
    "targets/zero-byte.png": (lambda: b"", "not a PNG or .npy file"),
    "targets/jpeg-named.png": (jpeg_bytes, "not a PNG or .npy file"),
    "targets/garbage.png": (
        lambda: np.random.default_rng(8).integers(0, 256, 300, dtype=np.uint8).tobytes(),
        "not a PNG or .npy file"),
    "targets/png-signature-only.png": (lambda: b"\x89PNG\r\n\x1a\n", "unreadable PNG"),
    "targets/huge-header.png": (huge_header_png, "huge-header.png"),
    "targets/npy-2d.npy": (
        lambda: npy_bytes(np.zeros((HEIGHT, WIDTH))), "shape (height, width, 3)"),
    "targets/npy-4-channels.npy": (
        lambda: npy_bytes(np.zeros((HEIGHT, WIDTH, 4))), "shape (height, width, 3)"),
    "targets/npy-wrong-size.npy": (lambda: npy_bytes(np.zeros((HEIGHT, WIDTH + 3, 3))), SIZE_FRAG),
    "targets/npy-int.npy": (
        lambda: npy_bytes(np.zeros((HEIGHT, WIDTH, 3), np.int64)), "must hold a float array"),
    "targets/npy-complex.npy": (
        lambda: npy_bytes(np.zeros((HEIGHT, WIDTH, 3), np.complex128)), "must hold a float array"),
    "targets/npy-nan.npy": (
        lambda: npy_bytes(np.where(np.arange(HEIGHT * WIDTH * 3).reshape(HEIGHT, WIDTH, 3) == 5,
                                   np.nan, 0.5)), "1 non-finite values"),
    "targets/npy-inf.npy": (
        lambda: npy_bytes(np.full((HEIGHT, WIDTH, 3), np.inf)), "non-finite values"),
    "targets/npy-object.npy": (
        lambda: npy_bytes(np.array([{"a": 1}], dtype=object)), "unreadable .npy file"),
    "targets/npy-truncated.npy": (
        lambda: npy_bytes(np.zeros((HEIGHT, WIDTH, 3)))[:200], "unreadable .npy file"),
    "targets/npy-huge-header.npy": (huge_header_npy, "npy-huge-header.npy"),
    "targets/text.npy": (lambda: b"0.5 0.5 0.5\n", "not a PNG or .npy file"),
}

BUMPS = {
    # scene file -> (bump image file, bytes builder, fragment)
    "bump-truncated.json": ("bumps/truncated.png", lambda: image_png(8, 8, 8, 0)[:50],
                            "'bumps/truncated.png' is unreadable"),
    "bump-zero-byte.json": ("bumps/zero-byte.png", lambda: b"",
                            "'bumps/zero-byte.png' is unreadable"),
    "bump-huge-header.json": ("bumps/huge-header.png", huge_header_png,
                              "'bumps/huge-header.png'"),
    "bump-gray-alpha.json": ("bumps/gray-alpha.png", lambda: image_png(8, 8, 8, 4),
                             "'bumps/gray-alpha.png'"),
    # not catalogued (fragment None): a 16-bit RGBA table, refused for its alpha channel
    # (tests/test_bad_inputs.py::test_bump_rgba16_is_refused_not_read_as_zeros)
    "bump-rgba16.json": ("bumps/rgba16.png", lambda: image_png(8, 8, 16, 6), None),
    "bump-color.json": ("bumps/color.png", lambda: image_png(8, 8, 8, 2),
                        "'bumps/color.png' is not grayscale"),
    "bump-directory.json": ("bumps/a-directory.png", None, "'bumps/a-directory.png'"),
}


def bump_scene(rel: str) -> dict:
    d = copy.deepcopy(BASE)
    d["materials"]["bumpy"]["bump"]["table"] = rel
    return d


def main() -> None:
    catalogue = {}
    (HERE / "targets").mkdir(exist_ok=True)
    (HERE / "bumps").mkdir(exist_ok=True)
    for name, (make, fragment) in TARGETS.items():
        (HERE / name).write_bytes(make())
        catalogue[name] = {"kind": "target", "fragment": fragment}
    for scene, (rel, make, fragment) in BUMPS.items():
        if make is None:
            (HERE / rel).mkdir(exist_ok=True)
            (HERE / rel / "README").write_text("a folder where a bump image is expected\n")
        else:
            (HERE / rel).write_bytes(make())
        (HERE / scene).write_text(json.dumps(bump_scene(rel), indent=1) + "\n")
        if fragment is not None:
            catalogue[scene] = {"kind": "bump", "fragment": fragment}
    (HERE / "scene.json").write_text(json.dumps(BASE, indent=1) + "\n")
    (HERE / "catalogue.json").write_text(json.dumps(catalogue, indent=1, sort_keys=True) + "\n")


if __name__ == "__main__":
    main()
