"""Sunlit fractions of many suns from few clipper runs: topologies reused across suns.

Suns close in direction (the same hour on consecutive days; consecutive timesteps) give most
receivers the same shadow topology. For a chunk of suns, per receiver:

1. each sun's *arrangement signature* (:mod:`jaxshade.topology.arrangement`): equal signatures
   mean the same labelled lit region; a sun too close to a change of topology is ambiguous;
2. a sun with no shadow meeting the receiver gives fraction 1, one under which a shadow holds
   it whole gives 0 -- neither needs the clipper;
3. the clipper runs once for a few representative suns -- chosen greedily until every
   receiver's every signature has one (a sun chosen for one receiver serves every receiver it
   covers) -- and for every ambiguous sun;
4. every other sun's lit area is evaluated from its representative's plane labels at its own
   direction (:func:`jaxshade.topology.many_suns.lit_areas_at`).

The result equals the clipper run on every sun up to rounding (the same labels evaluated at
the same direction; ``tests/test_sun_reuse.py`` checks ≤ 1e-12 in every fraction over whole
years). A receiver the sun does not light (behind a one-sided polygon, or grazing it) gets 0,
as from the clipper.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from ..scene.model import DirectionalLight
from ..topology.arrangement import DARK, WHOLE
from ..topology.sources import directional_sides

if TYPE_CHECKING:  # annotations only: strings, never evaluated (__future__)
    from jaxtyping import Float, Int

    from ..topology.arrangement import ReceiverSide
    from ._chunk import StudyScene

# labels beside the signature ids (≥ 0): lit fraction 0, the clipper's to compute; and the
# arrangement's WHOLE, fraction 1
UNLIT, AMBIGUOUS = -1, -2
# a receiver with more casters' edges than this (a site's ground under long shadows) is left
# to the clipper: its signature's pair tests grow as the square of the edges
MAX_SEGMENTS = 200


@dataclass(frozen=True, eq=False)
class ReuseStats:
    """What a chunk cost: suns, clipper suns (representatives and ambiguous ones), the
    (receiver, sun) pairs evaluated from labels (each signature's representative's), those
    of them whose labels came from another sun, and those the clipper computed directly
    (ambiguous). Pairs lit whole or dark (:data:`~jaxshade.topology.arrangement.WHOLE`,
    :data:`~jaxshade.topology.arrangement.DARK`) are in none of these counts: their
    fraction is 1 or 0 with no labels."""

    suns: int
    clipper_suns: int
    reused_pairs: int
    direct_pairs: int
    borrowed_pairs: int = 0


_SIDES: dict[tuple, ReceiverSide] = {}  # (token, receiver, side, candidates), per worker


_SOLIDS: dict[str, object] = {}  # token -> the scene's closed solids, per worker


def _receiver_side(st: StudyScene, pd, i: int, sgn: int, cand: np.ndarray) -> ReceiverSide:
    from ..topology.arrangement import receiver_side
    from ..topology.solids import closed_solids

    key = (st.token, i, sgn, cand.tobytes())
    got = _SIDES.get(key)
    if got is None:
        if len(_SIDES) > 4 * pd.n_polygons or (_SIDES and next(iter(_SIDES))[0] != st.token):
            _SIDES.clear()  # one study at a time per worker, a bounded cache
        if st.token not in _SOLIDS:
            _SOLIDS.clear()
            _SOLIDS[st.token] = closed_solids(pd)
        _SIDES[key] = got = receiver_side(pd, i, sgn, 1e-9 * pd.diag, cand,
                                          _SOLIDS[st.token])
    return got


def _labels(st: StudyScene, pd, d: np.ndarray) -> Int[np.ndarray, "N S"]:
    """Per receiver and sun: a signature id (≥ 0, unique over receivers), UNLIT (not lit, or
    dark under a shadow that holds it), WHOLE (no shadow meets it) or AMBIGUOUS."""
    from ..topology.arrangement import cone_candidates, plain_suns, signatures

    side = directional_sides(pd, d).astype(np.int64)  # (N, S), as the clipper decides it
    lab = np.full(side.shape, UNLIT, np.int64)
    nxt = 0
    cands = cone_candidates(pd, d)
    for i in range(pd.n_polygons):
        for sgn in (1, -1) if pd.two_sided[i] else (1,):
            suns = np.flatnonzero(side[i] == sgn)
            if suns.size == 0:
                continue
            rs = _receiver_side(st, pd, i, sgn, cands[i])
            if rs.c_seg.shape[0] > MAX_SEGMENTS:  # the clipper, unless lit whole or dark
                ids = plain_suns(rs, d[suns])
                amb = ids == -1
            else:
                ids, amb = signatures(rs, d[suns])
            lab[i, suns[amb]] = AMBIGUOUS
            lab[i, suns[ids == DARK]] = UNLIT
            lab[i, suns[ids == WHOLE]] = WHOLE
            ok = ids >= 0
            lab[i, suns[ok]] = nxt + ids[ok]
            nxt += int(ids.max(initial=-1)) + 1
    return lab


def _representatives(lab: np.ndarray) -> np.ndarray:
    """Suns for the clipper (sorted): every sun ambiguous for some receiver, then, greedily,
    the sun that has the most signatures no sun chosen so far has, until every signature has
    one -- few suns, each lighting many receivers' new signatures, as each sun the clipper
    runs costs more than each pair it computes."""
    n_sig = int(lab.max(initial=-1)) + 1
    covered = np.zeros(n_sig + 1, bool)  # the last: UNLIT and AMBIGUOUS, never counted
    covered[-1] = True
    ids = np.where(lab >= 0, lab, n_sig)
    chosen = np.flatnonzero((lab == AMBIGUOUS).any(axis=0))
    covered[ids[:, chosen].ravel()] = True
    chosen = chosen.tolist()
    while not covered.all():
        gain = (~covered[ids]).sum(axis=0)
        s = int(np.argmax(gain))
        chosen.append(s)
        covered[ids[:, s]] = True
    return np.asarray(sorted(chosen), dtype=np.int64)


def _assign(lab: np.ndarray, reps: np.ndarray) -> tuple[np.ndarray, dict[int, int]]:
    """Which (receiver, representative) pairs the clipper computes: for every signature,
    its first representative (the one whose labels serve all its suns), and every pair
    ambiguous at its own sun. Returns wanted (N, K) and {signature: representative k}."""
    N, K = lab.shape[0], reps.size
    wanted = lab[:, reps] == AMBIGUOUS
    rep_of: dict[int, int] = {}
    for k, s in enumerate(reps.tolist()):
        for i in np.flatnonzero(lab[:, s] >= 0).tolist():
            g = int(lab[i, s])
            if g not in rep_of:
                rep_of[g] = k
                wanted[i, k] = True
    return wanted.reshape(N, K), rep_of


def reused_fractions(st: StudyScene, polygons, directions: Float[np.ndarray, "S 3"]
                     ) -> tuple[Float[np.ndarray, "N S"], ReuseStats]:
    """Sunlit fraction of every polygon of a one-tile study under each travel direction
    (unit, sun → scene), the clipper run only for representative and ambiguous suns.
    ``polygons``: the scene's prepared polygons
    (:func:`~jaxshade.topology.prepared.prepare_polygons`)."""
    from ..topology import compute_shadows, lit_areas
    from ..topology.many_suns import lit_areas_at, lit_labels

    d = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
    pd = polygons.pd
    lab = _labels(st, pd, d)
    reps = _representatives(lab)
    N, S = lab.shape
    out = np.where(lab == WHOLE, st.areas[:, None], 0.0)
    if reps.size == 0:
        return out / st.areas[:, None], ReuseStats(S, 0, 0, 0, 0)
    wanted, rep_of = _assign(lab, reps)
    scene = replace(st.scene, lights=tuple(
        DirectionalLight(direction=v, irradiance=st.irradiance) for v in d[reps]))
    topo = compute_shadows(scene, polygons=polygons, wanted=wanted)
    amb = lab[:, reps] == AMBIGUOUS
    out[:, reps] = np.where(amb, lit_areas(scene, topo), out[:, reps])
    jobs = []
    for i in np.flatnonzero((lab >= 0).any(axis=1)).tolist():
        suns = np.flatnonzero(lab[i] >= 0)
        g = lab[i, suns]
        order = np.argsort(g, kind="stable")
        suns, g = suns[order], g[order]
        for part in np.split(np.arange(suns.size), np.flatnonzero(np.diff(g)) + 1):
            jobs.append((i, rep_of[int(g[part[0]])], suns[part]))
    vals = lit_areas_at(topo, lit_labels(topo), pd.n, jobs, d)
    pos, borrowed = 0, 0
    for i, k, suns in jobs:
        out[i, suns] = vals[pos : pos + suns.size]
        pos += suns.size
        borrowed += suns.size - int(np.any(suns == reps[k]))
    stats = ReuseStats(suns=S, clipper_suns=int(reps.size), reused_pairs=int((lab >= 0).sum()),
                       direct_pairs=int(amb.sum()), borrowed_pairs=borrowed)
    return out / st.areas[:, None], stats
