"""What the clipper needs of a scene's polygons and nothing of its lights or camera.

:func:`prepare_polygons` builds it once (the flat :class:`~.polygon_data.PolyData`: frames,
planes, rings, own 2D polygons); each receiver's own edge lines, and its labelled parts when
nothing is cast on it, are made on first use and kept.
A sun study hands the same :class:`Polygons` to the clipper for every chunk of suns, so that
only the per-light work is repeated (issue 17).
"""

from __future__ import annotations

import numpy as np

from ..scene import Scene
from .candidate_lines import LineSet, own_edge_lines
from .labels import label_parts, polygon_parts
from .polygon_data import PolyData, poly_data
from .snap import subtract_on_grid


class Polygons:
    """A scene's :class:`PolyData` and its receivers' edge lines (made on first use).

    The cached lines are never changed once made (the clipper only reads and joins them), so
    they may be shared by any number of topology computations on the same polygons.
    """

    def __init__(self, pd: PolyData) -> None:
        self.pd = pd
        self._lines: list[LineSet] | None = None
        self._whole: list[tuple | None] = [None] * pd.n_polygons

    def receiver_lines(self, i: int) -> LineSet:
        """Receiver i's FIXED edge-plane lines (:func:`.candidate_lines.edge_plane_lines`);
        the first call makes every receiver's (:func:`.candidate_lines.own_edge_lines`)."""
        if self._lines is None:
            self._lines = own_edge_lines(self.pd)
        return self._lines[i]

    def whole(self, i: int, g: float, where: str) -> tuple[list, list]:
        """(parts, labelled parts) of receiver i whole — nothing cast on it, nothing hides
        it: R on its grid ``g``, labelled by its own edge lines. The same for every light,
        the camera and every sun of a sun study, so made once (most receivers of a large
        site are whole under a sun: half of the lit ones at 10,000 polygons)."""
        got = self._whole[i]
        if got is None or got[0] != g:
            parts = polygon_parts(subtract_on_grid(self.pd.own2d[i], [], g), g)
            got = (g, parts, label_parts(parts, self.receiver_lines(i), g, where))
            self._whole[i] = got
        return got[1], got[2]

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
