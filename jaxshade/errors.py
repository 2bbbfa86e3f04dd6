"""Every error jaxshade raises on purpose, under one base class (shapely's ``errors.py`` model).

Three tiers (``docs/code-organisation.md``, "Errors"): bad *arguments* to a Python call raise the
built-in ``ValueError`` / ``TypeError``; bad *input* (a scene, a target image, a command-line value)
and outcomes of the pipeline raise one of the classes below, all subclasses of
:class:`JaxshadeError`; solver outcomes come back as values (``FitResult.verdict``) unless
``throw=True``.

================================  =========================================================
``SceneError``                    an invalid scene: names the file, object, polygon and rule
``InputError``                    other bad input (an option value, a target file)
``TopologyError``                 the clipper's output cannot be explained by plane labels
                                  (a bug), or a renderer used where its topology is stale
``SingularVertexError``           a vertex's three planes do not meet in one point
``FitError``                      a fit that did not succeed, raised with ``throw=True``
================================  =========================================================

The command line maps ``SceneError`` and ``InputError`` to exit status 2 (bad input) and
everything else to 1 (internal error). This module imports nothing heavy: the command line
reads it before it knows whether JAX is needed.
"""

from __future__ import annotations

from typing import Any


class JaxshadeError(Exception):
    """Base class of every error jaxshade raises on purpose."""


class SceneError(JaxshadeError, ValueError):
    """An invalid scene: the message names the file, the object, the polygon and the rule broken."""


class InputError(JaxshadeError, ValueError):
    """Bad input to a verb (not a bug): the message names the file or option and the problem."""


class TopologyError(JaxshadeError, RuntimeError):
    """The topology does not hold: the clipper's output could not be explained by plane labels
    (a bug, never user error), or a renderer was called at parameters where its topology is
    stale."""


class SingularVertexError(JaxshadeError, ValueError):
    """A vertex's three planes do not meet in one point at the given parameters."""


class FitError(JaxshadeError, RuntimeError):
    """A fit that did not succeed, raised when ``throw=True``; ``.result`` is its FitResult."""

    def __init__(self, message: str, result: Any):
        super().__init__(message)
        self.result = result
