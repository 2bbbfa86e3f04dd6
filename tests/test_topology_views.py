"""Reusing one shadow computation for many views; collinear planes in the SVG; coincident
polygons in the camera view."""

from __future__ import annotations

import dataclasses
import glob
import os

import numpy as np
import pytest
import shapely

from jaxshade.reference.camera import pinhole_frame, project
from jaxshade.reference.svg import hidden_line_svg
from jaxshade.scene.document import load_scene
from jaxshade.scene.model import Camera, DirectionalLight, Material, Polygon, Scene, SceneObject
from jaxshade.topology import VISIBLE, compute_shadows, compute_topology, compute_view

DATA = os.path.join(os.path.dirname(__file__), "..", "data")
SMALL = ["cube-on-floor", "two-lights", "holes", "demo", "cyclic", "interpenetrating"]


def load(name):
    return load_scene(os.path.join(DATA, f"{name}.json"))


def other_camera(scene):
    cam = scene.camera
    eye = np.asarray(cam.eye, float)
    tgt = np.asarray(cam.target, float)
    c, s = np.cos(0.7), np.sin(0.7)
    d = eye - tgt
    eye2 = tgt + np.array([c * d[0] - s * d[1], s * d[0] + c * d[1], d[2]])
    return dataclasses.replace(cam, eye=eye2)


def assert_same(a, b, scene):
    assert a.signature() == b.signature()
    diag = float(np.linalg.norm(np.ptp(np.concatenate(
        [p.vertices for _, _, p, _ in scene.flat_polygons()]), axis=0)))
    assert np.max(np.abs(a.vertex_xyz - b.vertex_xyz), initial=0.0) <= 1e-12 * diag


@pytest.mark.parametrize("name", SMALL)
def test_reuse_shadows_equals_scratch(name):
    scene = load(name)
    sh = compute_shadows(scene)
    for view in (scene, dataclasses.replace(scene, camera=other_camera(scene))):
        assert_same(compute_topology(view), compute_view(view, sh), view)


@pytest.mark.xfail(reason="known gap: collinear distinct planes pick other labels on reuse",
                   strict=False)
@pytest.mark.parametrize("name", ["three-lights", pytest.param("site", marks=pytest.mark.long)])
def test_reuse_shadows_equals_scratch_hard(name):
    scene = load(name)
    assert_same(compute_topology(scene), compute_view(scene, compute_shadows(scene)), scene)


def test_reuse_rejects_other_scene():
    a, b = load("cube-on-floor"), load("two-lights")
    with pytest.raises(ValueError, match="polygons"):
        compute_topology(a, shadows=compute_shadows(b))
    moved = dataclasses.replace(a, objects=a.objects)  # same geometry: accepted
    compute_topology(moved, shadows=compute_shadows(a))
    with pytest.raises(TypeError):
        compute_topology(a, shadows="nope")


@pytest.mark.parametrize("path", sorted(glob.glob(os.path.join(DATA, "*.json"))))
def test_svg_every_data_scene(path):
    scene = load_scene(path)
    svg = hidden_line_svg(scene, compute_topology(scene))
    assert svg.count("<line ") > 0


def _max_visible_overlap(scene, topo):
    fr = pinhole_frame(scene.camera)
    polys = []
    for f in topo.select(VISIBLE):
        rings = [project(fr, topo.vertex_xyz[r]) for r in topo.rings_of(f)]
        polys.append(shapely.make_valid(shapely.Polygon(rings[0], rings[1:])))
    a, b = shapely.STRtree(polys).query(polys, predicate="intersects")
    worst = 0.0
    for i, j in zip(a.tolist(), b.tolist(), strict=True):
        if i < j:
            inter = shapely.intersection(polys[i], polys[j]).area
            worst = max(worst, inter / min(polys[i].area, polys[j].area))
    return worst


def _square(x0, y0, s, z=0.0, flip=False):
    v = np.array([[x0, y0, z], [x0 + s, y0, z], [x0 + s, y0 + s, z], [x0, y0 + s, z]], float)
    return Polygon(v[::-1] if flip else v)


def coincident_scene(flip=False):
    cam = Camera(np.array([0.5, -4.0, 5.0]), np.zeros(3), np.array([0.0, 0.0, 1.0]), 60.0,
                 40, 30)
    return Scene(
        "coincident", 0.1, 0.0, {"m": Material(albedo=np.full(3, 0.8))},
        (SceneObject("a", "m", (_square(-2, -2, 3),)),
         SceneObject("b", "m", (_square(-1, -1, 2.5, flip=flip),))),
        (DirectionalLight(np.array([0.3, 0.2, -1.0]), 1.0),), cam,
    )


@pytest.mark.parametrize("flip", [False, True])
def test_coincident_polygons_lower_index_visible(flip):
    scene = coincident_scene(flip)
    topo = compute_topology(scene)
    assert _max_visible_overlap(scene, topo) <= 1e-9
    # polygon 1 keeps only its part outside polygon 0: an L shape of area 2.5² − 2²
    vis1 = [f for f in topo.select(VISIBLE) if topo.frag_polygon[f] == 1]
    area = 0.0
    for f in vis1:
        rings = [topo.vertex_xyz[r][:, :2] for r in topo.rings_of(f)]
        area += shapely.Polygon(rings[0], rings[1:]).area
    assert area == pytest.approx(2.5**2 - 2.0**2, rel=1e-12)


@pytest.mark.parametrize("name", SMALL + ["three-lights"])
def test_visible_fragments_disjoint(name):
    scene = load(name)
    assert _max_visible_overlap(scene, compute_topology(scene)) <= 1e-9
