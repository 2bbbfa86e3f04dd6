"""The hidden-line vector drawing (Atherton–Weiler–Greenberg §VI, "vector display").

Visible polygon edges and visible shadow boundaries, hidden lines removed, as an SVG document in
image coordinates (viewBox ``0 0 width height``, y down, one unit per pixel; conventions.md).

Every edge of a topology fragment lies on one plane of the planes table (the plane that its two
end vertices share, ``jaxshade.topology.types``), and that plane's kind says what the edge is:

* a VISIBLE fragment's edge on a FIXED plane is a polygon edge (the receiver's own edge, or the
  line where another polygon cuts through it): group ``edges``;
* a VISIBLE fragment's edge on a SIGHT plane is where the receiver passes behind an occluder
  (a silhouette or occlusion edge; in the picture it runs along the occluder's edge):
  group ``silhouettes``;
* a VISLIT fragment's edge on a SHADOW plane of light k is a visible shadow boundary
  (VISLIT ⊂ VISIBLE, so it is inside the visible region): group ``shadows``, dashed, one
  sub-group and colour per light;
* NEAR-plane edges (the camera's numerical clip) and a VISLIT fragment's edges on other planes
  (they repeat VISIBLE edges) are not drawn.

Consecutive edges of a ring on the same plane are merged into one segment, and a segment drawn by
two fragments (the shared edge of two faces) appears once in its group.
"""

from __future__ import annotations

from typing import TYPE_CHECKING
from xml.sax.saxutils import quoteattr

import numpy as np

from ..scene.model import Scene
from ..topology.types import FIXED, NEAR, SHADOW, SIGHT, VISIBLE, VISLIT, Topology, TopologyError
from .camera import pinhole_frame, project

if TYPE_CHECKING:  # annotations only: strings, never evaluated (__future__)
    from jaxtyping import Float

SHADOW_COLOURS = ("#d62728", "#1f77b4", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b")

Segment = tuple[float, float, float, float, int]  # x1, y1, x2, y2, polygon


def edge_plane(topo: Topology, v: int, w: int) -> int:
    """The plane shared by consecutive fragment vertices v and w (besides the receiver's).

    Raises :class:`TopologyError` when they share none: every fragment edge must lie on one plane.
    """
    pv = set(int(p) for p in topo.vertex_planes[v, 1:])
    pw = set(int(p) for p in topo.vertex_planes[w, 1:])
    shared = pv & pw
    if not shared:
        raise TopologyError(
            f"edge {v}->{w}: vertex planes {sorted(pv)} and {sorted(pw)} share no plane"
        )
    return min(shared)


def labelled_runs(topo: Topology, ring: np.ndarray) -> list[tuple[int, int, int]]:
    """Split a ring (vertex indices, closed) into maximal runs of edges on one plane.

    Returns ``(plane, first vertex, last vertex)`` per run, the run going around the ring from
    the first to the last vertex.
    """
    n = len(ring)
    labels = [edge_plane(topo, int(ring[i]), int(ring[(i + 1) % n])) for i in range(n)]
    if all(lab == labels[0] for lab in labels):  # a ring on one plane cannot be, but be safe
        return [(labels[0], int(ring[0]), int(ring[0]))]
    # start at an edge whose predecessor has another label, so no run wraps around
    start = next(i for i in range(n) if labels[i] != labels[i - 1])
    runs = []
    for k in range(n):
        i = (start + k) % n
        if runs and runs[-1][0] == labels[i]:
            runs[-1][2] = int(ring[(i + 1) % n])
        else:
            runs.append([labels[i], int(ring[i]), int(ring[(i + 1) % n])])
    return [tuple(r) for r in runs]


def classify_segments(
    scene: Scene, topo: Topology, vertices: Float[np.ndarray, "V 3"] | None = None
) -> dict[str, list[Segment] | dict[int, list[Segment]]]:
    """The drawing's segments, in image coordinates, by group.

    Returns ``{"edges": [...], "silhouettes": [...], "shadows": {light: [...]}}`` where each
    segment is ``(x1, y1, x2, y2, polygon)``. ``vertices`` (V, 3) default to the clipper's own
    ``topo.vertex_xyz``.
    """
    frame = pinhole_frame(scene.camera)
    xyz = topo.vertex_xyz if vertices is None else np.asarray(vertices, dtype=np.float64)
    # project only the camera fragments' vertices: LIT fragments may lie behind the eye
    drawn = [f for f in range(topo.n_fragments) if int(topo.frag_kind[f]) in (VISIBLE, VISLIT)]
    used = np.unique(np.concatenate([np.zeros(0, dtype=np.int64)] + [
        np.concatenate(topo.rings_of(f)) for f in drawn
    ]))
    img = np.full((len(xyz), 2), np.nan)
    if used.size:
        img[used] = project(frame, xyz[used])
    kinds = topo.planes.kind
    edges: list[Segment] = []
    silhouettes: list[Segment] = []
    shadows: dict[int, list[Segment]] = {}
    seen: set[tuple] = set()

    def add(group: str, out: list[Segment], a: int, b: int, polygon: int) -> None:
        p, q = img[a], img[b]
        key = (group, *sorted([tuple(np.round(p, 6)), tuple(np.round(q, 6))]))
        if key in seen or np.allclose(p, q, rtol=0.0, atol=1e-9):
            return
        seen.add(key)
        out.append((float(p[0]), float(p[1]), float(q[0]), float(q[1]), polygon))

    for f in drawn:
        kind = int(topo.frag_kind[f])
        poly = int(topo.frag_polygon[f])
        for ring in topo.rings_of(f):
            for plane, a, b in labelled_runs(topo, ring):
                pk = int(kinds[plane])
                if kind == VISIBLE:
                    if pk == FIXED:
                        add("edges", edges, a, b, poly)
                    elif pk == SIGHT:
                        add("silhouettes", silhouettes, a, b, poly)
                    elif pk != NEAR:
                        raise TopologyError(
                            f"VISIBLE fragment {f} has an edge on plane {plane} of kind {pk}"
                        )
                elif pk == SHADOW:
                    light = int(topo.planes.light[plane])
                    add(f"shadows{light}", shadows.setdefault(light, []), a, b, poly)
    return {"edges": edges, "silhouettes": silhouettes, "shadows": shadows}


def hidden_line_svg(
    scene: Scene,
    topo: Topology,
    *,
    vertices: Float[np.ndarray, "V 3"] | None = None,
    stroke_width: float = 1.0,
) -> str:
    """The hidden-line drawing of ``scene`` as seen by its camera, as an SVG document (a str).

    ``topo`` is the scene's topology (``jaxshade.topology.compute_topology``); ``vertices``
    optionally replaces its vertex coordinates (e.g. recomputed from the plane labels).
    Polygon edges are solid black, silhouettes solid grey, shadow boundaries dashed in one
    colour per light; each ``<line>`` carries ``data-polygon`` (global polygon index).
    """
    if stroke_width <= 0 or not np.isfinite(stroke_width):
        raise ValueError(f"hidden_line_svg(stroke_width=...) must be > 0, got {stroke_width!r}")
    groups = classify_segments(scene, topo, vertices)
    w, h = scene.camera.width, scene.camera.height
    sw = f"{stroke_width:g}"
    out = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" '
        f'viewBox="0 0 {w} {h}">',
        f"<title>{_escape(scene.name)}: hidden-line drawing</title>",
        f'<rect x="0" y="0" width="{w}" height="{h}" fill="white"/>',
        f'<g class="edges" stroke="black" stroke-width="{sw}" fill="none" '
        'stroke-linecap="round">',
        *_lines(groups["edges"]),
        "</g>",
        f'<g class="silhouettes" stroke="#555555" stroke-width="{sw}" fill="none" '
        'stroke-linecap="round">',
        *_lines(groups["silhouettes"]),
        "</g>",
        f'<g class="shadows" stroke-width="{sw}" fill="none" '
        f'stroke-dasharray="{4 * stroke_width:g} {3 * stroke_width:g}">',
    ]
    for light in sorted(groups["shadows"]):
        colour = SHADOW_COLOURS[light % len(SHADOW_COLOURS)]
        out.append(f'<g class="light-{light}" data-light="{light}" stroke="{colour}">')
        out += _lines(groups["shadows"][light])
        out.append("</g>")
    out += ["</g>", "</svg>", ""]
    return "\n".join(out)


def _lines(segments: list[Segment]) -> list[str]:
    return [
        f'<line x1="{x1:.4f}" y1="{y1:.4f}" x2="{x2:.4f}" y2="{y2:.4f}" data-polygon="{p}"/>'
        for x1, y1, x2, y2, p in segments
    ]


def _escape(text: str) -> str:
    return quoteattr(text)[1:-1]
