"""Verbs of the ``jaxshade`` command line, one module each.

Each module ``jaxshade/commands/<verb>.py`` exposes

* ``add_parser(subparsers) -> None``: adds its sub-parser (``subparsers.add_parser(...)``) and
  sets ``func=run`` on it via ``set_defaults``;
* ``run(args) -> int``: does the work and returns the exit status (0 on success).

Register a new verb by adding its module name to ``jaxshade.cli.COMMANDS``. Bad user input
(a bad option value, an unreadable file) should raise :class:`InputError` or
:class:`jaxshade.scene.SceneError`; the CLI turns both into exit status 2 with a one-line
message. Any other exception is an internal error (exit status 1).
"""

from __future__ import annotations

import json
import math
import sys
from typing import Any

from ..errors import InputError as InputError  # re-exported


def parse_vector(text: str, option: str) -> tuple[float, float, float]:
    """``"x,y,z"`` → three finite floats; ``InputError`` naming ``option`` otherwise."""
    try:
        values = tuple(float(t) for t in text.split(","))
    except ValueError:
        raise InputError(f"{option} {text!r}: expected three numbers x,y,z") from None
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise InputError(f"{option} {text!r}: expected three finite numbers x,y,z")
    return values  # type: ignore[return-value]


def emit_json(obj: dict[str, Any]) -> None:
    """Print exactly one JSON object on stdout (the ``--json`` contract)."""
    sys.stdout.write(json.dumps(obj, allow_nan=False) + "\n")
    sys.stdout.flush()


def add_json_flag(parser: Any) -> None:
    parser.add_argument(
        "--json", action="store_true", help="print one JSON object on stdout and nothing else"
    )
