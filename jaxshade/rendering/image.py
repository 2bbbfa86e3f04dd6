"""The traced image: parameters → fragment vertices → coverage per layer → shaded image.

One jitted function, :func:`render_image`, keyed by the static :class:`RenderSpec`; the
topology's arrays (:class:`RenderArrays`) and the shading constants (:class:`Surface`) are
traced arguments, so a new topology of the same padded sizes reuses the compiled program.
Layer 0 holds the VISIBLE fragments (ambient ρ·a, and the background where nothing is
visible: :func:`eye_image`); layer k + 1 the VISLIT fragments of light k (its diffuse and
specular term), all light layers in one ``lax.map`` body (compile time independent of the
number of lights: :func:`lit_image`). The image is their sum; a fit that moves no input of
layer 0 computes it once per solve (:func:`render_eye_flagged`, :func:`render_over_eye`).
"""

from __future__ import annotations

import functools
from typing import TYPE_CHECKING

import equinox as eqx
import jax
import jax.numpy as jnp

from ..compilation.options import jit as xla_jit
from .area import area_image
from .arrays import BumpSpec, LayerGroup, RenderArrays, RenderSpec
from .bump import bump_normal, filter_table
from .camera import project
from .geometry import light_sources, vertices
from .motion import moved_surface
from .params import DirectionalLightParams, PointLightParams, RenderParams
from .raster import signed_areas
from .shading import Surface, pixel_points, shade_light, shading_normal

if TYPE_CHECKING:  # annotations only: strings, never evaluated (__future__)
    from jaxtyping import Array, Bool, Float, Int

TRACE_COUNT = [0]  # how many times render_image was traced (compiled): observed by the tests


def image_xy(spec: RenderSpec, arrays: RenderArrays, params: RenderParams):
    """Image positions (V, 2) of all vertices at ``params``, in pixels."""
    return project(vertices(arrays.planes, params), params.camera, spec.width, spec.height)[0]


@functools.partial(xla_jit, static_argnums=0)
def render_image(
    spec: RenderSpec, arrays: RenderArrays, surf: Surface, params: RenderParams
) -> Float[Array, "H W 3"]:
    """The image (H, W, 3), linear, at ``params``: the whole render as one program."""
    return _image(spec, arrays, surf, params)[0]


@functools.partial(xla_jit, static_argnums=0)
def render_image_flagged(
    spec: RenderSpec, arrays: RenderArrays, surf: Surface, params: RenderParams
) -> tuple[Float[Array, "H W 3"], Bool[Array, ""]]:
    """(image, overflow): :func:`render_image` with the slot overflow as a returned flag.

    Meant for a ``spec`` whose coverage does not throw: a program without ``eqx.error_if``
    holds no host callback, and only such programs go into JAX's persistent compilation cache
    (``jaxshade.compilation.cache``); the caller acts on ``overflow`` (any layer needed more slots
    than it has, so its coverage was dropped).
    """
    return _image(spec, arrays, surf, params)


@functools.partial(xla_jit, static_argnums=0)
def render_eye_flagged(
    spec: RenderSpec, arrays: RenderArrays, surf: Surface, params: RenderParams
) -> tuple[Float[Array, "H W 3"], Bool[Array, ""]]:
    """(the eye's layer's image, its slot overflow): :func:`eye_image` as a program. A fit
    whose unknowns are light or bump-table values computes it once per solve
    (``fitting.refresh``), and its steps render only the lights (:func:`render_over_eye`)."""
    return eye_image(spec, arrays, surf, params)


@functools.partial(xla_jit, static_argnums=0)
def render_over_eye(
    spec: RenderSpec, arrays: RenderArrays, surf: Surface, params: RenderParams,
    eye: Float[Array, "H W 3"],
) -> Float[Array, "H W 3"]:
    """``eye`` plus the lights' layers at ``params``: :func:`render_image`'s image (the same
    arithmetic; equal to rounding, as XLA fuses the two programs apart) when ``eye`` is
    :func:`eye_image`'s at parameters that agree with ``params`` on the camera, the object
    motions, the ambient and the background. Jitted as the whole render is: inside a fit
    step's trace it is one nested program, so its trace and its tangent are made once and
    reused by the solver's init and step."""
    lit, _ = lit_image(spec, arrays, surf, params)
    return eye if lit is None else eye + lit


def _image(spec: RenderSpec, arrays: RenderArrays, surf: Surface, params: RenderParams):
    """(image, overflow of any layer): the body of both jitted functions, the eye's layer
    plus the lights' (:func:`eye_image`, :func:`lit_image`)."""
    TRACE_COUNT[0] += 1  # a Python side effect: runs at trace time only
    eye, overflow = eye_image(spec, arrays, surf, params)
    lit, lit_overflow = lit_image(spec, arrays, surf, params)
    return (eye, overflow) if lit is None else (eye + lit, overflow | lit_overflow)


def _moved(surf: Surface, params: RenderParams) -> Surface:
    # static: the objects move (planes in image_xy, shading data here)
    return moved_surface(surf, params.motions) if params.motions else surf


def eye_inputs(params: RenderParams) -> tuple:
    """The parts of ``params`` that :func:`eye_image` reads: the camera, the object motions,
    the ambient and the background terms; no light and no bump table (its vertices:
    :func:`_eye_xy`; its shading: albedo times ambient). Structure only, so it also runs on
    a tree of stand-in leaves (``fitting.refresh._reaches_eye``)."""
    return (params.camera, params.motions, params.ambient, params.background)


def eye_image(
    spec: RenderSpec, arrays: RenderArrays, surf: Surface, params: RenderParams
) -> tuple[Float[Array, "H W 3"], Bool[Array, ""]]:
    """(image (H, W, 3), overflow): layer 0 alone, the VISIBLE fragments' ambient ρ·a and
    the background where nothing is visible; it reads :func:`eye_inputs` of ``params``."""
    surf = _moved(surf, params)
    xy = _eye_xy(spec, arrays, params)
    vis = arrays.visible
    cov = spec.coverage.layer_coverage(vis.layer(vis.edges[0], vis.edge_frag[0]), xy)
    fpoly = vis.frag_polygon[0]
    image, covered = cov.shade(lambda f, c, r: surf.albedo[fpoly[f]] * params.ambient,
                               xy.dtype)  # fmt: skip
    return image + (1.0 - covered)[..., None] * params.background, cov.overflow


def lit_image(
    spec: RenderSpec, arrays: RenderArrays, surf: Surface, params: RenderParams
) -> tuple[Float[Array, "H W 3"] | None, Bool[Array, ""]]:
    """(image (H, W, 3), overflow of any light's layer): the light layers' diffuse and
    specular terms summed; ``(None, False)`` for a scene without lights."""
    if arrays.lit is None:
        return None, jnp.asarray(False)
    xy = image_xy(spec, arrays, params)
    moved = _moved(surf, params)
    lit, overflow = _light_images(spec, arrays.lit, moved, params, xy)
    lit = lit.sum(axis=0)
    if arrays.areas:  # area lights shade the VISIBLE layer (they split no fragment)
        vis = arrays.visible
        cov = spec.coverage.layer_coverage(vis.layer(vis.edges[0], vis.edge_frag[0]),
                                           _eye_xy(spec, arrays, params))  # fmt: skip
        lit = lit + area_image(spec, arrays, moved, params, cov, vis.frag_polygon[0],
                               _bump_fn(spec, params))  # fmt: skip
    return lit, jnp.any(overflow)


def _eye_xy(spec: RenderSpec, arrays: RenderArrays, params: RenderParams):
    """The vertex positions (V, 2) that the eye's layer (VISIBLE) reads: :func:`image_xy`'s
    values, with no derivative in the lights.

    Why: that layer is the eye's hidden-surface removal, which no light enters: its
    vertices lie on polygon, sight and near planes only (tested on every data scene:
    ``tests/test_render_eye_layer.py``). Solved with the whole plane table, their positions
    would still carry a derivative in the lights — zero, but JAX cannot know it — and a fit
    of a light would trace, compile and run the tangent of this layer's whole coverage for
    nothing. Solved again with the lights' derivative stopped, that tangent is known to be
    zero and none is formed (the camera's and the motions' derivatives are kept).
    Undifferentiated, the second solve is the first one's values, and XLA computes them
    once."""
    fixed = eqx.tree_at(lambda p: p.lights, params, jax.lax.stop_gradient(params.lights))
    return image_xy(spec, arrays, fixed)


def _light_images(spec, lit: LayerGroup, surf: Surface, params: RenderParams, xy):
    """The diffuse + specular image (L, H, W, 3) of every light, one ``lax.map`` body, and
    each light layer's slot overflow (L,)."""
    h, w = spec.height, spec.width
    bump_fn = _bump_fn(spec, params)
    src, is_point = light_sources(params.lights)
    # an area light's hard-shadow layer is empty (it splits no fragment): strength 0 there
    strength = jnp.stack([lt.intensity if isinstance(lt, PointLightParams) else
                          lt.irradiance if isinstance(lt, DirectionalLightParams) else
                          jnp.zeros_like(lt.radiance) for lt in params.lights])  # fmt: skip
    is_point = jnp.asarray(is_point)

    def one_light(inputs):
        k, edges, edge_frag, fpoly = inputs
        light = (src[k], is_point[k], strength[k])

        def at(poly, cols, rows):
            x, view = pixel_points(params, surf, poly, cols, rows, w, h)
            normal = shading_normal(params, surf, poly, x, bump_fn)
            return shade_light(params, surf, light, poly, x, view, normal)

        values = _supersampled(at, spec.shading_samples, xy.dtype)
        cov = spec.coverage.layer_coverage(lit.layer(edges, edge_frag), xy)
        return cov.shade(lambda f, c, r: values(fpoly[f], c, r), xy.dtype)[0], cov.overflow

    ks = jnp.arange(src.shape[0])
    return jax.lax.map(one_light, (ks, lit.edges, lit.edge_frag, lit.frag_polygon))


def _supersampled(at, m: int, dtype):
    """``at`` itself for m = 1 (the image model: shading at the pixel centre); for m > 1 the
    mean of the shading at m × m stratified points of the pixel (an approximation against
    bump aliasing, Blinn §5)."""
    if m == 1:
        return at

    def values(poly, cols, rows):
        def one(s, acc):
            dx = ((s % m) + 0.5) / m - 0.5
            dy = ((s // m) + 0.5) / m - 0.5
            return acc + at(poly, cols + dx, rows + dy)

        zero = jnp.zeros((*jnp.shape(cols), 3), dtype)
        return jax.lax.fori_loop(0, m * m, one, zero) / (m * m)

    return values


def _bump_fn(spec: RenderSpec, params: RenderParams):
    """The shading normal's bump perturbation at ``params`` (the tables filtered first where
    a material asks for it), or ``None`` without bump-mapped materials."""
    if not spec.bumps:
        return None
    tables = tuple(filter_table(t, b.filter) if b.filter > 0 else t
                   for t, b in zip(params.bump_tables, spec.bumps, strict=True))  # fmt: skip
    return _make_bump_fn(spec.bumps, tables)


def _make_bump_fn(bumps: tuple[BumpSpec, ...], tables):
    def bump_fn(params, surf: Surface, poly, x, n):
        m = surf.bump[poly]
        d = x - surf.p0[poly]
        uv = jnp.einsum("...ij,...j->...i", surf.uv_grad[poly], d) + surf.uv0[poly]
        pu, pv = surf.pu[poly], surf.pv[poly]
        out = n
        for i, (b, t) in enumerate(zip(bumps, tables, strict=True)):
            nb = bump_normal(t, uv, n, pu, pv, repeat=b.repeat, scale=b.scale, mode=b.mode,
                             interpolant=b.interpolant)  # fmt: skip
            out = jnp.where((m == i)[..., None], nb, out)
        return out

    return bump_fn


def slot_overflow(spec: RenderSpec, arrays: RenderArrays, params: RenderParams) -> Bool[Array, ""]:
    """Whether any layer needs more slots than its bucket at ``params`` (traceable, never
    raises): what a compiled fit step returns beside its result instead of an ``eqx.error_if``
    inside the render (a host callback, which keeps the step out of the persistent
    compilation cache). One ``lax.map`` body per layer group, like the image; the coverage
    work that ``needed`` does not use is dead code to XLA."""
    xy = image_xy(spec, arrays, params)
    quiet = spec.coverage.quiet()
    flag = jnp.asarray(False)
    for g in (arrays.visible, arrays.lit):
        if g is None:
            continue
        need = jax.lax.map(lambda ef, g=g: quiet.needed(g.layer(*ef), xy), (g.edges, g.edge_frag))
        flag = flag | jnp.any(need > g.n_slots)
    return flag


class Validity(eqx.Module):
    """What traced code can know, cheaply, about whether a renderer holds at ``params``.

    - ``needed`` (L,), ``n_slots`` (L,): slots each layer (visible first, then each light)
      needs at ``params`` and has; ``slots_ok = needed <= n_slots``. A layer that outgrew its
      slots drops coverage (or raises, with a throwing coverage): re-bucket
      (``Renderer.rebucketed``).
    - ``orientation_ok`` (L,): no fragment's image-space area changed sign from where the
      topology was made (a sign flip means the fragment folded over: the topology is stale).
    - ``finite``: every vertex position is finite.

    ``ok`` combines them. This is necessary, not sufficient, for the topology to hold: the
    exact test is the clipper (``Renderer.check`` / ``Renderer.holds``), outside any trace.
    """

    needed: Int[Array, " L"]
    n_slots: Int[Array, " L"]
    orientation_ok: Bool[Array, " L"]
    finite: Bool[Array, ""]

    @property
    def slots_ok(self) -> Bool[Array, " L"]:
        return self.needed <= self.n_slots

    @property
    def ok(self) -> Bool[Array, ""]:
        return jnp.all(self.slots_ok) & jnp.all(self.orientation_ok) & self.finite


def validity(spec: RenderSpec, arrays: RenderArrays, params: RenderParams) -> Validity:
    """:class:`Validity` at ``params`` (traceable; costs a fraction of a render)."""
    xy = image_xy(spec, arrays, params)
    needed, n_slots, orient = [], [], []
    groups = [g for g in (arrays.visible, arrays.lit) if g is not None]
    for g in groups:
        for i in range(g.edges.shape[0]):
            layer = g.layer(g.edges[i], g.edge_frag[i])
            needed.append(spec.coverage.needed(layer, xy))
            n_slots.append(g.n_slots)
            sign = jnp.sign(signed_areas(layer, xy)).astype(jnp.int32)
            orient.append(jnp.all((g.area_sign[i] == 0) | (sign == g.area_sign[i])))
    return Validity(jnp.stack(needed), jnp.asarray(n_slots, jnp.int32), jnp.stack(orient),
                    jnp.all(jnp.isfinite(xy)))  # fmt: skip
