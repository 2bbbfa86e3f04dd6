"""The hidden-line SVG (jaxshade.reference.svg): valid XML, the right lines in the right groups."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest

from jaxshade.reference.svg import hidden_line_svg
from jaxshade.scene.model import Camera, DirectionalLight, Material, Polygon, Scene, SceneObject
from jaxshade.topology.types import FIXED, SHADOW, VISIBLE, VISLIT, Planes, Topology, TopologyError

NS = {"svg": "http://www.w3.org/2000/svg"}


def floor_scene():
    floor = np.array([[-3, -3, 0], [3, -3, 0], [3, 3, 0], [-3, 3, 0]], dtype=float)
    cam = Camera(np.array([0.0, -6.0, 5.0]), np.zeros(3), np.array([0.0, 0.0, 1.0]), 60.0, 40, 30)
    return Scene(
        "floor & shadow",
        0.1,
        0.0,
        {"m": Material(albedo=np.full(3, 0.8))},
        (SceneObject("floor", "m", (Polygon(floor),)),),
        (DirectionalLight(np.array([0.0, 0.0, -1.0]), 1.0),),
        cam,
    )


def half_lit_floor_topology(scene):
    """By hand: the floor is VISIBLE whole and VISLIT for x >= 0 (a shadow plane at x = 0)."""
    c = scene.objects[0].polygons[0].vertices
    # plane 0: the floor; 1..4: its edge planes (edge i from corner i to i+1); 5: shadow x = 0
    fixed = np.zeros((6, 4))
    fixed[0] = [0, 0, 1, 0]
    fixed[1:5] = [[0, -1, 0, 3], [1, 0, 0, 3], [0, 1, 0, 3], [-1, 0, 0, 3]]
    a = np.zeros((6, 3))
    b = np.zeros((6, 3))
    a[5], b[5] = [0, -1, 1], [0, 1, 1]  # n = (b − a) × d = (−2, 0, 0): the plane x = 0
    planes = Planes(
        kind=np.array([FIXED] * 5 + [SHADOW]),
        light=np.array([-1] * 5 + [0]),
        fixed=fixed,
        a=a,
        b=b,
    )
    vis_v = [(0, 4, 1), (0, 1, 2), (0, 2, 3), (0, 3, 4)]  # corner i: edges i−1 and i
    lit_v = [(0, 1, 5), (0, 1, 2), (0, 2, 3), (0, 3, 5)]
    lit_xyz = [[0, -3, 0], [3, -3, 0], [3, 3, 0], [0, 3, 0]]
    return Topology(
        planes=planes,
        receiver_plane=np.array([0]),
        frag_polygon=np.array([0, 0]),
        frag_kind=np.array([VISIBLE, VISLIT]),
        frag_light=np.array([-1, 0]),
        frag_ring_start=np.array([0, 1, 2]),
        ring_start=np.array([0, 4, 8]),
        vertex_planes=np.array(vis_v + lit_v),
        vertex_xyz=np.concatenate([c, np.array(lit_xyz, dtype=float)]),
    )


def lines_of(root, cls):
    g = root.find(f".//svg:g[@class='{cls}']", NS)
    assert g is not None, f"no group {cls}"
    return g.findall(".//svg:line", NS)


def test_svg_parses_and_groups_edges():
    scene = floor_scene()
    text = hidden_line_svg(scene, half_lit_floor_topology(scene))
    root = ET.fromstring(text.encode())
    assert root.tag == "{http://www.w3.org/2000/svg}svg"
    assert root.get("viewBox") == "0 0 40 30"
    assert "&amp;" in text  # the scene name is escaped
    assert len(lines_of(root, "edges")) == 4  # the floor's 4 edges; the lit part adds none
    assert len(lines_of(root, "silhouettes")) == 0
    shadow = lines_of(root, "shadows")
    assert len(shadow) == 1
    # the shadow boundary is the image of the segment x = 0, y in [−3, 3]: the image's vertical
    # centre line (the eye is at x = 0), so both ends have px = width / 2
    x1, x2 = float(shadow[0].get("x1")), float(shadow[0].get("x2"))
    assert x1 == pytest.approx(20.0) and x2 == pytest.approx(20.0)


def test_svg_edge_endpoints_are_projected_corners():
    scene = floor_scene()
    root = ET.fromstring(hidden_line_svg(scene, half_lit_floor_topology(scene)).encode())
    ends = {
        (round(float(ln.get(k1)), 3), round(float(ln.get(k2)), 3))
        for ln in lines_of(root, "edges")
        for k1, k2 in (("x1", "y1"), ("x2", "y2"))
    }
    # by hand: eye (0, −6, 5) looking at the origin; corner (3, 3, 0) etc. with F = 15/tan 30°
    eye, tgt = np.array([0.0, -6.0, 5.0]), np.zeros(3)
    f = (tgt - eye) / np.linalg.norm(tgt - eye)
    r = np.cross(f, [0, 0, 1.0])
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    focal = 15.0 / np.tan(np.radians(30.0))
    want = set()
    for x, y in [(-3, -3), (3, -3), (3, 3), (-3, 3)]:
        d = np.array([x, y, 0.0]) - eye
        px, py = 20 + focal * (d @ r) / (d @ f), 15 - focal * (d @ u) / (d @ f)
        want.add((round(px, 3), round(py, 3)))
    assert ends == want


def test_svg_rejects_unlabelled_edge():
    scene = floor_scene()
    topo = half_lit_floor_topology(scene)
    bad = topo.vertex_planes.copy()
    bad[1] = (0, 3, 3)  # corner 1 no longer shares a plane with corner 0
    topo = Topology(
        topo.planes,
        topo.receiver_plane,
        topo.frag_polygon,
        topo.frag_kind,
        topo.frag_light,
        topo.frag_ring_start,
        topo.ring_start,
        bad,
        topo.vertex_xyz,
    )
    with pytest.raises(TopologyError, match="share no plane"):
        hidden_line_svg(scene, topo)


def test_svg_cube_on_floor_counts():
    # The camera looks down on the cube from the (+x, −y) side, so three faces are visible: a cube
    # seen that way shows 9 edges (its hexagonal outline and the 3 edges meeting at the near top
    # corner), and the whole floor is in view (4 edges). The floor disappears behind the cube
    # along the hexagonal outline: 6 silhouette segments. The light casts a visible shadow.
    from pathlib import Path

    from jaxshade.scene.document import load_scene
    from jaxshade.topology import compute_topology

    scene = load_scene(Path(__file__).resolve().parent.parent / "data" / "cube-on-floor.json")
    root = ET.fromstring(hidden_line_svg(scene, compute_topology(scene)).encode())
    edges = lines_of(root, "edges")
    assert len(edges) == 13
    assert len(lines_of(root, "silhouettes")) == 6
    assert len(lines_of(root, "light-0")) >= 2
    by_polygon = {}
    for ln in edges:
        by_polygon[int(ln.get("data-polygon"))] = by_polygon.get(int(ln.get("data-polygon")), 0) + 1
    assert by_polygon[0] == 4  # the floor's own four edges
    for ln in root.iter("{http://www.w3.org/2000/svg}line"):
        for k, lim in (("x1", 256), ("x2", 256), ("y1", 256), ("y2", 256)):
            assert 0.0 <= float(ln.get(k)) <= lim
