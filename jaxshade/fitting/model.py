"""The small protocol that :func:`jaxshade.fit` needs from a renderer.

``fit`` never imports the renderer: anything with these four members can be fitted, which is
how the toy models in ``tests/test_fit.py`` exercise the refresh loop, and how
``jaxshade.rendering`` plugs in.
"""

from __future__ import annotations

from collections.abc import Hashable
from typing import TYPE_CHECKING, Protocol, runtime_checkable

from ..rendering.params import RenderParams

if TYPE_CHECKING:  # annotations only: strings, never evaluated (__future__)
    from jaxtyping import Array, Float


@runtime_checkable
class RenderModel(Protocol):
    """A differentiable image of a scene, valid for one fixed topology.

    The discrete structure (which polygons shade which; see ``jaxshade.topology.types``) is
    frozen inside the model; the continuous parameters come in as a :class:`RenderParams`.

    - ``image(params)``: the rendered image, shape ``(rows, cols, 3)``, float. Must be
      traceable by ``jax.jit`` / ``jax.linearize`` / ``jax.vjp`` for fixed ``self``. It is
      only *correct* for parameters at which the topology holds; elsewhere it is the smooth
      extension of the same formula (vertices still built from the same plane labels).
    - ``refresh(params)``: re-run the exact clipper (numpy + shapely, outside any trace) at
      concrete ``params`` and return a model for the topology found there, or ``self``
      when it is unchanged.
    - ``signature``: hashable; two models have equal signatures exactly when they have the
      same topology (so their ``image`` functions are interchangeable).
    - ``check(params)``: raise (any exception; a ``TopologyError`` for the real renderer) if
      the JAX geometry does not reproduce the clipper's vertices at concrete ``params``.

    Optional: ``split() -> (static_key, arrays, apply)`` with ``apply(arrays, params) ==
    image(params)``, ``static_key`` hashable and ``arrays`` a pytree of arrays. When present,
    :func:`~jaxshade.fit` passes ``arrays`` as a traced argument and keys its compiled
    steps by ``static_key``, so models of equal keys (a new topology of the same padded
    sizes) share one compilation. :class:`jaxshade.Renderer` implements it.

    Optional: ``split_flagged() -> (static_key, arrays, apply, overflow)``, preferred to
    ``split``: ``apply`` renders without raising and ``overflow(arrays, params)`` (traced,
    a bool scalar) says where its fixed-size buffers overflowed; the compiled steps then
    return that flag instead of raising (no host callback: JAX's persistent compilation
    cache keeps them) and :func:`~jaxshade.fit` re-buckets as below.

    Optional: ``widened(params) -> RenderModel``, the same topology with more room in its
    fixed-size buffers (the rasterizer's slot buckets). When a solve's trial step raises
    the slot-overflow error (or flags it, with ``split_flagged``), :func:`~jaxshade.fit`
    re-buckets with it and solves again from the solve's start instead of failing
    (``FitResult.rebuckets`` counts these).

    Optional: ``image_shape``, the tuple ``(rows, cols, 3)``: spares :func:`~jaxshade.fit`
    tracing the image once just to learn its shape (seconds per process).
    """

    def image(self, params: RenderParams) -> Float[Array, "rows cols 3"]: ...

    def refresh(self, params: RenderParams) -> RenderModel: ...

    @property
    def signature(self) -> Hashable: ...

    def check(self, params: RenderParams) -> None: ...


def check_render_model(model: object, where: str) -> None:
    """Raise ``TypeError`` naming ``where`` if ``model`` lacks a member of :class:`RenderModel`."""
    missing = [
        name for name in ("image", "refresh", "signature", "check") if not hasattr(model, name)
    ]
    if missing:
        raise TypeError(
            f"{where}: model must implement the RenderModel protocol (image, refresh, "
            f"signature, check); {type(model).__name__} lacks {', '.join(missing)}"
        )
