"""One layer of disjoint polygon fragments, as the rasterizers see it: :class:`Layer`.

A layer's *static structure* (its directed edges, the fragment of each edge, and the static
sizes: fragments, image size, slots) does not depend on the vertex positions; it is built once
in numpy (:func:`layer_from_rings`, the one edge builder) and the positions ``xy`` (V, 2), in
image pixels, travel separately as the differentiable input. Every rasterizer entry point takes
``(layer, xy)``.

:func:`bucket_size` is the one bucket ladder of the package: the renderer pads every size
(edges, fragments, slots, vertices, planes, polygons) with it, so a slowly growing layer
recompiles only rarely.
"""

from __future__ import annotations

import abc
from collections.abc import Callable, Sequence

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool, Float, Int

# Bucket ladder m * 2**k with m in {4, 5, 6, 7}: successive sizes grow by at most 1.25x, so a
# bucket wastes at most 25% of the work while a slowly growing layer recompiles only rarely.
_LADDER = (4, 5, 6, 7)
_MIN_BUCKET = 16


def bucket_size(n: int, minimum: int = _MIN_BUCKET) -> int:
    """The smallest bucket >= max(``n``, ``minimum``) on the ladder m * 2**k, m in {4, 5, 6, 7}.

    With the default minimum: 16, 20, 24, 28, 32, 40, 48, 56, 64, 80, ... (at most 1.25x apart).
    ``minimum`` itself is rounded up onto the ladder (1, 2, 3 are kept: 1, 2, 3, 4, 5, ...).
    """
    n, minimum = int(n), int(minimum)
    if n < 0:
        raise ValueError(f"bucket_size(n) needs n >= 0, got {n}")
    target = max(n, minimum, 1)
    if target <= 3:
        return target
    k = 0
    while True:
        for m in _LADDER:
            if m * 2**k >= target:
                return m * 2**k
        k += 1


class Layer(eqx.Module):
    """The static structure of one layer: edges, their fragments, and the static sizes.

    ``edges[e] = (a, b)``: a directed edge from vertex a to vertex b of ``xy`` (rings closed,
    holes opposite to their outer ring); ``edge_frag[e]``: its fragment in [0, n_frag), -1 for
    padding (padding edges are (0, 0)). ``n_slots`` is the static work size of the rasterizer
    (see :meth:`~jaxshade.rendering.raster.AbstractCoverage.sized`). The arrays are pytree leaves
    (numpy or JAX; traced under ``jit``), the sizes static fields, so layers of equal sizes share
    one compilation. """

    edges: Int[Array, "E 2"]
    edge_frag: Int[Array, " E"]
    n_frag: int = eqx.field(static=True)
    height: int = eqx.field(static=True)
    width: int = eqx.field(static=True)
    n_slots: int = eqx.field(static=True, default=1)

    def __check_init__(self):
        check_layer_shapes(self, "Layer")

    def with_slots(self, n_slots: int) -> Layer:
        """The same layer with another static slot count."""
        return Layer(self.edges, self.edge_frag, self.n_frag, self.height, self.width, n_slots)


def check_layer_shapes(layer: Layer, where: str) -> None:
    """Static (shape and type) checks of a layer; raises ValueError / TypeError."""
    edges, edge_frag = layer.edges, layer.edge_frag
    if getattr(edges, "ndim", None) != 2 or edges.shape[-1] != 2:
        raise ValueError(
            f"{where}: edges must have shape (E, 2), got {getattr(edges, 'shape', edges)}"
        )
    if edges.shape[0] < 1:
        raise ValueError(
            f"{where}: edges must hold at least one (padding) edge, got shape {edges.shape}"
        )
    if getattr(edge_frag, "shape", None) != (edges.shape[0],):
        raise ValueError(
            f"{where}: edge_frag must have shape ({edges.shape[0]},), "
            f"got {getattr(edge_frag, 'shape', edge_frag)}"
        )
    for name, lo in (("n_frag", 0), ("height", 1), ("width", 1), ("n_slots", 1)):
        v = getattr(layer, name)
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < lo:
            raise ValueError(f"{where}: {name} must be a static int >= {lo}, got {v!r}")


def check_layer_and_xy(layer: Layer, xy, where: str) -> None:
    """The checks of every rasterizer entry point: :func:`check_layer_shapes` and ``xy``."""
    check_layer_shapes(layer, where)
    check_xy(xy, where)


def check_xy(xy, where: str) -> None:
    """``xy`` must be a floating (V, 2) array."""
    if getattr(xy, "ndim", None) != 2 or xy.shape[-1] != 2:
        raise ValueError(f"{where}: xy must have shape (V, 2), got {getattr(xy, 'shape', xy)}")
    if not np.issubdtype(xy.dtype, np.floating):
        raise TypeError(f"{where}: xy must be floating point, got dtype {xy.dtype}")


def layer_from_rings(
    rings_per_fragment: Sequence[Sequence[Sequence[int]]],
    height: int,
    width: int,
    *,
    pad_to: int | None = None,
    n_slots: int = 1,
) -> Layer:
    """The layer of the given fragments, each a list of rings of vertex indices (numpy).

    Each ring ``[v0, v1, ..., vn-1]`` (at least 3 vertex indices into the layer's ``xy``, the
    first not repeated at the end) becomes the closed chain v0->v1->...->vn-1->v0. Fragment
    order gives the fragment indices. The edge arrays are padded (fragment -1) to
    ``bucket_size(E)``, or to ``pad_to`` when given. ``n_slots``: see
    :meth:`~jaxshade.rendering.raster.AbstractCoverage.sized`, which sets it from the vertex
    positions. """
    src, frag = [], []
    for f, rings in enumerate(rings_per_fragment):
        for r, ring in enumerate(rings):
            src.append(_ring_indices(ring, f, r))
            frag.append(np.full(src[-1].shape[0], f))
    n = int(sum(a.shape[0] for a in src))
    size = bucket_size(n) if pad_to is None else int(pad_to)
    if size < n:
        raise ValueError(f"layer_from_rings: pad_to={pad_to} is smaller than the {n} edges")
    edges = np.zeros((size, 2), dtype=np.int32)
    edge_frag = np.full(size, -1, dtype=np.int32)
    if n:
        edges[:n, 0] = np.concatenate(src)
        edges[:n, 1] = np.concatenate([np.roll(a, -1) for a in src])
        edge_frag[:n] = np.concatenate(frag)
    return Layer(edges, edge_frag, len(rings_per_fragment), height, width, n_slots)


def _ring_indices(ring, f: int, r: int) -> Int[np.ndarray, " n"]:
    idx = np.asarray(ring)
    if idx.ndim != 1 or idx.shape[0] < 3:
        raise ValueError(
            f"layer_from_rings: fragment {f} ring {r} needs >= 3 vertex indices, "
            f"got shape {idx.shape}"
        )
    if not np.issubdtype(idx.dtype, np.integer):
        raise TypeError(
            f"layer_from_rings: fragment {f} ring {r} must hold integer vertex indices, "
            f"got dtype {idx.dtype}"
        )
    if np.any(idx < 0):
        raise ValueError(
            f"layer_from_rings: fragment {f} ring {r} has negative vertex indices {idx}"
        )
    return idx


def pixel_centres(
    height: int, width: int, dtype
) -> tuple[Float[Array, "H W"], Float[Array, "H W"]]:
    """(columns, rows) of every pixel centre, (H, W) each: column + 0.5, row + 0.5."""
    rows = jnp.arange(height, dtype=dtype)[:, None] + 0.5
    cols = jnp.arange(width, dtype=dtype)[None, :] + 0.5
    rows, cols = jnp.broadcast_arrays(rows, cols)
    return cols, rows


# (fragment, pixel column, pixel row) -> RGB value of a fragment at float pixel coordinates
ValuesAt = Callable[[Int[Array, "..."], Float[Array, "..."], Float[Array, "..."]], Array]
# (fragment, pixel row, pixel column), integer arrays of one shape -> S there: what
# AbstractLayerCoverage.weighted sums
CellValuesAt = Callable[[Int[Array, "..."], Int[Array, "..."], Int[Array, "..."]], Array]


class AbstractLayerCoverage(eqx.Module):
    """What a coverage strategy returns for one layer: the weights c_fp, however stored.

    ``needed``: slots the layer required; ``overflow = needed > n_slots``: coverage was dropped
    (an error when the strategy has ``throw=True``; a value to act on otherwise).
    """

    needed: eqx.AbstractVar[Int[Array, ""]]
    overflow: eqx.AbstractVar[Bool[Array, ""]]

    @abc.abstractmethod
    def weighted(self, s_at: CellValuesAt) -> Float[Array, "H W"]:
        """Σ_f c_fp S_f(p) for S given as a vectorised function ``s_at(frag, row, col)``
        (valid fragment indices; masked entries are passed fragment 0 and discarded)."""

    def centres(self, dtype) -> tuple[Float[Array, "H W"], Float[Array, "H W"]]:
        """(columns, rows) of this layer's pixel centres (:func:`pixel_centres`)."""
        h, w = self.shape
        return pixel_centres(h, w, dtype)

    def weighted_dense(self, s: Float[Array, "F H W"]) -> Float[Array, "H W"]:
        """Σ_f c_fp s[f, p] for a dense per-fragment image ``s`` (tests, small layers)."""
        return self.weighted(lambda f, r, c: s[f, r, c])

    @abc.abstractmethod
    def image(self) -> Float[Array, "H W"]:
        """Σ_f c_fp: the layer's total coverage per pixel."""

    @abc.abstractmethod
    def shade(self, values: ValuesAt, dtype) -> tuple[Float[Array, "H W 3"], Float[Array, "H W"]]:
        """(Σ_f c_fp · values(f, p), Σ_f c_fp) per pixel.

        ``values(frag, cols, rows)`` gets valid fragment indices and the float pixel
        coordinates of the point to shade (pixel centres: column + 0.5, row + 0.5), all of one
        shape, and returns (..., 3); masked entries are passed fragment 0 and discarded.
        """
