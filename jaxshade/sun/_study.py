"""The study: the grid of times, the suns above the horizon, chunks of suns, results in order."""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from dataclasses import dataclass
from datetime import datetime
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from ..io.progress import ProgressBar
from ..scene.model import Scene
from ._chunk import StudyScene, check_fractions, chunk_fractions, study_scene
from ._engine import AbstractEngine, InProcess
from ._solar import check_site, sun_directions
from ._store import ResumeStore
from ._tiles import MAX_RECEIVERS_PER_TILE
from ._times import step_grid

if TYPE_CHECKING:  # annotations only: strings, never evaluated (__future__)
    from jaxtyping import Float

DEFAULT_CHUNK = 8  # suns per chunk: fixed, so chunking never depends on the cluster
# suns per chunk when topologies are reused (_reuse.py): the same time of day on
# consecutive days, so that a chunk's suns share their topologies
REUSE_CHUNK = 1024


@dataclass(frozen=True, eq=False)
class StudyPlan:
    """Everything a study computes, decided before any work is sent.

    Attributes:
        grid: every step ``start + k·step`` in [start, end), in start's offset.
        step_min: the step, minutes.
        up: (len(grid),) whether the sun is above the horizon at each step.
        directions: (T, 3) light directions (unit, sun → scene) at the daylight steps.
        order: (T,) the daylight steps in the order the chunks take them: time order, or
            with ``reuse`` by time of day, then date (suns close in direction together).
        chunks: [(a, b), ...] half-open ranges of ``order``.
        payload: the scene as sent to workers (with its areas, a geometry hash, its
            receiver tiles and whether topologies are reused); a task is one chunk of suns
            on one tile.
        names: ``"<object>:<index>"`` per polygon, flat polygon order.
        lat, lon: the site (degrees).
        sun: the sun positions' model (:data:`~jaxshade.sun.SUN_MODELS`).
    """

    grid: pd.DatetimeIndex
    step_min: float
    up: np.ndarray
    directions: Float[np.ndarray, "T 3"]
    chunks: tuple[tuple[int, int], ...]
    payload: StudyScene
    order: np.ndarray
    names: tuple[str, ...]
    lat: float
    lon: float
    sun: str = "pvlib"

    @property
    def times(self) -> pd.DatetimeIndex:
        """The daylight steps (the rows of the output)."""
        return self.grid[self.up]

    def fingerprint(self) -> dict:
        """What identifies the study's results (for ``--resume``)."""
        h = hashlib.sha256(np.ascontiguousarray(self.directions).tobytes())
        h.update(np.ascontiguousarray(self.order, dtype=np.int64).tobytes())
        h = h.hexdigest()
        return {"scene": self.payload.token, "polygons": len(self.names),
                "lat": self.lat, "lon": self.lon, "start": self.grid[0].isoformat(),
                "steps": len(self.grid), "step_min": self.step_min,
                "suns_sha256": h, "chunks": [list(c) for c in self.chunks],
                "tiles": [len(t) for t in self.payload.tiles], "reuse": self.payload.reuse}

    def chunk_steps(self, i: int) -> np.ndarray:
        """The daylight steps (rows of ``directions``) of chunk ``i``."""
        a, b = self.chunks[i]
        return self.order[a:b]


def plan_study(scene: Scene, *, lat: float, lon: float, start: datetime, end: datetime,
               step_min: float, chunk_size: int | None = None,
               max_per_tile: int = MAX_RECEIVERS_PER_TILE, reuse: bool = True,
               sun: str = "pvlib") -> StudyPlan:
    """The study's plan; ``InputError`` for a bad site, period, step or scene. Receivers are
    cut into tiles of at most ``max_per_tile`` polygons (one tile below that).

    ``reuse`` (one-tile scenes): reuse shadow topologies across a chunk's suns
    (:mod:`._reuse`); the chunks then take the suns by time of day, then date, ``chunk_size``
    (default :data:`REUSE_CHUNK`) at a time. Without it (or for a tiled site) every sun gets
    its own clipper run, chunks of ``chunk_size`` (default :data:`DEFAULT_CHUNK`) in time
    order. ``sun``: the sun positions (:func:`~jaxshade.sun.sun_directions`: ``"pvlib"``, or
    ``"energyplus"``, the sun EnergyPlus shades with at each step's instant)."""
    check_site(lat, lon)
    grid = step_grid(start, end, step_min)
    payload = study_scene(scene, max_per_tile, reuse=reuse)
    reuse = payload.reuse
    if chunk_size is None:
        chunk_size = REUSE_CHUNK if reuse else DEFAULT_CHUNK
    if not (isinstance(chunk_size, int) and chunk_size >= 1):
        raise ValueError(f"plan_study(chunk_size={chunk_size!r}): must be an int >= 1")
    dirs, up = sun_directions(grid, lat, lon, sun)
    dirs = np.ascontiguousarray(dirs[up])
    T = int(dirs.shape[0])
    order = np.arange(T, dtype=np.int64)
    if reuse:  # by the time of day (in start's offset), then the date
        t = grid[up]
        order = np.lexsort((order, np.asarray(t.hour * 60 + t.minute + t.second / 60.0)))
    chunks = tuple((a, min(a + chunk_size, T)) for a in range(0, T, chunk_size))
    names = tuple(f"{scene.objects[oi].name}:{pi}" for oi, pi, _, _ in scene.flat_polygons())
    return StudyPlan(grid=grid, step_min=float(step_min), up=up, directions=dirs,
                     chunks=chunks, payload=payload, order=order, names=names,
                     lat=float(lat), lon=float(lon), sun=sun)


@dataclass(frozen=True, eq=False)
class SunStudy:
    """A finished study: ``fractions[t, i]`` is polygon i's sunlit fraction at ``times[t]``."""

    plan: StudyPlan
    fractions: Float[np.ndarray, "T N"]

    @property
    def times(self) -> pd.DatetimeIndex:
        return self.plan.times

    @property
    def names(self) -> tuple[str, ...]:
        return self.plan.names


def run_study(plan: StudyPlan, *, engine: AbstractEngine | None = None,
              resume: str | None = None, progress: bool | None = None,
              chunk_fn: Callable = chunk_fractions) -> SunStudy:
    """Compute every chunk of ``plan`` on ``engine`` (default :class:`InProcess`).

    Each result is checked (:func:`check_fractions`) before it is kept or stored; with
    ``resume`` (a folder) finished chunks are read from and written to a
    :class:`ResumeStore`, so a study that was killed computes only what is missing.
    ``progress``: draw a bar on stderr (default: when stderr is a terminal).
    ``chunk_fn(payload, directions, tile) -> (n, k)``: the per-task work (tests wrap it).
    """
    engine = InProcess() if engine is None else engine
    N, tiles = len(plan.names), plan.payload.tiles
    out = np.empty((len(plan.directions), N), dtype=np.float64)
    store = ResumeStore(resume, plan.fingerprint()) if resume is not None else None
    todo, where = [], {}
    for i, (a, b) in enumerate(plan.chunks):
        steps = plan.chunk_steps(i)
        for j, rec in enumerate(tiles):
            got = store.load(i, j, len(rec), b - a) if store is not None else None
            if got is None:
                key = f"c{i}t{j}"
                where[key] = (i, j)
                todo.append((key, (plan.directions[steps], j)))
            else:
                out[np.ix_(steps, rec)] = got.T
    total = len(plan.chunks) * len(tiles)
    bar = ProgressBar(total, "tasks", enabled=progress)
    bar.advance(total - len(todo))
    try:
        for key, res in engine.map(chunk_fn, plan.payload, todo):
            i, j = where[key]
            (a, b), rec = plan.chunks[i], tiles[j]
            fr = check_fractions(res, len(rec), b - a,
                                 f"chunk {i} (steps {a}..{b - 1}), tile {j}")
            if store is not None:
                store.save(i, j, fr)
            out[np.ix_(plan.chunk_steps(i), rec)] = fr.T
            bar.advance()
    finally:
        bar.close()
    return SunStudy(plan=plan, fractions=out)


def sun_study(scene: Scene, *, lat: float, lon: float, start: datetime, end: datetime,
              step_min: float, engine: AbstractEngine | None = None,
              chunk_size: int | None = None, max_per_tile: int = MAX_RECEIVERS_PER_TILE,
              resume: str | None = None, progress: bool | None = None,
              reuse: bool = True, sun: str = "pvlib") -> SunStudy:
    """Sunlit fraction of every polygon at every step in [start, end) with the sun up.

    Args:
        scene: a validated scene; its lights are replaced by the sun (a directional light
            with the scene's first directional irradiance, else 1; fractions do not depend
            on it).
        lat, lon: the site, degrees (north, east positive).
        start, end: aware datetimes (see :func:`jaxshade.sun.parse_time`).
        step_min: minutes between steps.
        engine: :class:`InProcess` (default) or :class:`DaskCluster`.
        chunk_size: suns per task (default: :data:`REUSE_CHUNK` with ``reuse``, else
            :data:`DEFAULT_CHUNK`). Without reuse the output does not depend on it, bit for
            bit; with reuse it changes by rounding only (≤ 1e-12 in any fraction).
        max_per_tile: receivers per task (big sites are cut into tiles of nearby polygons).
        resume: a folder for finished chunks (see :class:`ResumeStore`).
        reuse: reuse shadow topologies across suns (one-tile scenes; :mod:`._reuse`): the
            same fractions as the clipper run on every sun, to ≤ 1e-12, in less time.
        sun: ``"pvlib"`` (default) or ``"energyplus"`` (:func:`~jaxshade.sun.sun_directions`).

    Returns:
        A :class:`SunStudy`; ``fractions`` has shape (daylight steps, polygons).
    """
    plan = plan_study(scene, lat=lat, lon=lon, start=start, end=end, step_min=step_min,
                      chunk_size=chunk_size, max_per_tile=max_per_tile, reuse=reuse, sun=sun)
    return run_study(plan, engine=engine, resume=resume, progress=progress)
