"""Vertices from plane labels and the continuous parameters (numpy; the JAX twin is geometry.py).

Every vertex v is the intersection of its three planes ``topo.vertex_planes[v]``; each plane is
built from its kind (types.py) and the current light positions / directions, eye and target.
The 3×3 systems are solved by Cramer's rule with cross products, about a reference point
``topo.origin`` (the scene's bounding-box centre) so that scenes far from the world origin keep
their last bits.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

import numpy as np

from ..errors import SingularVertexError as SingularVertexError  # re-exported
from ..scene.model import AreaLight, DirectionalLight, Scene
from .types import FIXED, NEAR, SHADOW, SIGHT, Planes, Topology

if TYPE_CHECKING:  # annotations only: strings, never evaluated (__future__)
    from jaxtyping import Float


def _light_params(scene: Scene, lights) -> list[tuple[bool, np.ndarray]]:
    """(is_point, position or unit direction) per light, with the overrides applied."""
    out = []
    for k, lt in enumerate(scene.lights):
        if isinstance(lt, DirectionalLight):
            out.append((False, np.asarray(lt.direction, dtype=np.float64)))
        elif isinstance(lt, AreaLight):  # a placeholder: no plane of the topology uses it
            out.append((True, np.asarray(lt.vertices, dtype=np.float64).mean(axis=0)))
        else:
            out.append((True, np.asarray(lt.position, dtype=np.float64)))
    if lights is None:
        return out
    items = lights.items() if isinstance(lights, Mapping) else enumerate(lights)
    for k, val in items:
        if val is None:
            continue
        if not 0 <= int(k) < len(out):
            raise ValueError(f"recompute_vertices(lights=...): no light {k!r} in the scene")
        arr = np.asarray(val, dtype=np.float64)
        if arr.shape != (3,) or not np.all(np.isfinite(arr)):
            raise ValueError(
                f"recompute_vertices(lights=...): light {k} must be 3 finite numbers, got {val!r}"
            )
        out[int(k)] = (out[int(k)][0], arr)
    return out


def plane_equations(
    planes: Planes,
    scene: Scene,
    *,
    lights: Sequence | Mapping | None = None,
    eye: np.ndarray | None = None,
    target: np.ndarray | None = None,
    origin: np.ndarray | None = None,
) -> tuple[Float[np.ndarray, "P 3"], Float[np.ndarray, " P"]]:
    """Unit normals m and offsets q of every plane, {x : m·(x − origin) = q}."""
    origin = np.zeros(3) if origin is None else np.asarray(origin, dtype=np.float64)
    lp = _light_params(scene, lights)
    eye = np.asarray(scene.camera.eye if eye is None else eye, dtype=np.float64)
    target = np.asarray(scene.camera.target if target is None else target, dtype=np.float64)
    P = len(planes)
    m = np.zeros((P, 3))
    q = np.zeros(P)
    fx = planes.kind == FIXED
    m[fx] = planes.fixed[fx, :3]
    q[fx] = planes.fixed[fx, 3] - planes.fixed[fx, :3] @ origin
    a, b = planes.a - origin, planes.b - origin
    for k, (is_point, p) in enumerate(lp):
        sel = (planes.kind == SHADOW) & (planes.light == k)
        if not np.any(sel):
            continue
        if is_point:
            pp = p - origin
            m[sel] = np.cross(a[sel] - pp, b[sel] - pp)
            q[sel] = np.einsum("ij,ij->i", m[sel], a[sel])
        else:
            m[sel], q[sel] = directional_shadow_planes(a[sel], b[sel], p)
    sel = planes.kind == SIGHT
    if np.any(sel):
        ee = eye - origin
        m[sel] = np.cross(a[sel] - ee, b[sel] - ee)
        q[sel] = np.einsum("ij,ij->i", m[sel], a[sel])
    sel = planes.kind == NEAR
    if np.any(sel):
        f = target - eye
        f = f / np.linalg.norm(f)
        m[sel] = f
        q[sel] = f @ (eye - origin) + planes.fixed[sel, 3]
    return unit_planes(m, q)


def directional_shadow_planes(a: np.ndarray, b: np.ndarray, d: np.ndarray
                              ) -> tuple[np.ndarray, np.ndarray]:
    """The SHADOW planes {x : m·x = q} through occluder edges a → b (E, 3) along travel
    directions ``d`` ((3,) or one per edge (E, 3)): m = (b − a) × d, q = m·a (not unit; the
    coordinates about any origin, a and b given about it)."""
    m = np.cross(b - a, d)
    return m, np.einsum("ij,ij->i", m, a)


def unit_planes(m: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Planes m·x = q scaled to unit normals (a zero normal left as it is)."""
    nrm = np.linalg.norm(m, axis=1)
    nrm = np.where(nrm > 0, nrm, 1.0)
    return m / nrm[:, None], q / nrm


def solve_vertices(m, q, vp, origin) -> tuple[np.ndarray, np.ndarray]:
    """Cramer's rule for each row of vp (V, 3); returns (xyz (V, 3), |det| (V,))."""
    n1, n2, n3 = m[vp[:, 0]], m[vp[:, 1]], m[vp[:, 2]]
    c23, c31, c12 = np.cross(n2, n3), np.cross(n3, n1), np.cross(n1, n2)
    det = np.einsum("ij,ij->i", n1, c23)
    num = q[vp[:, 0], None] * c23 + q[vp[:, 1], None] * c31 + q[vp[:, 2], None] * c12
    with np.errstate(divide="ignore", invalid="ignore"):
        x = num / det[:, None]
    return x + origin, np.abs(det)


def recompute_vertices(
    topo: Topology,
    scene: Scene,
    *,
    lights: Sequence | Mapping | None = None,
    eye: np.ndarray | None = None,
    target: np.ndarray | None = None,
) -> Float[np.ndarray, "V 3"]:
    """Every vertex of ``topo`` from its plane labels, at the scene's (or overridden) parameters.

    Args:
        topo: the topology (its discrete structure is kept fixed).
        scene: gives the light types and default parameters; polygons are not re-read (FIXED
            planes come from ``topo.planes.fixed``).
        lights: optional overrides, a sequence with one entry per light (None = keep) or a
            mapping {light index: value}; the value is the new position (point light) or travel
            direction (directional light), shape (3,).
        eye, target: optional camera overrides, shape (3,) each (SIGHT and NEAR planes).

    Returns:
        (V, 3) world coordinates. With no overrides this equals ``topo.vertex_xyz``.

    Raises:
        SingularVertexError: a vertex whose three planes are (nearly) parallel at these
            parameters (|det| of the unit normals below 1e-12); the message names it.
    """
    m, q = plane_equations(topo.planes, scene, lights=lights, eye=eye, target=target,
                           origin=topo.origin)
    x, det = solve_vertices(m, q, topo.vertex_planes, topo.origin)
    bad = np.nonzero(~(det > 1e-12))[0]
    if bad.size:
        v = int(bad[0])
        raise SingularVertexError(
            f"recompute_vertices: vertex {v} (planes {topo.vertex_planes[v].tolist()}) has a "
            f"singular 3x3 system (|det| = {det[v]:.3g}); {bad.size} such vertices"
        )
    return x
