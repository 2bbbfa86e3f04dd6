"""What the clipper needs of a scene's polygons and nothing of its lights or camera.

:func:`prepare_polygons` builds it once (the flat :class:`~.polygon_data.PolyData`: frames,
planes, rings, own 2D polygons); each receiver's own edge lines, and its labelled parts when
nothing is cast on it, are made on first use and kept.
A sun study hands the same :class:`Polygons` to the clipper for every chunk of suns, so that
only the per-light work is repeated (issue 17).
"""

from __future__ import annotations

import numpy as np
import shapely

from ..scene.model import Scene
from .candidate_lines import LineSet, _Made, own_edge_lines
from .labels import polygon_parts_many
from .polygon_data import PolyData, poly_data
from .snap import on_grid_many


class _OwnEdges:
    """A receiver's own edge lines as a :class:`~.candidate_lines.LineSet` chunk, made by
    :meth:`Polygons.make_lines` (with other receivers') or, when read first, alone."""

    __slots__ = ("polys", "i", "done", "abc", "seg", "spec")

    def __init__(self, polys: Polygons, i: int) -> None:
        self.polys, self.i, self.done = polys, i, False
        self.abc = self.seg = self.spec = None

    def fill(self, lines: LineSet) -> None:
        got = lines.chunks
        if len(got) == 1 and type(got[0]) is _Made:  # own_edge_lines' one chunk: taken whole
            self.abc, self.seg, self.spec = got[0].abc, got[0].seg, got[0].spec
        else:
            self.abc, self.seg = lines.arrays()
            self.spec = list(lines.spec)
        self.done = True

    def made(self) -> _OwnEdges:
        if not self.done:
            self.polys.make_lines([self.i])
        return self


class Polygons:
    """A scene's :class:`PolyData` and its receivers' edge lines (made on first use).

    The cached lines are never changed once made (the clipper only reads and joins them), so
    they may be shared by any number of topology computations on the same polygons.
    """

    def __init__(self, pd: PolyData) -> None:
        self.pd = pd
        self._lines: list[LineSet | None] = [None] * pd.n_polygons
        self._whole: list[tuple | None] = [None] * pd.n_polygons  # (g, parts, labelled)
        self.whole_labelled = 0  # receivers labelled whole (kept for reuse), for the tests

    def receiver_lines(self, i: int) -> LineSet:
        """Receiver i's FIXED edge-plane lines (:func:`.candidate_lines.edge_plane_lines`):
        the same LineSet each time, its lines made when first read — with those of every
        receiver :meth:`make_lines` is given, else alone."""
        got = self._lines[i]
        if got is None:
            got = self._lines[i] = LineSet()
            got.chunks.append(_OwnEdges(self, i))
        return got

    def make_lines(self, receivers) -> None:
        """Make the edge lines of ``receivers`` not made yet, all at once
        (:func:`.candidate_lines.own_edge_lines`, bit for bit the lines of one receiver
        alone): the clipper asks, before it labels a block, for the receivers whose lines
        its labels read — not those that have no part to label, nor those whose labels
        are kept (:meth:`whole_labels`)."""
        todo = [i for i in dict.fromkeys(receivers) if not self._own(i).done]
        if todo:
            made = own_edge_lines(self.pd, np.array(todo, dtype=np.int64))
            for i in todo:
                self._own(i).fill(made[i])

    def make_lines_of(self, sets: list[LineSet]) -> None:
        """:meth:`make_lines` of the receivers whose own lines are among ``sets``' (the line
        sets a block is about to label)."""
        self.make_lines([ch.i for ls in sets for ch in ls.chunks
                         if type(ch) is _OwnEdges and ch.polys is self and not ch.done])

    def _own(self, i: int) -> _OwnEdges:
        return self.receiver_lines(i).chunks[0]

    def whole_parts(self, i: int, g: float) -> list:
        """Receiver i whole — nothing cast on it, nothing hides it: R on its grid ``g`` as
        parts (:func:`.labels.polygon_parts`). The same for every light, the camera and
        every sun of a sun study, so made once (most receivers of a large site are whole
        under a sun: half of the lit ones at 10,000 polygons); labelled by its own edge lines
        (:meth:`whole_labels`)."""
        got = self._whole[i]
        if got is None or got[0] != g:  # made already, as a rule (prefetch_whole)
            self.prefetch_whole([i], {i: g})
            got = self._whole[i]
        return got[1]

    def prefetch_whole(self, rows: list[int], grids) -> None:
        """Make :meth:`whole_parts` of receivers ``rows`` (grid ``grids[i]``: an array over
        the receivers, or a mapping) not made yet, all at once."""
        todo = [i for i in rows
                if self._whole[i] is None or self._whole[i][0] != grids[i]]  # fmt: skip
        if not todo:
            return
        g = np.array([grids[i] for i in todo], dtype=np.float64)
        # subtract_on_grid(R, [], g): R on its grid, snap-rounded
        R = shapely.set_precision(on_grid_many([self.pd.own2d[i] for i in todo], g), g)
        for i, gi, parts in zip(todo, g.tolist(), polygon_parts_many(R, g), strict=True):
            self._whole[i] = (gi, parts, None)

    def whole_labels(self, i: int, g: float) -> list | None:
        """The labelled :meth:`whole_parts` of receiver i on grid ``g``, when made already."""
        got = self._whole[i]
        return got[2] if got is not None and got[0] == g else None

    def keep_whole_labels(self, i: int, g: float, labelled: list) -> None:
        """Keep the labels of receiver i's :meth:`whole_parts` (the clipper made them)."""
        got = self._whole[i]
        if got is not None and got[0] == g:
            self._whole[i] = (g, got[1], labelled)
            self.whole_labelled += 1

    def matches(self, scene: Scene) -> bool:
        """Whether these are ``scene``'s polygons (same vertices, rings, sidedness, order)."""
        flat = scene.flat_polygons()
        pd = self.pd
        if len(flat) != pd.n_polygons:
            return False
        rings = [np.asarray(r, dtype=np.float64) for _, _, p, _ in flat for r in p.rings]
        two = np.asarray([bool(p.two_sided) for _, _, p, _ in flat])
        nr = np.asarray([len(p.rings) for _, _, p, _ in flat])
        nv = np.asarray([sum(len(r) for r in p.rings) for _, _, p, _ in flat])
        return (sum(r.shape[0] for r in rings) == pd.vert.shape[0]
                and np.array_equal(np.diff(pd.poly_vstart), nv)
                and np.array_equal(np.concatenate(rings), pd.vert)
                and np.array_equal(two, pd.two_sided) and np.array_equal(nr, pd.poly_nrings))

    def __getstate__(self):
        return {"pd": self.pd}  # the line cache is rebuilt where it is used

    def __setstate__(self, state) -> None:
        self.__init__(state["pd"])


def prepare_polygons(scene: Scene) -> Polygons:
    """The scene's polygons prepared for :func:`~.pipeline.compute_topology` (``polygons=``)."""
    return Polygons(poly_data(scene))
