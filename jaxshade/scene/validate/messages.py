"""The one-line :class:`~jaxshade.errors.SceneError` and how values are written in it."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..model import SceneError


def fail(source: str, where: str, message: str) -> SceneError:
    """Build the one-line :class:`SceneError` ``source: where: message`` (``where`` may be "")."""
    text = f"{source}: {where}: {message}" if where else f"{source}: {message}"
    return SceneError(" ".join(text.split("\n")))


def g3(x: float) -> str:
    """A number with three significant digits (tolerances, distances)."""
    return f"{x:.3g}"


def vec(a: Any) -> str:
    """A vector as ``[x, y, z]`` with three significant digits per entry."""
    return "[" + ", ".join(g3(float(v)) for v in np.ravel(a)) + "]"


def json_type(v: Any) -> str:
    """The JSON name of a decoded value's type (a bool is ``bool``, not a number)."""
    if v is None:
        return "null"
    if isinstance(v, bool):
        return "bool"
    if isinstance(v, int | float):
        return "number"
    if isinstance(v, str):
        return "string"
    if isinstance(v, list):
        return "list"
    if isinstance(v, dict):
        return "object"
    return type(v).__name__


def show(v: Any) -> str:
    """``repr(v)`` cut to 40 characters."""
    r = repr(v)
    return r if len(r) <= 40 else r[:37] + "..."
